"""The exported MJCF: MuJoCo's and MJX's kinematics equal jg.fk (float64, 1e-6 m bar)."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxgrasp as jg

from .conftest import ROBOTS, random_q, toy_modified_chain


@pytest.mark.parametrize("name", ROBOTS)
def test_mujoco_and_mjx_equal_fk(x64, name):
    c = jg.robots.load(name)
    model = jg.sim.load_model(c)
    q = random_q(c, 64, seed=11)
    T = np.asarray(jg.fk(c, q))
    T_mj = jg.sim.mj_site_poses(model, q, "tcp")
    T_mjx = np.asarray(jg.sim.mjx_site_poses(model, "tcp")(jnp.asarray(q)))
    assert np.abs(T_mj[:, :3, 3] - T[:, :3, 3]).max() < 1e-6
    assert np.abs(T_mjx[:, :3, 3] - T[:, :3, 3]).max() < 1e-6
    np.testing.assert_allclose(T_mj, T, atol=1e-9)
    np.testing.assert_allclose(T_mjx, T, atol=1e-9)
    T_fl = np.asarray(jg.fk(c.flange(), q))
    np.testing.assert_allclose(jg.sim.mj_site_poses(model, q, "flange"), T_fl, atol=1e-9)


def test_joint_ranges_and_modified_dh(x64):
    c = toy_modified_chain(lower=[-1, -2, -0.5, -3], upper=[1, 2, 0.5, 3])
    model = jg.sim.load_model(c, actuators=True)
    np.testing.assert_allclose(model.jnt_range, np.stack([c.lower, c.upper], 1))
    assert model.nu == 4 and model.nq == 4
    q = random_q(c, 20, seed=12)
    np.testing.assert_allclose(jg.sim.mj_site_poses(model, q), np.asarray(jg.fk(c, q)), atol=1e-9)


def test_eye_in_hand_camera(x64):
    c = jg.robots.load("melfa_rv3sd")
    T_flange_cam = np.array([[0, -1, 0, 0.05], [1, 0, 0, 0.0], [0, 0, 1, 0.02], [0, 0, 0, 1.0]])
    model = jg.sim.load_model(c, T_flange_cam=T_flange_cam, camera_fovy_deg=60.0)
    q = random_q(c, 3, seed=13)
    expected = np.asarray(jg.fk(c, q)) @ T_flange_cam  # melfa has no tool: TCP = flange
    np.testing.assert_allclose(jg.sim.mj_site_poses(model, q, "camera"), expected, atol=1e-9)
    data = mujoco.MjData(model)
    data.qpos[:] = q[0]
    mujoco.mj_forward(model, data)  # camera poses are computed after mj_kinematics
    cam = model.camera("eye_in_hand")
    # MuJoCo cameras look along their -z: that must be the OpenCV optical axis (+z of the site)
    np.testing.assert_allclose(
        -data.cam_xmat[cam.id].reshape(3, 3)[:, 2], expected[0, :3, 2], atol=1e-9
    )
    assert abs(model.cam_fovy[cam.id] - 60.0) < 1e-12


def test_bad_arguments():
    c = jg.robots.load("edo")
    with pytest.raises(ValueError, match="link_radius"):
        jg.sim.to_mjcf(c, link_radius=0)
    with pytest.raises(ValueError, match="camera_fovy_deg"):
        jg.sim.to_mjcf(c, T_flange_cam=np.eye(4), camera_fovy_deg=180)
    with pytest.raises(ValueError, match="T_flange_cam"):
        jg.sim.to_mjcf(c, T_flange_cam=np.ones((4, 4)))
    with pytest.raises(ValueError, match="site 'nope'"):
        jg.sim.mj_site_poses(jg.sim.load_model(c), np.zeros((1, 6)), "nope")
