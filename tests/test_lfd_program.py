"""lfd-program: paper B's calibration against the camera model, the object's yaw from a rendered
frame against the script, the grasp offset carried to the place, pose errors modulo symmetry,
config validation; (slow) a tiny end-to-end run and its resume."""

import json

import numpy as np
import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR, lfd_cell, lfd_program
from jaxgrasp.learning import program as P
from jaxgrasp.sim import demo_render
from jaxgrasp.sim import demo_scripts as ds


@pytest.fixture(scope="module")
def renderer():
    r = demo_render.DemoRenderer(side_px=64, render_px=128)
    yield r
    r.close()


def test_calibration_maps_pixels_to_the_table(renderer):
    cam = renderer.camera
    cal = lfd_cell.calibrate(cam, np.random.default_rng(0), noise_px=0.2)
    rng = np.random.default_rng(1)
    p = np.c_[rng.uniform(-0.2, 0.2, (50, 2)), rng.choice([0.0, 0.03, 0.08], 50)]
    uv = cam.pixel(p)
    np.testing.assert_allclose(cam.table_point(uv, p[:, 2]), p, atol=1e-12)  # pixel's inverse
    err = np.linalg.norm(cal.user_xy(uv, p[:, 2]) - p[:, :2], axis=1)
    assert err.max() < 1.5e-3  # 0.2 px of fiducial noise at 4.7 mm / px, parallax corrected
    plane_only = lfd_cell.Calibration(cal.H, np.inf, cal.nadir_xy)
    high = p[:, 2] > 0.05
    far = np.linalg.norm(p[high, :2], axis=1) > 0.1
    # without the parallax correction an 8 cm tall object off the centre is misplaced
    assert np.all(np.linalg.norm(plane_only.user_xy(uv, 0)[high] - p[high, :2], axis=1)[far] > 8e-3)


def test_object_yaw_from_a_rendered_frame(renderer):
    errs = []
    for seed in range(6):
        rng = np.random.default_rng([seed, 1])
        script = ds.script_demo(rng, seed % 5, target=1)  # the rectangle
        video, full = renderer.render(rng, script, full_frames=True)
        uv = (video.tracks[0, 2:4] + 0.5) * 2 - 0.5  # the track at 128 px
        got = lfd_cell.object_yaw(full[0], uv, np.pi)
        errs.append(abs(P.wrap_turn(got - script.layout[1, 2], np.pi)))
        assert lfd_cell.object_yaw(full[0], uv, None) == 0.0  # a disc has no yaw
    assert np.degrees(np.max(errs)) < 4


def test_grasp_offset_and_alignment_go_to_the_place():
    lab = np.repeat([0, 1, 3, 2, 4, 1, 0], [5] * 7)
    xy = np.full((35, 2), np.nan)
    xy[:10], xy[-10:] = (0.1, 0.0), (0.0, 0.1)
    prog = P.program_from_demo(lab, xy, turn_rad=np.pi / 2, grasp_z_m=0.01, object_name="x")
    # pads along x (gripper yaw 0), 2 cm off the centre along them: the object stays 2 cm off
    # the TCP, and after a quarter turn that offset points along y
    moved = lfd_cell.with_grasp(prog, (0.12, 0.0, 0.0), 0.0, np.pi / 2)
    np.testing.assert_allclose(moved.pick.position_m, (0.12, 0.0, 0.01))
    np.testing.assert_allclose(moved.place.position_m, (0.0, 0.12, 0.01), atol=1e-12)
    np.testing.assert_allclose(moved.steps[2].position_m[:2], (0.0, 0.12), atol=1e-12)
    # 1 cm off across the jaws: closing centres the object, the TCP goes to the place itself
    across = lfd_cell.with_grasp(prog, (0.1, 0.01, 0.0), 0.0, None)
    np.testing.assert_allclose(across.place.position_m[:2], (0.0, 0.1), atol=1e-12)
    # a box at yaw 0.1 gripped at yaw 0 turns to the pads: the gripper turns 0.1 further
    aligned = lfd_cell.with_grasp(prog, (0.1, 0.0, 0.0), 0.1, np.pi)
    np.testing.assert_allclose(aligned.place.turn_rad, np.pi / 2 + 0.1)
    # gripped 60 deg off its faces, a square turns back 30 deg to the nearer pair; a rectangle
    # 60 deg to the only pair that fits (its long sides on the pads)
    square = lfd_cell.with_grasp(prog, (0.1, 0.0, 0.0), np.radians(60), np.pi / 2)
    np.testing.assert_allclose(square.place.turn_rad, np.pi / 2 - np.radians(30))
    rect = lfd_cell.with_grasp(prog, (0.1, 0.0, 0.0), np.radians(60), np.pi)
    np.testing.assert_allclose(rect.place.turn_rad, np.pi / 2 + np.radians(60))
    assert lfd_cell.with_grasp(prog, (0.1, 0.0, 0.0), 0.1, None).place.turn_rad == np.pi / 2


def test_pose_error_modulo_symmetry():
    t = np.array([0.1, 0.2, 0.3])
    mm, deg = lfd_cell.pose_error([0.103, 0.204, 0.3 + np.pi], t, np.pi)
    assert abs(mm - 5.0) < 1e-9 and deg < 1e-9
    _, deg = lfd_cell.pose_error([0.1, 0.2, 0.3 + np.pi / 2 + 0.1], t, np.pi / 2)
    assert abs(deg - np.degrees(0.1)) < 1e-9
    assert lfd_cell.pose_error([0.1, 0.2, 2.0], t, None)[1] == 0.0
    assert lfd_cell.symmetry_rad(ds.PAPER_B_OBJECTS[3]) == np.pi / 2
    assert lfd_cell.symmetry_rad(ds.PAPER_B_OBJECTS[0]) is None


def test_config_validation():
    cfg = config_lib.load(CONFIG_DIR / "lfd_program.yaml", lfd_program.Config)
    assert cfg.tests_per_object == 100 and cfg.decode == "grammar"
    for override, word in ((["targets=[triangle]"], "targets"), (["decode=best"], "decode"),
                           (["tolerance_mm=0"], "tolerance"), (["chunk=0"], "chunk")):  # fmt: skip
        with pytest.raises(ValueError, match=word):
            config_lib.load(CONFIG_DIR / "lfd_program.yaml", lfd_program.Config, override)
    with pytest.raises(ValueError, match="target"):
        ds.script_demo(np.random.default_rng(0), 0, target=4)


@pytest.mark.slow
def test_lfd_program_tiny_and_resume(tmp_path):
    cfg = config_lib.load(CONFIG_DIR / "lfd_program.yaml", lfd_program.Config)
    cfg = config_lib.with_overrides(cfg, list(cfg.quick))
    lfd_program.run(cfg, tmp_path, progress=False)
    doc = json.loads((tmp_path / "results.json").read_text())
    s = doc["per_object"]["rectangle"]
    assert s["demonstrations"] == 2 and sum(s["causes"].values()) == 2 - s["successes"]
    assert (tmp_path / "success_and_failures.png").read_bytes()[:4] == b"\x89PNG"
    chunk = json.loads((tmp_path / "chunks" / "rectangle_000.json").read_text())
    assert {"success", "frame_accuracy", "demonstrator"} <= set(chunk[0])
    lfd_program.run(cfg, tmp_path, progress=False)  # again: every chunk read back
    assert json.loads((tmp_path / "results.json").read_text())["per_object"] == doc["per_object"]
