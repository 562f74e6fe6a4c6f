"""Table scenes of papers B and D: annotations against the camera's projection of the placed
objects, part labels (a tool's handle and shank), placement without overlap, bad catalogues."""

import mujoco
import numpy as np
import pytest

from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim import table_scenes as ts
from jaxgrasp.sim.clutter_objects import Part
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


def _project(r: ts.TableRenderer, p_world: np.ndarray) -> np.ndarray:
    """Pixel (u, v) of a world point: the pinhole model of MuJoCo's camera (looks along -z)."""
    m, d = r.model, r.data
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "top")
    R, t = d.cam_xmat[cam].reshape(3, 3), d.cam_xpos[cam]
    x, y, z = R.T @ (p_world - t)
    H, W = r._renderer.height, r._renderer.width
    f = (H / 2) / np.tan(np.radians(m.cam_fovy[cam]) / 2)
    return np.array([W / 2 + f * x / -z, H / 2 - f * y / -z]), f / -z


@needs_egl
def test_paper_b_boxes_are_where_the_camera_sees_the_objects():
    r = dd.SCENES["table-b"]()
    try:
        rng = np.random.default_rng(0)
        for _ in range(3):
            rgb, anns = r.sample(rng, dd.TRAINING)
            assert rgb.shape == (480, 640, 3) and anns
            for a in anns:
                k = [o.name for o in r.objects].index(a["category"])
                obj = r.objects[k]
                top = r.data.xpos[r.model.body(f"obj{k}").id] + [0, 0, obj.half_height]
                (u, v), px_per_m = _project(r, top)
                x, y, w, h = a["bbox"]
                assert x <= u <= x + w and y <= v <= y + h, a["category"]
                if obj.name == "round":  # a flat disc: its diameter either way
                    want = 2 * obj.parts[0].size[0] * px_per_m
                    assert w == pytest.approx(want, rel=0.1) and h == pytest.approx(want, rel=0.1)
            # objects never share a pixel
            assert np.sum([a["mask"] for a in anns], axis=0).max() == 1
    finally:
        r.close()


@needs_egl
def test_paper_d_labels_handle_and_shank_apart():
    r = dd.SCENES["parts-d"]()
    try:
        tools = ("screwdriver_handle", "screwdriver_shank", "ratchet_handle", "ratchet_shank")
        assert r.class_names == ("bearing_cap", "sheave", "belt", *tools)
        rng = np.random.default_rng(1)
        seen = set()
        for _ in range(4):
            _, anns = r.sample(rng, dd.TRAINING)
            seen |= {a["category"] for a in anns}
            by = {a["category"]: a for a in anns}
            if "screwdriver_handle" in by and "screwdriver_shank" in by:
                # the handle is the thick part: more pixels per box length than the shank
                hd, sh = by["screwdriver_handle"], by["screwdriver_shank"]
                assert hd["area"] / max(hd["bbox"][2:]) > 2 * sh["area"] / max(sh["bbox"][2:])
        assert seen == set(r.class_names)
    finally:
        r.close()


def test_a_catalogue_needs_one_label_per_part():
    with pytest.raises(ValueError, match="one label per part"):
        ts.LabelledObject("x", (Part("box", (0.01, 0.01, 0.01)),), ("a", "b"), 0.01, 0.02)
    assert ts.class_names(ts.PAPER_B) == ("cylinder", "rectangle", "round", "square")
