"""COCO-format detection data and its metrics: datasets written and read as COCO JSON (so that
any tool reads our renders), and COCO mAP / mAP@0.5 per class by pycocotools, the reference
implementation (no hand-rolled AP).

A dataset is the usual COCO dict: ``images`` (id, file_name, width, height), ``annotations``
(id, image_id, category_id, bbox = [x, y, w, h] px from the top-left corner, area, iscrowd,
optionally segmentation as RLE) and ``categories`` (id, name). Detections are a list of dicts
(image_id, category_id, bbox, score).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from jaxgrasp.io import write_json_atomic

_IMAGE_KEYS = ("id", "width", "height", "file_name")
_ANNOTATION_KEYS = ("id", "image_id", "category_id", "bbox")


def mask_to_rle(mask: np.ndarray) -> dict:
    """COCO run-length encoding of a (H, W) bool mask, JSON-ready (counts as a string)."""
    from pycocotools import mask as mask_utils

    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask must be (H, W), got shape {m.shape}")
    rle = mask_utils.encode(np.asfortranarray(m.astype(np.uint8)))
    return {"size": [int(v) for v in rle["size"]], "counts": rle["counts"].decode("ascii")}


def check_dataset(data: dict, where: str = "dataset") -> dict:
    """Validate a COCO dataset dict (from an untrusted file): the three lists, their keys, unique
    ids, finite non-negative boxes inside their image, annotations of known images and
    categories. Returns it; raises ValueError naming the first problem."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: a COCO dataset is a JSON object, got {type(data).__name__}")
    for key in ("images", "annotations", "categories"):
        if not isinstance(data.get(key), list):
            raise ValueError(f"{where}: '{key}' must be a list")
    cats = {}
    for c in data["categories"]:
        if not isinstance(c, dict) or not isinstance(c.get("id"), int) or "name" not in c:
            raise ValueError(f"{where}: a category needs an integer 'id' and a 'name', got {c!r}")
        if c["id"] in cats:
            raise ValueError(f"{where}: category id {c['id']} appears twice")
        cats[c["id"]] = c["name"]
    images = {}
    for im in data["images"]:
        if not isinstance(im, dict) or any(k not in im for k in _IMAGE_KEYS):
            raise ValueError(f"{where}: an image needs {_IMAGE_KEYS}, got {im!r}")
        if im["id"] in images:
            raise ValueError(f"{where}: image id {im['id']} appears twice")
        if (
            not (isinstance(im["width"], int) and isinstance(im["height"], int))
            or min(im["width"], im["height"]) < 1
        ):
            raise ValueError(f"{where}: image {im['id']} has no positive integer size")
        images[im["id"]] = im
    seen = set()
    for a in data["annotations"]:
        if not isinstance(a, dict) or any(k not in a for k in _ANNOTATION_KEYS):
            raise ValueError(f"{where}: an annotation needs {_ANNOTATION_KEYS}, got {a!r}")
        if a["id"] in seen:
            raise ValueError(f"{where}: annotation id {a['id']} appears twice")
        seen.add(a["id"])
        if a["image_id"] not in images:
            raise ValueError(f"{where}: annotation {a['id']} names unknown image {a['image_id']}")
        if a["category_id"] not in cats:
            raise ValueError(
                f"{where}: annotation {a['id']} names unknown category {a['category_id']}"
            )
        b = a["bbox"]
        im = images[a["image_id"]]
        ok = (
            isinstance(b, list)
            and len(b) == 4
            and all(isinstance(v, int | float) and math.isfinite(v) for v in b)
            and b[0] >= 0
            and b[1] >= 0
            and b[2] > 0
            and b[3] > 0
            and b[0] + b[2] <= im["width"] + 1e-6
            and b[1] + b[3] <= im["height"] + 1e-6
        )
        if not ok:
            raise ValueError(f"{where}: annotation {a['id']} has a bad bbox {b!r}")
    return data


