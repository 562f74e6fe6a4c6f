"""The learned detector at the pipelines' boundary: a trained SSD or YOLO as a ``Detector``
(``detect(rgb) -> [Detection]``, as the colour detector), and a COCO dataset on disk read into
the in-memory arrays ``detector_train`` trains on.

Images are resized to the network's square input (``image_side``; the 4:3 camera image is
squeezed, in training and at detection alike) and boxes are kept in image fractions, so that a
detection maps back to the original image's pixels by its width and height.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning import detector_train
from jaxgrasp.perception import checks, coco, segment
from jaxgrasp.perception.detect import Detection


def load_training_arrays(
    annotations: str | Path, image_side: int, max_boxes: int = 16, foreground: bool = False
) -> tuple[detector_train.Dataset, list[str]]:
    """Read a COCO dataset (``coco.load_dataset``; images relative to its folder) into a
    ``detector_train.Dataset`` at ``image_side`` px and the class names (category order).
    Objects beyond ``max_boxes`` in an image raise ValueError (raise the limit). With
    ``foreground``, also the union of each image's instance masks (RLE segmentations, which
    every annotation must then carry) at ``image_side`` px."""
    path = Path(annotations)
    data = coco.load_dataset(path)
    cats = sorted(data["categories"], key=lambda c: c["id"])
    index = {c["id"]: k for k, c in enumerate(cats)}
    by_image: dict[int, list] = {im["id"]: [] for im in data["images"]}
    for a in data["annotations"]:
        by_image[a["image_id"]].append(a)
    N, S = len(data["images"]), int(image_side)
    images = np.zeros((N, S, S, 3), np.float32)
    boxes = np.zeros((N, max_boxes, 4), np.float32)
    labels = np.zeros((N, max_boxes), np.int32)
    valid = np.zeros((N, max_boxes), bool)
    fg = np.zeros((N, S, S), bool) if foreground else None
    for n, im in enumerate(data["images"]):
        file = (path.parent / im["file_name"]).resolve()
        if path.parent.resolve() not in file.parents:
            raise ValueError(f"{path}: image {im['file_name']!r} lies outside the dataset folder")
        bgr = cv2.imread(str(file), cv2.IMREAD_COLOR)
        if bgr is None or bgr.shape[:2] != (im["height"], im["width"]):
            raise ValueError(f"{path}: image {im['file_name']!r} is missing, unreadable or not "
                             f"{im['width']} x {im['height']}")  # fmt: skip
        rgb = cv2.cvtColor(cv2.resize(bgr, (S, S), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
        images[n] = rgb / 255.0
        anns = by_image[im["id"]]
        if len(anns) > max_boxes:
            raise ValueError(f"image {im['id']} has {len(anns)} objects > max_boxes {max_boxes}")
        for k, a in enumerate(anns):
            x, y, w, h = a["bbox"]
            W, H = im["width"], im["height"]
            boxes[n, k] = [x / W, y / H, (x + w) / W, (y + h) / H]
            labels[n, k], valid[n, k] = index[a["category_id"]], True
        if fg is not None:
            fg[n] = _union_mask(path, anns, im["width"], im["height"], S)
    return detector_train.Dataset(images, boxes, labels, valid, fg), [c["name"] for c in cats]


def _union_mask(path: Path, anns: list, width: int, height: int, side: int) -> np.ndarray:
    # (side, side) bool: any of the annotations' RLE masks, resized as the image is
    from pycocotools import mask as mask_utils

    union = np.zeros((height, width), np.uint8)
    for a in anns:
        rle = a.get("segmentation")
        if not isinstance(rle, dict) or list(rle.get("size", [])) != [height, width]:
            raise ValueError(f"{path}: annotation {a['id']} has no RLE mask of the image's size")
        try:
            union |= mask_utils.decode({"size": rle["size"], "counts": rle["counts"].encode()})
        except (KeyError, AttributeError, TypeError, ValueError) as err:
            raise ValueError(f"{path}: annotation {a['id']} has a corrupt RLE mask") from err
    return cv2.resize(union, (side, side), interpolation=cv2.INTER_NEAREST).astype(bool)


class LearnedDetector:
    """A trained detector as a ``Detector``.

    Args:
      spec: the network at its input side (``ssd.SSDSpec`` or ``yolo.YOLOSpec``, as trained).
      variables: its trained variables.
      class_names: label of each class index.
      score_threshold, iou_threshold, max_out: decoding (the spec's ``decode``).
      masks: each detection's mask: "box" (the box itself; box detectors give no outline) or
        "grabcut" (``perception.mask_in_box``: the object's outline inside the box, what an
        orientation fit from the mask's moments needs; a few ms per detection).

    ``detect(rgb)`` takes a (H, W, 3) uint8 RGB image and returns the detections above the
    threshold, best first, each with its box in pixels and its mask. ``detect_batch`` takes
    (B, H, W, 3) and returns one list per image.
    """

    def __init__(
        self,
        spec: detector_train.Spec,
        variables,
        class_names: Sequence[str],
        *,
        score_threshold: float = 0.5,
        iou_threshold: float = 0.45,
        max_out: int = 50,
        masks: str = "box",
    ):
        if masks not in ("box", "grabcut"):
            raise ValueError(f"masks must be 'box' or 'grabcut', got {masks!r}")
        self.masks = masks
        if len(class_names) != spec.num_classes:
            raise ValueError(
                f"class_names must name the model's {spec.num_classes} classes, got "
                f"{len(class_names)}"
            )
        self.spec, self.class_names = spec, list(class_names)
        self.side = int(spec.image_side)

        def forward(variables, x):
            return spec.decode(spec.model.apply(variables, x), score_threshold, iou_threshold,
                               max_out)  # fmt: skip

        self._variables = variables
        self._forward = jax.jit(forward)

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        rgb = checks.image(rgb, "rgb", channels=(3,))
        return self.detect_batch(rgb[None])[0]

    def detect_batch(self, rgb: np.ndarray) -> list[list[Detection]]:
        rgb = np.asarray(rgb)
        if rgb.ndim != 4 or rgb.shape[0] < 1:
            raise ValueError(f"rgb must be (B, H, W, 3) with B >= 1, got {rgb.shape}")
        for im in rgb[:1]:
            checks.image(im, "rgb", channels=(3,))
        H, W = rgb.shape[1:3]
        x = np.stack([cv2.resize(im, (self.side, self.side), interpolation=cv2.INTER_AREA)
                      for im in rgb])  # fmt: skip
        det = self._forward(self._variables, jnp.asarray(x, jnp.float32) / 255.0)
        boxes, scores = np.asarray(det.boxes), np.asarray(det.scores)
        classes, valid = np.asarray(det.classes), np.asarray(det.valid)
        per_image = zip(rgb, boxes, scores, classes, valid, strict=True)
        return [self._to_detections(im, b[v], s[v], c[v]) for im, b, s, c, v in per_image]

    def _to_detections(self, rgb, boxes, scores, classes) -> list[Detection]:
        H, W = rgb.shape[:2]
        out = []
        for b, s, c in zip(boxes, scores, classes, strict=True):
            x0, x1 = (np.clip(b[[0, 2]], 0.0, 1.0) * W).round().astype(int)
            y0, y1 = (np.clip(b[[1, 3]], 0.0, 1.0) * H).round().astype(int)
            if x1 <= x0 or y1 <= y0:
                continue
            bbox = (int(x0), int(y0), int(x1 - x0), int(y1 - y0))
            if self.masks == "grabcut" and min(bbox[2:]) >= 2:
                mask = segment.mask_in_box(rgb, bbox)
            else:
                mask = np.zeros((H, W), bool)
                mask[y0:y1, x0:x1] = True
            out.append(Detection(self.class_names[int(c)], float(s), mask, bbox))
        return out


_FORMAT = 1  # detector.json's layout version


def _describe(spec: detector_train.Spec) -> dict:
    """The settings that rebuild ``spec`` (JSON types only)."""
    from jaxgrasp.learning import ssd, yolo

    m = spec.model
    if isinstance(spec, ssd.SSDSpec):
        return {"kind": "ssd", "num_classes": m.num_classes, "width": m.width,
                "boxes_per_cell": m.boxes_per_cell, "image_side": int(spec.image_side),
                "scales": [float(v) for v in spec.scales], "box_weight": float(spec.box_weight),
                "aspect_ratios": [float(v) for v in spec.aspect_ratios]}  # fmt: skip
    if isinstance(spec, yolo.YOLOSpec):
        ratio = None if spec.match_ratio is None else float(spec.match_ratio)
        return {"kind": "yolo", "num_classes": m.num_classes,
                "anchors_per_cell": m.anchors_per_cell, "head_strides": list(m.head_strides),
                "backbone": m.backbone, "width": m.width, "image_side": int(spec.image_side),
                "anchors_wh": np.asarray(spec.anchors_wh, float).tolist(),
                "class_weights": np.asarray(spec.lam, float).tolist(),
                "ignore_iou": float(spec.ignore_iou),
                "match_ratio": ratio}  # fmt: skip
    raise ValueError(f"spec must be an ssd.SSDSpec or yolo.YOLOSpec, got {type(spec).__name__}")


def _rebuild(d: dict) -> detector_train.Spec:
    from jaxgrasp.learning import ssd, yolo

    try:
        if d["kind"] == "ssd":
            model = ssd.SSD(int(d["num_classes"]), int(d["width"]), int(d["boxes_per_cell"]))
            return ssd.SSDSpec(model, int(d["image_side"]), tuple(d["scales"]),
                               float(d["box_weight"]), tuple(d["aspect_ratios"]))  # fmt: skip
        if d["kind"] == "yolo":
            model = yolo.YOLO(int(d["num_classes"]), int(d["anchors_per_cell"]),
                              tuple(int(s) for s in d["head_strides"]), str(d["backbone"]),
                              int(d["width"]))  # fmt: skip
            return yolo.YOLOSpec(model, int(d["image_side"]),
                                 np.asarray(d["anchors_wh"], np.float32),
                                 np.asarray(d["class_weights"], np.float32),
                                 float(d["ignore_iou"]), d.get("match_ratio"))  # fmt: skip
    except (KeyError, TypeError) as e:
        raise ValueError(f"detector.json: spec is malformed ({e!r})") from None
    raise ValueError(f"detector.json: kind must be 'ssd' or 'yolo', got {d.get('kind')!r}")


def save(folder: str | Path, spec: detector_train.Spec, variables, class_names) -> Path:
    """Write a trained detector to ``folder``: ``detector.json`` (the spec's settings and the
    class names) and ``variables.msgpack`` (flax's msgpack of the variables; no pickle).
    Both are written atomically. Returns the folder; ``load`` reads it back."""
    from flax import serialization

    from jaxgrasp import io

    if len(class_names) != spec.num_classes:
        raise ValueError(f"class_names must name the model's {spec.num_classes} classes")
    folder = Path(folder)
    meta = {"format": _FORMAT, "spec": _describe(spec), "class_names": list(class_names)}
    with io.atomic_path(folder / "variables.msgpack") as tmp:
        tmp.write_bytes(serialization.msgpack_serialize(jax.device_get(variables)))
    io.write_json_atomic(meta, folder / "detector.json")
    return folder


def load(folder: str | Path, **settings) -> LearnedDetector:
    """The detector ``save`` wrote to ``folder``, as a ``LearnedDetector`` (``settings``: its
    keyword arguments, e.g. ``score_threshold``, ``masks``). The variables must have the
    structure, shapes and dtypes of the network the spec describes."""
    import json

    from flax import serialization

    folder = Path(folder)
    try:
        meta = json.loads((folder / "detector.json").read_text())
        blob = (folder / "variables.msgpack").read_bytes()
    except (OSError, ValueError) as e:
        raise ValueError(f"{folder}: not a saved detector ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        raise ValueError(f"{folder}/detector.json: format must be {_FORMAT}")
    spec = _rebuild(meta.get("spec") or {})
    side = spec.image_side
    like = jax.eval_shape(spec.model.init, jax.random.key(0), jnp.zeros((1, side, side, 3)))
    try:
        variables = serialization.msgpack_restore(blob)
    except Exception as e:  # msgpack raises several types for corrupt bytes
        raise ValueError(f"{folder}/variables.msgpack: unreadable ({e})") from None
    want = jax.tree.map(lambda a: (a.shape, str(a.dtype)), like)
    try:
        got = jax.tree.map(lambda a: (np.shape(a), str(np.asarray(a).dtype)), variables)
    except TypeError:
        got = None
    if got != want:
        raise ValueError(f"{folder}/variables.msgpack: variables do not fit the spec's network")
    return LearnedDetector(spec, variables, meta.get("class_names") or [], **settings)
