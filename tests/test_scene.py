"""Rendered scenes of the eye-in-hand camera (skipped only where no EGL context can be made)."""

import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp import perception as P
from jaxgrasp.sim import scene as S

EGL_OK, EGL_WHY = S.egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")

T_FC = np.eye(4)
T_FC[2, 3] = 0.05


def _rig(objects, table_height=-0.4, dfov=55.0):
    import mujoco

    chain = jg.robots.load("prbt6")
    cam = P.PinholeCamera.from_dfov(640, 480, dfov)
    table = S.Table(center=(0.42, 0.0), half_extents=(0.45, 0.6), height=table_height)
    xml = S.build_scene(chain, objects, camera=cam, T_flange_cam=T_FC, table=table)
    return chain, cam, table, S.EyeInHandCamera(mujoco.MjModel.from_xml_string(xml), cam)


@needs_egl
def test_rendered_pair_of_a_plane_gives_its_depth():
    chain, cam, table, renderer = _rig([])
    with renderer:
        T_c = S.look_down_pose((0.42, 0.0), table.height + 0.5)
        q_l, q_r = S.stereo_pair_q(chain, T_FC, T_c, 0.03)
        # the right view is the left one moved 3 cm along its own x axis (through jg.ik)
        T_l, T_r = S.camera_pose(chain, q_l, T_FC), S.camera_pose(chain, q_r, T_FC)
        np.testing.assert_allclose(np.linalg.inv(T_l) @ T_r[:, 3], [0.03, 0, 0, 1], atol=2e-4)
        f_l, f_r = renderer.render(q_l), renderer.render(q_r)
        assert f_l.rgb.shape == (480, 640, 3) and f_l.rgb.dtype == np.uint8
        centre = (slice(120, 360), slice(160, 480))
        # rendered depth is the distance along the optical axis: 0.5 m everywhere on the plane
        np.testing.assert_allclose(f_l.depth[centre], 0.5, atol=1e-3)
        disp = P.stereo_disparity(f_l.rgb, f_r.rgb, num_disparities=96)
        z = P.depth_from_disparity(disp, focal_px=cam.fx, baseline_m=0.03)
        assert np.mean(np.isfinite(z[centre])) > 0.9
        assert abs(float(np.nanmedian(z[centre])) - 0.5) < 2e-3


@needs_egl
def test_render_geometry_matches_the_camera_model():
    box = S.SceneObject("box", "box", (0.04, 0.03, 0.02), (0.45, 0.05, -0.4 + 0.02), yaw=0.4)
    chain, cam, table, renderer = _rig([box])
    with renderer:
        T_c = S.look_down_pose((0.42, 0.0), table.height + 0.45)
        q = S.q_for_camera_pose(chain, T_c, T_FC)
        f = renderer.render(q)
        mask = f.segmentation == renderer.geom_id("box")
        assert mask.sum() > 500
        # the top face is 0.45 - 0.04 = 0.41 m from the camera
        assert abs(float(np.median(f.depth[mask])) - 0.41) < 1e-3
        # the box's top centre projects (PinholeCamera, pose from jg.fk) onto its silhouette's
        # centre, and the silhouette's axis has the box's yaw
        T_cam_base = np.linalg.inv(S.camera_pose(chain, q, T_FC))
        uv = cam.project(T_cam_base[:3, :3] @ [0.45, 0.05, -0.36] + T_cam_base[:3, 3])
        m = P.shape_moments(mask.astype(np.uint8) * 255)
        assert np.linalg.norm(np.array(m.centroid) - uv) < 3.0  # side faces shift it a little
        R = S.camera_pose(chain, q, T_FC)[:3, :3]
        v = R @ [np.cos(m.theta), np.sin(m.theta), 0.0]
        yaw = np.arctan2(v[1], v[0])
        assert abs((yaw - 0.4 + np.pi / 2) % np.pi - np.pi / 2) < np.deg2rad(1.0)


def test_scene_bad_input():
    with pytest.raises(ValueError, match="shape"):
        S.SceneObject("a", "torus", (0.1,), (0, 0, 0))
    with pytest.raises(ValueError, match="size"):
        S.SceneObject("a", "box", (0.1, 0.1), (0, 0, 0))
    with pytest.raises(ValueError, match="material"):
        S.SceneObject("a", "box", (0.1, 0.1, 0.1), (0, 0, 0), material="glass")
    o = S.SceneObject("a", "sphere", (0.05,), (0.4, 0, 0.05))
    with pytest.raises(ValueError, match="unique names"):
        S.build_scene(jg.robots.load("prbt6"), [o, o])
    with pytest.raises(ValueError, match="out of reach"):
        S.q_for_camera_pose(jg.robots.load("prbt6"), S.look_down_pose((3.0, 0.0), 0.5), T_FC)
