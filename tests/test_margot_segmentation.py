"""Paper C's Table 3 reproduction: the config, the classical Otsu baseline on drawn parts, the
test ROIs, and a tiny run end to end with its resume (slow)."""

import json

import cv2
import numpy as np
import pytest

from jaxgrasp import config
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import margot_segmentation as X
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()


def test_the_config_loads_and_rejects_bad_values():
    cfg = config.load(CONFIG_DIR / "margot_segmentation.yaml", X.Config)
    assert cfg.side % 32 == 0 and cfg.finetune.steps > 0
    for overrides, match in [
        (["experiment=margot-depth"], "experiment"),
        (["side=40"], "side"),
        (["frames.metallic_test=0"], "frames.metallic_test"),
    ]:
        with pytest.raises(ValueError, match=match):
            config.load(CONFIG_DIR / "margot_segmentation.yaml", X.Config, overrides)


@pytest.mark.parametrize("part, ground", [(40, 200), (220, 70)])
def test_the_otsu_baseline_finds_a_drawn_part_darker_or_brighter_than_its_ground(part, ground):
    rng = np.random.default_rng(0)
    frame = np.clip(ground + rng.normal(0, 6, (240, 320, 3)), 0, 255).astype(np.uint8)
    truth = np.zeros((240, 320), np.uint8)
    rect = cv2.boxPoints(((160.0, 120.0), (70.0, 40.0), 25.0)).astype(np.int32)
    cv2.fillPoly(truth, [rect], 1)
    frame[truth > 0] = part
    ys, xs = np.nonzero(truth)
    box = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
    from jaxgrasp.perception import mask_iou

    assert mask_iou(X.otsu_baseline(frame, box, 1.4), truth) > 0.95


class _Set:
    """Two crops' frames: objects of known boxes."""

    def __init__(self):
        self.images = np.zeros((2, 32, 32, 3), np.uint8)
        self.frame = np.array([0, 0])
        seg = -np.ones((1, 100, 100), np.int16)
        seg[0, 10:30, 20:60] = 3  # box (20, 10, 40, 20)
        seg[0, 50:90, 50:70] = 4  # box (50, 50, 20, 40)
        self.segmentation, self.geom = seg, np.array([3, 4])

    def full_mask(self, i):
        return self.segmentation[self.frame[i]] == self.geom[i]


def test_test_rois_are_the_true_boxes_moved_and_scaled_by_at_most_ten_percent():
    boxes = X.roi_boxes(_Set(), seed=0)
    np.testing.assert_array_equal(boxes, X.roi_boxes(_Set(), seed=0))  # deterministic
    for (x, y, w, h), (tx, ty, tw, th) in zip(
        boxes, [(20, 10, 40, 20), (50, 50, 20, 40)], strict=True
    ):
        assert 0.9 * tw - 1e-9 <= w <= 1.1 * tw + 1e-9 and 0.9 * th - 1e-9 <= h <= 1.1 * th + 1e-9
        assert abs(x + w / 2 - (tx + tw / 2)) <= 0.1 * tw + 1e-9
        assert abs(y + h / 2 - (ty + th / 2)) <= 0.1 * th + 1e-9


@pytest.mark.slow
@pytest.mark.skipif(not EGL_OK, reason=EGL_WHY)
def test_a_tiny_run_end_to_end_and_its_resume(tmp_path):
    cfg = config.load(CONFIG_DIR / "margot_segmentation.yaml", X.Config)
    cfg = config.with_overrides(cfg, cfg.quick + ["width.mid=4", "width.out=8", "side=32"])
    result = X.run(cfg, tmp_path, progress=False)
    rows = {r["metric"]: r for r in result["rows"]}
    main = ("(1) generic", "(2) fine-tuned", "classical")  # Table 3's rows, not per material
    iou = [v for k, v in rows.items() if k.startswith(main) and k.endswith(": IoU mean")]
    assert len(iou) == 3 and all(0.0 <= r["ours"] <= 1.0 for r in iou)
    assert json.loads((tmp_path / "results.json").read_text())["reproduction"] == (
        "margot-segmentation"
    )
    from jaxgrasp.experiments import salient_segmenter

    seg = salient_segmenter.load(tmp_path / "segmenters" / "finetuned")
    assert seg.side == 32
    # a second run reads the rendered sets and the finished checkpoints back: same numbers
    again = X.run(cfg, tmp_path, progress=False)
    assert [r["ours"] for r in again["rows"][:6]] == [r["ours"] for r in result["rows"][:6]]
