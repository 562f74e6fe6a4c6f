"""The detection reproductions end to end on tiny settings (rendered, so skipped where EGL is
absent): datasets, training, COCO scores, Table 4 sections, the parallel detectors, figures;
a rerun reuses the rendered datasets and the finished checkpoints."""

import json

import numpy as np
import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR, detection
from jaxgrasp.sim import scene

EGL_OK, EGL_WHY = scene.egl_available()
pytestmark = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")

TINY = [
    *("data.train_images=8", "data.test_images=3", "data.shifted_images=3", "train.epochs=1"),
    *("train.batch_size=4", "model.image_side=64", "model.width=4", "timing_images=2"),
]


@pytest.mark.slow  # ~45 s on 2 cores each: renders, a training and the scoring
@pytest.mark.parametrize("config", ["detection_d.yaml", "detection_assembly.yaml"])
def test_paper_d_tiny_end_to_end(tmp_path, config):
    cfg = config_lib.load(CONFIG_DIR / config, detection.Config, TINY)
    doc = detection.run(cfg, tmp_path, progress=False)
    assert len(doc["classes"]) == 7
    rows = {r["metric"]: r for r in doc["rows"]}
    assert 0.0 <= rows["adam: mAP@0.5, test"]["ours"] <= 1.0
    assert rows["detection time per image"]["ours"] > 0
    report = (tmp_path / "report.md").read_text()
    assert "## Table 4, adam" in report and "| screwdriver_handle |" in report
    from jaxgrasp.experiments import learned_detector as ld

    assert ld.load(tmp_path / "detectors" / "adam").class_names == doc["classes"]  # saved
    for name in doc["figures"] + doc["media"]:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow  # five trainings (one + four parallel) and a rerun: ~2 minutes on 2 cores
def test_paper_b_tiny_with_parallel_detectors(tmp_path):
    cfg = config_lib.load(CONFIG_DIR / "detection_b.yaml", detection.Config,
                          [*TINY, "parallel=true", "train.schedule=cosine"])  # fmt: skip
    doc = detection.run(cfg, tmp_path, progress=False)
    assert doc["classes"] == ["cylinder", "rectangle", "round", "square"]
    rows = {r["metric"]: r for r in doc["rows"]}
    for key in (
        "adam: mAP@0.5, test",
        "adam: mAP@0.5, shifted test",
        "parallel detectors: mAP@0.5, test",
        "parallel: speed-up finding one target",
    ):
        assert np.isfinite(rows[key]["ours"])  # fmt: skip
    assert 0.0 <= rows["adam: mAP@0.5, test"]["ours"] <= 1.0
    report = (tmp_path / "report.md").read_text()
    assert "## Table 4, adam" in report and "| square |" in report
    saved = json.loads((tmp_path / "results.json").read_text())
    for name in saved["figures"] + saved["media"]:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    per_class = saved["models"]["adam"]["test"]["per_class"]
    assert set(per_class) == set(doc["classes"])
    assert all({"tp", "fp", "fn", "tn", "ap50"} <= set(c) for c in per_class.values())
    # a rerun reuses the data and the trained checkpoints: the same scores, no new renders
    stamp = (tmp_path / "data" / "train" / "annotations.json").stat().st_mtime_ns
    again = detection.run(cfg, tmp_path, progress=False)
    assert (tmp_path / "data" / "train" / "annotations.json").stat().st_mtime_ns == stamp
    assert again["models"]["adam"]["test"]["map50"] == doc["models"]["adam"]["test"]["map50"]
    # ... and reports the training time of the run behind the checkpoints, not the rerun's
    first, second = doc["models"]["adam"]["train_s"], again["models"]["adam"]["train_s"]
    assert second == pytest.approx(first, abs=1.0)  # the clock stops at the last checkpoint
    assert json.loads((tmp_path / "checkpoints" / "adam" / "train_seconds.json").read_text())


def test_config_validation():
    with pytest.raises(ValueError, match="paper"):
        config_lib.load(CONFIG_DIR / "detection_a.yaml", detection.Config, ["paper=c"])
    with pytest.raises(ValueError, match="model.kind"):
        config_lib.load(CONFIG_DIR / "detection_a.yaml", detection.Config, ["model.kind=rcnn"])
    with pytest.raises(ValueError, match="optimisers"):
        config_lib.load(CONFIG_DIR / "detection_a.yaml", detection.Config, ["train.optimisers=[]"])