def load_dataset(path: str | Path) -> dict:
    """Read and validate a COCO JSON file (``check_dataset``)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{p}: not a readable COCO JSON file ({err})") from err
    return check_dataset(data, str(p))


def write_dataset(data: dict, path: str | Path) -> Path:
    """Validate and write a COCO dataset atomically."""
    check_dataset(data, str(path))
    write_json_atomic(data, path)
    return Path(path)


@dataclasses.dataclass(frozen=True)
class CocoScores:
    """COCO metrics of a detection run (pycocotools, bounding boxes).

    Attributes:
      map: mean AP over IoU 0.50:0.05:0.95 and the classes.
      map50: mean AP at IoU 0.5.
      per_class: class name -> {"ap": .., "ap50": ..} (NaN for a class without ground truth);
        with a ``confidence`` given to ``evaluate``, also paper A's Table 4 columns at that
        score threshold and IoU 0.5 (``table4_columns``).
    """

    map: float
    map50: float
    per_class: dict


def table4_columns(tp: int, fp: int, fn: int, tn: int, tp_scores: Sequence[float]) -> dict:
    """Paper A's Table 4 columns of one class from its counts at a score threshold: detections
    at or above it are true positives (matched by pycocotools at IoU 0.5) or false positives,
    unmatched objects false negatives, images with neither the class nor a detection of it true
    negatives. Conf: mean score of the true positives; Acc: (TP + TN) / (TP + TN + FP + FN);
    Prec, Rec, F1 as usual (NaN where undefined)."""

    def ratio(a, b):
        return a / b if b else float("nan")

    prec, rec = ratio(tp, tp + fp), ratio(tp, tp + fn)
    return {
        "tp": tp, "fp": fp, "fn": fn, "tn": tn,
        "conf": float(np.mean(tp_scores)) if len(tp_scores) else float("nan"),
        "acc": ratio(tp + tn, tp + tn + fp + fn),
        "prec": prec, "rec": rec,
        "f1": ratio(2 * prec * rec, prec + rec) if tp else (0.0 if fp + fn else float("nan")),
    }  # fmt: skip


def evaluate(dataset: dict, detections: Sequence[dict], confidence: float | None = None
             ) -> CocoScores:  # fmt: skip
    """COCO box mAP of ``detections`` against ``dataset`` (both as in the module docstring);
    with ``confidence``, also the Table 4 columns of each class at that score threshold."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    check_dataset(dataset)
    for d in detections:
        if not isinstance(d, dict) or any(k not in d for k in ("image_id", "category_id", "bbox")):
            raise ValueError(f"detections: each needs image_id, category_id, bbox, got {d!r}")
        if not (isinstance(d.get("score"), int | float) and math.isfinite(d["score"])):
            raise ValueError(f"detections: each needs a finite 'score', got {d!r}")
    names = {c["id"]: c["name"] for c in dataset["categories"]}
    quiet = contextlib.redirect_stdout(io.StringIO())  # pycocotools prints its progress
    with quiet:
        gt = COCO()
        gt.dataset = {
            **dataset,
            "annotations": [
                {**a, "area": a.get("area", a["bbox"][2] * a["bbox"][3]), "iscrowd": 0}
                for a in dataset["annotations"]
            ],
        }
        gt.createIndex()
        if not detections:
            empty = {"ap": 0.0, "ap50": 0.0}
            if confidence is not None:
                per_image = {}
                for a in dataset["annotations"]:
                    per_image.setdefault(a["category_id"], set()).add(a["image_id"])
                n_img = len(dataset["images"])
                return CocoScores(0.0, 0.0, {
                    n: {**empty, **table4_columns(0, 0, sum(1 for a in dataset["annotations"]
                                                            if a["category_id"] == c),
                                                  n_img - len(per_image.get(c, ())), [])}
                    for c, n in names.items()})  # fmt: skip
            return CocoScores(0.0, 0.0, {n: dict(empty) for n in names.values()})
        dt = gt.loadRes([dict(d) for d in detections])
        ev = COCOeval(gt, dt, iouType="bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    # precision: (T iou thresholds, R recall points, K classes, A areas, M max dets); -1 = none
    prec = ev.eval["precision"][:, :, :, 0, -1]
    per_class = {}
    for k, cat_id in enumerate(ev.params.catIds):
        p_all, p50 = prec[:, :, k], prec[0, :, k]
        per_class[names[cat_id]] = {
            "ap": float(np.mean(p_all)) if np.all(p_all > -1) else float("nan"),
            "ap50": float(np.mean(p50)) if np.all(p50 > -1) else float("nan"),
        }
    if confidence is not None:
        for cat_id, cols in _counts_at(ev, float(confidence), len(dataset["images"])).items():
            per_class[names[cat_id]].update(cols)
    return CocoScores(map=float(ev.stats[0]), map50=float(ev.stats[1]), per_class=per_class)


def _counts_at(ev, confidence: float, n_images: int) -> dict:
    # pycocotools' own matching (greedy by score, IoU 0.5 = threshold index 0, area "all"):
    # evalImgs runs over categories, then area ranges, then images
    n_area, imgs = len(ev.params.areaRng), ev.params.imgIds
    out = {}
    for k, cat_id in enumerate(ev.params.catIds):
        tp = fp = fn = 0
        flagged = 0  # images with the class or a confident detection of it
        scores = []
        for i in range(len(imgs)):
            e = ev.evalImgs[(k * n_area) * len(imgs) + i]
            if e is None:
                continue
            s = np.asarray(e["dtScores"], float)
            keep = (s >= confidence) & ~np.asarray(e["dtIgnore"][0], bool)
            hit = np.asarray(e["dtMatches"][0]) > 0
            tp_i = int(np.sum(keep & hit))
            n_gt = int(np.sum(~np.asarray(e["gtIgnore"], bool)))
            tp, fp, fn = tp + tp_i, fp + int(np.sum(keep & ~hit)), fn + n_gt - tp_i
            scores += s[keep & hit].tolist()
            flagged += int(n_gt > 0 or np.any(keep))
        out[cat_id] = table4_columns(tp, fp, fn, n_images - flagged, scores)
    return out
