"""COCO datasets and metrics: pycocotools on constructed cases with known answers."""

import json

import numpy as np
import pytest

from jaxgrasp.perception import coco


def _dataset():
    return {
        "images": [{"id": 1, "file_name": "a.png", "width": 100, "height": 100}],
        "annotations": [
            {"id": 1, "image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20]},
            {"id": 2, "image_id": 1, "category_id": 1, "bbox": [50, 50, 20, 20]},
            {"id": 3, "image_id": 1, "category_id": 2, "bbox": [5, 60, 30, 30]},
        ],
        "categories": [{"id": 1, "name": "cube"}, {"id": 2, "name": "ring"}],
    }


def test_perfect_detections_score_one():
    data = _dataset()
    dets = [{**a, "score": 0.9} for a in data["annotations"]]
    s = coco.evaluate(data, dets)
    assert s.map == pytest.approx(1.0) and s.map50 == pytest.approx(1.0)
    assert set(s.per_class) == {"cube", "ring"}
    for ap in s.per_class.values():
        assert ap["ap"] == pytest.approx(1.0) and ap["ap50"] == pytest.approx(1.0)


def test_a_known_imperfect_set():
    """cube: one exact hit (score 0.9), then a false positive (0.8), the other cube missed:
    precision 1 up to recall 0.5, none beyond, so COCO's 101-point AP is 51 / 101 at every IoU
    threshold; ring: exact, AP 1."""
    data = _dataset()
    dets = [
        {"image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20], "score": 0.9},
        {"image_id": 1, "category_id": 1, "bbox": [80, 0, 10, 10], "score": 0.8},
        {"image_id": 1, "category_id": 2, "bbox": [5, 60, 30, 30], "score": 0.7},
    ]
    s = coco.evaluate(data, dets)
    assert s.per_class["cube"]["ap"] == pytest.approx(51 / 101)
    assert s.per_class["cube"]["ap50"] == pytest.approx(51 / 101)
    assert s.map == pytest.approx((51 / 101 + 1.0) / 2)
    assert coco.evaluate(data, []).map == 0.0


def test_table4_columns_count_by_hand():
    """Two images. cube: image 1 has two cubes, one hit at 0.9, one hit at 0.5 (below the
    threshold 0.85: a miss), a false positive at 0.95; image 2 has no cube and no cube
    detection (a true negative). ring: image 1's ring hit at 0.87; image 2 a confident ring
    detection where there is none (FP)."""
    data = _dataset()
    data["images"].append({"id": 2, "file_name": "b.png", "width": 100, "height": 100})
    dets = [
        {"image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20], "score": 0.9},
        {"image_id": 1, "category_id": 1, "bbox": [51, 50, 20, 20], "score": 0.5},
        {"image_id": 1, "category_id": 1, "bbox": [80, 0, 10, 10], "score": 0.95},
        {"image_id": 1, "category_id": 2, "bbox": [5, 60, 30, 30], "score": 0.87},
        {"image_id": 2, "category_id": 2, "bbox": [5, 60, 30, 30], "score": 0.99},
    ]
    c = coco.evaluate(data, dets, confidence=0.85).per_class
    cube, ring = c["cube"], c["ring"]
    assert (cube["tp"], cube["fp"], cube["fn"], cube["tn"]) == (1, 1, 1, 1)
    assert cube["conf"] == pytest.approx(0.9)
    assert cube["prec"] == pytest.approx(0.5) and cube["rec"] == pytest.approx(0.5)
    assert cube["acc"] == pytest.approx(2 / 4) and cube["f1"] == pytest.approx(0.5)
    assert (ring["tp"], ring["fp"], ring["fn"], ring["tn"]) == (1, 1, 0, 0)
    assert ring["prec"] == pytest.approx(0.5) and ring["rec"] == pytest.approx(1.0)
    assert ring["f1"] == pytest.approx(2 / 3)
    none = coco.evaluate(data, [], confidence=0.85).per_class["cube"]
    assert (none["tp"], none["fn"], none["tn"]) == (0, 2, 1) and none["rec"] == 0.0


def test_rle_masks_and_the_file_round_trip(tmp_path):
    mask = np.zeros((100, 100), bool)
    mask[10:30, 10:30] = True
    rle = coco.mask_to_rle(mask)
    from pycocotools import mask as mask_utils

    back = mask_utils.decode({"size": rle["size"], "counts": rle["counts"].encode()})
    np.testing.assert_array_equal(back.astype(bool), mask)
    data = _dataset()
    data["annotations"][0]["segmentation"] = rle
    path = coco.write_dataset(data, tmp_path / "d.json")
    assert coco.load_dataset(path) == json.loads(json.dumps(data))


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda d: d.pop("images"), "'images' must be a list"),
        (lambda d: d["annotations"][0].update(category_id=9), "unknown category 9"),
        (lambda d: d["annotations"][0].update(image_id=7), "unknown image 7"),
        (lambda d: d["annotations"][1].update(bbox=[90, 90, 20, 20]), "bad bbox"),
        (lambda d: d["annotations"][1].update(bbox=[1, 1, float("nan"), 2]), "bad bbox"),
        (lambda d: d["annotations"][2].update(id=1), "annotation id 1 appears twice"),
        (lambda d: d["categories"].append({"id": 1, "name": "x"}), "category id 1"),
        (lambda d: d["images"][0].update(width=0), "positive integer size"),
    ],
)
def test_bad_datasets_are_refused(change, match, tmp_path):
    data = _dataset()
    change(data)
    with pytest.raises(ValueError, match=match):
        coco.check_dataset(data)


def test_corrupt_files_and_bad_detections(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable COCO JSON"):
        coco.load_dataset(tmp_path / "x.json")
    (tmp_path / "y.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        coco.load_dataset(tmp_path / "y.json")
    with pytest.raises(ValueError, match="finite 'score'"):
        coco.evaluate(_dataset(), [{"image_id": 1, "category_id": 1, "bbox": [1, 1, 2, 2]}])
