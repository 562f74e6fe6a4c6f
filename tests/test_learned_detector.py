"""The SSD as a Detector, and COCO files read into training arrays."""

import json

import jax
import numpy as np
import pytest

from jaxgrasp.experiments import learned_detector as ld
from jaxgrasp.learning import detector_train as dt
from jaxgrasp.learning import ssd, yolo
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


@needs_egl
def test_foreground_is_the_union_of_the_instance_masks(rendered, tmp_path):
    from pycocotools import mask as mask_utils

    data, _ = ld.load_training_arrays(rendered, 64, foreground=True)
    coco = json.loads(rendered.read_text())
    assert data.foreground.shape == (3, 64, 64) and data.foreground.dtype == bool
    for n, im in enumerate(coco["images"]):
        union = np.zeros((im["height"], im["width"]), bool)
        for a in coco["annotations"]:
            if a["image_id"] == im["id"]:
                rle = {**a["segmentation"], "counts": a["segmentation"]["counts"].encode()}
                union |= mask_utils.decode(rle).astype(bool)
        # each mask pixel fraction survives the resize to within a few pixels of 64 x 64
        assert abs(data.foreground[n].mean() - union.mean()) < 0.01
        assert data.foreground[n].any()
    assert ld.load_training_arrays(rendered, 64)[0].foreground is None
    coco["annotations"][0]["segmentation"]["counts"] = 17  # not an RLE string
    bad = rendered.parent / "bad.json"
    bad.write_text(json.dumps(coco))
    with pytest.raises(ValueError, match="corrupt RLE"):
        ld.load_training_arrays(bad, 64, foreground=True)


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
    with pytest.raises(ValueError, match="masks"):
        ld.LearnedDetector(spec, variables, ["a", "b"], masks="outline")


# another detector instance compiles its forward again (~10 s beside another worker)
@pytest.mark.slow
def test_grabcut_masks_lie_inside_their_boxes():
    """The same detections with each detection's outline inside its box."""
    model = ssd.SSD(num_classes=2, width=4)
    variables = jax.jit(model.init)(jax.random.key(0), np.zeros((1, 64, 64, 3), np.float32))
    spec = ssd.SSDSpec(model, 64)
    det = ld.LearnedDetector(spec, variables, ["a", "b"], score_threshold=0.0, max_out=5)
    rgb = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    out = det.detect(rgb)
    cut = ld.LearnedDetector(spec, variables, ["a", "b"], score_threshold=0.0, max_out=5,
                             masks="grabcut")  # fmt: skip
    for d, c in zip(out, cut.detect(rgb), strict=True):
        x, y, w, h = d.bbox
        assert c.bbox == d.bbox and c.mask.shape == (480, 640)
        assert 0 < c.mask.sum() <= w * h + 16 * (w + h + 32)  # the box grown by the margin


def test_a_saved_detector_loads_and_detects_the_same(tmp_path):
    """save / load: the same detections from the loaded SSD; a YOLO spec's anchors and class
    weights come back; corrupt or mismatched files are refused by name."""
    model = ssd.SSD(num_classes=2, width=4)
    variables = jax.jit(model.init)(jax.random.key(0), np.zeros((1, 64, 64, 3), np.float32))
    spec = ssd.SSDSpec(model, 64, aspect_ratios=(1.0, 4.0, 0.25))
    ld.save(tmp_path / "ssd", spec, variables, ["a", "b"])
    det = ld.load(tmp_path / "ssd", score_threshold=0.0, max_out=5)
    np.testing.assert_array_equal(det.spec.priors, spec.priors)
    rgb = np.random.default_rng(1).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    mine = ld.LearnedDetector(spec, variables, ["a", "b"], score_threshold=0.0, max_out=5)
    assert [(d.label, d.bbox) for d in det.detect(rgb)] == [
        (d.label, d.bbox) for d in mine.detect(rgb)
    ]
    # YOLO: the spec round trip and the variables (traced shapes only, nothing compiled)
    ym = yolo.YOLO(num_classes=3, anchors_per_cell=1, head_strides=(16,), width=4)
    ys = yolo.YOLOSpec(ym, 32, np.array([[[0.3, 0.2]]], np.float32), np.array([1.0, 2.0, 0.5]))
    shapes = jax.eval_shape(ym.init, jax.random.key(0), np.zeros((1, 32, 32, 3)))
    yv = jax.tree.map(lambda a: np.full(a.shape, 0.5, a.dtype), shapes)
    back = ld.load(ld.save(tmp_path / "yolo", ys, yv, ["p", "q", "r"]))
    assert back.spec.model == ym and back.class_names == ["p", "q", "r"]
    np.testing.assert_array_equal(back.spec.anchors_wh, ys.anchors_wh)
    np.testing.assert_array_equal(back.spec.lam, ys.lam)
    # refusals
    with pytest.raises(ValueError, match="not a saved detector"):
        ld.load(tmp_path / "nothing")
    (tmp_path / "yolo" / "variables.msgpack").write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="variables.msgpack"):
        ld.load(tmp_path / "yolo")
    meta = json.loads((tmp_path / "ssd" / "detector.json").read_text())
    meta["spec"]["width"] = 8
    (tmp_path / "ssd" / "detector.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="do not fit"):
        ld.load(tmp_path / "ssd")
    (tmp_path / "ssd" / "detector.json").write_text(json.dumps({"format": 1, "spec": {"kind": 3}}))
    with pytest.raises(ValueError, match="kind"):
        ld.load(tmp_path / "ssd")
