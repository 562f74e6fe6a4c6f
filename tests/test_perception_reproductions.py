"""margot-depth and eye-in-hand-localization end to end on tiny settings (rendered, so skipped
only where EGL is absent): they write their documents and their errors are small against the
renderer's ground truth."""

import json

import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR, margot_depth
from jaxgrasp.experiments import eye_in_hand_localization as loc
from jaxgrasp.sim import scene

EGL_OK, EGL_WHY = scene.egl_available()
pytestmark = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


def _rows(out):
    doc = json.loads((out / "results.json").read_text())
    assert (out / "report.md").is_file()
    for fig in doc["figures"]:
        assert (out / fig).read_bytes()[:4] == b"\x89PNG"
    return doc, {r["metric"]: r for r in doc["rows"]}


# ~26 s (stereo calibration captures); the depth pipeline is covered by test_perception: slow
@pytest.mark.slow
def test_margot_depth_tiny(tmp_path):
    cfg = config_lib.load(
        CONFIG_DIR / "margot_depth.yaml",
        margot_depth.Config,
        [
            "baselines_m=[0.03]",
            "distances_m=[0.35, 0.6]",
            "calibration_distances_m=[0.3, 0.4, 0.5, 0.6, 0.7]",
            "objects=[{name: box, shape: box, size: [0.05, 0.035, 0.025]}]",
        ],
    )
    doc, rows = _rows_after(margot_depth.run, cfg, tmp_path)
    assert rows["baseline 3 cm, all objects: depth error, median"]["ours"] < 5.0
    assert rows["baseline 3 cm, all objects: depth error, median"]["paper"] == 6.0
    assert (tmp_path / "calibration_3cm.json").is_file()
    assert len(doc["records"]) == 2
    # the saved calibration is reused by a second run: same depths without new flat captures
    again = config_lib.with_overrides(cfg, [f"calibration_dir={tmp_path}"])
    doc2, rows2 = _rows_after(margot_depth.run, again, tmp_path / "reuse")
    assert [r["calibrated_depth_m"] for r in doc2["records"]] == pytest.approx(
        [r["calibrated_depth_m"] for r in doc["records"]], abs=1e-9
    )


@pytest.mark.slow  # ~60 s on 2 cores
def test_eye_in_hand_localization_tiny(tmp_path):
    cfg = config_lib.load(CONFIG_DIR / "eye_in_hand_localization.yaml", loc.Config, ["n_trials=3"])
    doc, rows = _rows_after(loc.run, cfg, tmp_path)
    assert rows["targets found"]["ours"] == 1.0
    assert rows["position error, mean"]["ours"] < 5.0
    assert rows["hand-eye calibration: mount translation error"]["ours"] < 3.0


def _rows_after(run, cfg, out):
    run(cfg, out, progress=False)
    return _rows(out)


def test_bad_configs():
    with pytest.raises(ValueError, match="calibration_distances_m"):
        config_lib.load(
            CONFIG_DIR / "margot_depth.yaml",
            margot_depth.Config,
            ["calibration_distances_m=[0.3, 0.4]"],
        )
    with pytest.raises(ValueError, match="elongated"):
        config_lib.load(
            CONFIG_DIR / "eye_in_hand_localization.yaml", loc.Config, ["elongated=[teapot]"]
        )


def test_localise_takes_the_target_region_from_a_detector():
    """``localise`` with a detector uses its most confident detection of the target's class:
    given the rendered mask of a target painted a colour unlike its class's, it localises the
    target within millimetres; no detection of that class is a ValueError."""
    import numpy as np

    from jaxgrasp.perception import Detection

    cfg = config_lib.load(CONFIG_DIR / "eye_in_hand_localization.yaml", loc.Config)
    chain, cam, T_fc, objs, model = loc.scene_model(cfg, paintable=True)
    o = objs[0]  # the beam
    loc.paint_target(model, o.name, np.random.default_rng(5))
    assert not np.allclose(model.material(f"{o.name}_mat").rgba[:3], o.rgba[:3])
    cx, cy = cfg.tray.center
    bid = model.geom_bodyid[scene.EyeInHandCamera(model, cam).geom_id(o.name)]
    model.body_pos[bid] = [cx + 0.01, cy - 0.02, o.half_height]
    T_center = scene.look_down_pose((cx, cy), cfg.camera_height_m)
    q_left, q_right = scene.stereo_pair_q(chain, T_fc, T_center, cfg.baseline_m)
    eye = scene.EyeInHandCamera(model, cam)
    try:
        left, right = eye.render(q_left), eye.render(q_right).rgb
        mask = left.segmentation == eye.geom_id(o.name)
    finally:
        eye.close()
    ys, xs = np.nonzero(mask)
    bbox = (int(xs.min()), int(ys.min()), int(np.ptp(xs)) + 1, int(np.ptp(ys)) + 1)

    class Found:  # a detector that sees the target where it is, and a decoy of another class
        def detect(self, rgb):
            decoy = np.zeros_like(mask)
            decoy[:40, :40] = True
            return [Detection("sponge", 0.99, decoy, (0, 0, 40, 40)),
                    Detection(o.name, 0.9, mask, bbox)]  # fmt: skip

    p, _, _ = loc.localise(cfg, left.rgb, right, cam, chain, q_left, T_fc, Found(), o.name)
    truth = np.array([cx + 0.01, cy - 0.02, 2 * o.half_height])
    assert np.linalg.norm(p - truth) < 0.005

    class Blind:
        def detect(self, rgb):
            return []

    with pytest.raises(ValueError, match="found no beam"):
        loc.localise(cfg, left.rgb, right, cam, chain, q_left, T_fc, Blind(), o.name)
