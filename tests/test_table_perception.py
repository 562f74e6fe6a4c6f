"""Paper B's table seen by its overhead camera: pixels carried to the table through the camera
of a render (MuJoCo's projection is the oracle), and objects located by the committed trained
detector (experiments/results/detection_b_cpu) within millimetres of where they were placed."""

from pathlib import Path

import numpy as np
import pytest

from jaxgrasp.perception import long_side_angle, shape_moments
from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
pytestmark = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")
DETECTOR = Path(__file__).parents[1] / "experiments/results/detection_b_cpu/detectors/adam"


def _yaw_error_deg(a, b, period=np.pi):
    return abs(np.degrees((a - b + period / 2) % period - period / 2))


def test_pixels_come_back_to_where_the_object_lies():
    """The true outline (MuJoCo's segmentation) of an object placed at a known pose, under the
    randomised camera: its centroid carried to the plane at 3/4 of the object's height lands
    within 1.5 mm of the object's centre, and its longer side gives the yaw within 1 deg."""
    renderer = dd.SCENES["table-b"]()
    rng = np.random.default_rng(4)
    planes = {o.name: 1.5 * o.half_height for o in renderer.objects}
    for name, pose in (("round", (0.05, -0.03, 0.4)), ("rectangle", (-0.07, 0.06, 0.7)),
                       ("square", (0.0, 0.08, -1.2))):  # fmt: skip
        view = renderer.view(rng, dd.TRAINING, {name: pose}, others=2)
        ann = next(a for a in view.annotations if a["category"] == name)
        mask = ann["mask"].astype(np.uint8)
        xyz = view.camera.table_point(np.asarray(shape_moments(mask).centroid), planes[name])
        assert np.hypot(*(xyz[:2] - pose[:2])) < 1.5e-3, (name, xyz, pose)
        assert abs(xyz[2] - planes[name]) < 1e-12
        if name != "round":
            a = long_side_angle(mask)
            p1 = view.camera.table_point(np.asarray(shape_moments(mask).centroid)
                                         + [np.cos(a), np.sin(a)], planes[name])  # fmt: skip
            yaw = np.arctan2(p1[1] - xyz[1], p1[0] - xyz[0])
            period = np.pi / 2 if name == "square" else np.pi
            assert _yaw_error_deg(yaw, pose[2], period) < 1.0, (name, yaw, pose[2])
    with pytest.raises(ValueError, match="unknown object"):
        renderer.view(rng, dd.TRAINING, {"bottle": (0, 0, 0)})
    with pytest.raises(ValueError, match="finite"):
        renderer.view(rng, dd.TRAINING, {"round": (0, 0)})
    with pytest.raises(ValueError, match="below the camera"):
        view.camera.table_point(np.zeros(2), 5.0)
    renderer.close()


def test_the_trained_detector_locates_the_objects():
    """The committed paper-B detector with GrabCut outlines: every object found among three
    others, within 5 mm (the jaws' clearance per side; boxes within 3 deg) of its placed pose."""
    from jaxgrasp.experiments import learned_detector as ld
    from jaxgrasp.experiments import table_perception as tp

    eyes = tp.TablePerception(ld.load(DETECTOR, score_threshold=0.3, masks="grabcut"))
    rng = np.random.default_rng(0)
    for name in ("rectangle", "square", "cylinder"):
        poses = np.c_[rng.uniform(-0.1, 0.1, (3, 2)), rng.uniform(-np.pi, np.pi, 3)]
        got = eyes.locate(name, poses, rng)
        assert got.found.all() and np.all(got.confidence >= 0.3), name
        assert np.all(np.hypot(*(got.pose[:, :2] - poses[:, :2]).T) < 5e-3), name
        if name != "cylinder":
            period = np.pi / 2 if name == "square" else np.pi
            assert all(_yaw_error_deg(a, b, period) < 3.0
                       for a, b in zip(got.pose[:, 2], poses[:, 2], strict=True)), name  # fmt: skip
    with pytest.raises(ValueError, match="name must be"):
        eyes.locate("bottle", poses, rng)
    with pytest.raises(ValueError, match="poses must be"):
        eyes.locate("square", poses[:, :2], rng)
    eyes.close()
    with pytest.raises(ValueError, match="scene"):
        tp.TablePerception(None, scene="tray")
