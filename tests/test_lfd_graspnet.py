"""lfd-graspnet and the learned choosers' shared parts: configs, the view / table geometry the
choosers' grasps go through (against grasp_views' pixel map), the demonstrations as samples,
and (slow: MJX compiles) a tiny end-to-end run and its resume."""

import json

import numpy as np
import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR, lfd_graspnet
from jaxgrasp.experiments import grasp_learning as L
from jaxgrasp.sim import grasp_views as V


def test_config_loads_and_bad_settings_are_named():
    cfg = config_lib.load(CONFIG_DIR / "lfd_graspnet.yaml", lfd_graspnet.Config)
    assert [o.name for o in cfg.objects if o.demonstrated] == ["cylinder", "rectangle", "round",
                                                               "square"]  # fmt: skip
    assert cfg.demos.per_demonstrator == 20 and cfg.graspnet_demos.group == "klein"
    for override, word in (
        (["view.side_px=64"], "side_px"),
        (["view.ggcnn_px=100"], "ggcnn_px"),
        (["objects=[{name: triangle, shape: prism, size: [0.035, 0.015]}]"], "demonstrated"),
        (["graspnet_trials.group=cyclic"], "group"),
        (["experiment=lfd-grasp"], "experiment"),
    ):
        with pytest.raises(ValueError, match=word):
            config_lib.load(CONFIG_DIR / "lfd_graspnet.yaml", lfd_graspnet.Config, override)


def test_candidate_centres_are_the_views_pixels():
    view = L.ViewConfig(side_px=96, metres_per_px=0.002, candidate_grid=3,
                        candidate_spacing_m=0.008)  # fmt: skip
    off = L.candidate_offsets(view)
    assert off.shape == (9, 2) and np.all(np.abs(off) == np.array([[4], [4]]).T * (off != 0))
    seen = np.array([0.031, -0.017])
    # the table point of a candidate, two ways: our offset in metres, grasp_views' pixel map
    centre_px = (view.side_px - 1) / 2 + off
    want = V.point_of(centre_px, seen, view.side_px, view.metres_per_px)
    np.testing.assert_allclose(seen + L.to_metres(off, view), want, atol=1e-12)
    np.testing.assert_array_equal(L.to_px(L.to_metres(off, view), view), off)


def test_demonstrations_become_positive_and_negative_samples():
    objs = [lfd_graspnet.GraspObject("rectangle", "box", [0.05, 0.02, 0.015], demonstrated=True)]
    views = V.GraspViews([o.trial_object() for o in objs], side_px=128, metres_per_px=0.002)
    try:
        demos = L.DemoConfig(per_demonstrator=2, negatives=3)
        s = L.demo_samples(["rectangle"], views, np.random.default_rng(0), L.ViewConfig(), demos,
                           0.1)  # fmt: skip
        with pytest.raises(ValueError, match="paper B"):
            L.demo_samples(["triangle"], views, np.random.default_rng(0), L.ViewConfig(), demos,
                           0.1)  # fmt: skip
    finally:
        views.close()
    n = 5 * 2  # five demonstrators x two grasps
    assert s.crops.shape == (n * 4, 64, 64, 3) and s.crops.dtype == np.uint8
    np.testing.assert_array_equal(s.quality.reshape(n, 4), np.tile([1, 0, 0, 0], (n, 1)))
    np.testing.assert_array_equal(s.angle_ok[:, 0], s.quality > 0.5)
    # a positive crop is centred on the object: its centre pixels differ from its corners
    pos = s.crops[::4].astype(float)
    centre, corner = pos[:, 30:34, 30:34].mean((1, 2)), pos[:, :4, :4].mean((1, 2))
    assert np.all(np.abs(centre - corner).sum(-1) > 30)


@pytest.mark.slow
def test_lfd_graspnet_tiny_and_resume(tmp_path):
    cfg = config_lib.load(CONFIG_DIR / "lfd_graspnet.yaml", lfd_graspnet.Config)
    tiny = ["attempts=4", "graspnet_demos.steps=60", "graspnet_trials.steps=60",
            "ggcnn_trials.steps=20"]  # fmt: skip
    cfg = config_lib.with_overrides(cfg, [*cfg.quick, *tiny])
    lfd_graspnet.run(cfg, tmp_path, progress=False)
    doc = json.loads((tmp_path / "results.json").read_text())
    for o in ("rectangle", "triangle"):
        assert set(doc["per_object"][o]) == set(lfd_graspnet.METHODS)
        assert all(r["attempts"] == 4 for r in doc["per_object"][o].values())
    assert doc["per_object"]["triangle"]["analytic"]["rate"] == 0.0  # no antipodal pair
    assert (tmp_path / "top1_success.png").read_bytes()[:4] == b"\x89PNG"
    before = (tmp_path / "models" / "graspnet_trials" / "params.msgpack").read_bytes()
    lfd_graspnet.run(cfg, tmp_path, progress=False)  # again: data and networks reloaded
    assert (tmp_path / "models" / "graspnet_trials" / "params.msgpack").read_bytes() == before
    again = json.loads((tmp_path / "results.json").read_text())
    assert again["per_object"] == doc["per_object"]
