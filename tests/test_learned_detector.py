"""The SSD as a Detector, and COCO files read into training arrays."""

import json

import jax
import numpy as np
import pytest

from jaxgrasp.experiments import learned_detector as ld
from jaxgrasp.learning import detector_train as dt
from jaxgrasp.learning import ssd
from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    if not EGL_OK:
        pytest.skip(EGL_WHY)
    return dd.write_dataset(tmp_path_factory.mktemp("det") / "train", 3, seed=2, progress=False)


@needs_egl
def test_coco_files_become_training_arrays(rendered):
    data, names = ld.load_training_arrays(rendered, 64)
    coco = json.loads(rendered.read_text())
    assert data.images.shape == (3, 64, 64, 3) and names[0] == "attractor"
    assert int(data.valid.sum()) == len(coco["annotations"])
    a = coco["annotations"][0]  # its box in fractions, back in pixels
    x, y, w, h = a["bbox"]
    n = a["image_id"] - 1
    k = [b["id"] for b in coco["annotations"] if b["image_id"] == a["image_id"]].index(a["id"])
    np.testing.assert_allclose(data.boxes[n, k] * [640, 480, 640, 480], [x, y, x + w, y + h],
                               atol=1e-3)  # fmt: skip
    assert names[int(data.labels[n, k])] == next(
        c["name"] for c in coco["categories"] if c["id"] == a["category_id"]
    )
    dt.check_dataset(data, len(names))
    with pytest.raises(ValueError, match="max_boxes"):
        ld.load_training_arrays(rendered, 64, max_boxes=1)


def test_images_outside_the_dataset_folder_are_refused(tmp_path):
    data = {
        "images": [{"id": 1, "file_name": "../secret.png", "width": 4, "height": 4}],
        "annotations": [],
        "categories": [{"id": 1, "name": "a"}],
    }
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "a.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="outside the dataset folder"):
        ld.load_training_arrays(tmp_path / "d" / "a.json", 32)


def test_detect_returns_detections_in_pixels():
    model = ssd.SSD(num_classes=2, width=4)
    variables = jax.jit(model.init)(jax.random.key(0), np.zeros((1, 64, 64, 3), np.float32))
    spec = ssd.SSDSpec(model, 64)
    det = ld.LearnedDetector(spec, variables, ["a", "b"], score_threshold=0.0, max_out=5)
    rgb = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    out = det.detect(rgb)
    assert 1 <= len(out) <= 5
    for d in out:
        x, y, w, h = d.bbox
        assert d.label in ("a", "b") and 0.0 <= d.confidence <= 1.0
        assert d.mask.shape == (480, 640) and d.mask.sum() == w * h
        assert 0 <= x and x + w <= 640 and 0 <= y and y + h <= 480
    with pytest.raises(ValueError, match="rgb must be uint8"):
        det.detect(rgb.astype(np.float32))
    with pytest.raises(ValueError, match="class_names"):
        ld.LearnedDetector(spec, variables, ["a"])
    batch = det.detect_batch(np.stack([rgb, rgb[::-1]]))
    assert len(batch) == 2 and [d.bbox for d in batch[0]] == [d.bbox for d in out]
