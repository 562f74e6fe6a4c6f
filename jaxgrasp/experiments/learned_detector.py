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
from jaxgrasp.perception import checks, coco
from jaxgrasp.perception.detect import Detection


def load_training_arrays(
    annotations: str | Path, image_side: int, max_boxes: int = 16
) -> tuple[detector_train.Dataset, list[str]]:
    """Read a COCO dataset (``coco.load_dataset``; images relative to its folder) into a
    ``detector_train.Dataset`` at ``image_side`` px and the class names (category order).
    Objects beyond ``max_boxes`` in an image raise ValueError (raise the limit)."""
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
    return detector_train.Dataset(images, boxes, labels, valid), [c["name"] for c in cats]


class LearnedDetector:
    """A trained detector as a ``Detector``.

    Args:
      spec: the network at its input side (``ssd.SSDSpec`` or ``yolo.YOLOSpec``, as trained).
      variables: its trained variables.
      class_names: label of each class index.
      score_threshold, iou_threshold, max_out: decoding (the spec's ``decode``).

    ``detect(rgb)`` takes a (H, W, 3) uint8 RGB image and returns the detections above the
    threshold, best first, each with its box in pixels and a box-shaped mask (the box detectors
    give no outline). ``detect_batch`` takes (B, H, W, 3) and returns one list per image.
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
    ):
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
        return [self._to_detections(b[v], s[v], c[v], H, W)
                for b, s, c, v in zip(boxes, scores, classes, valid, strict=True)]  # fmt: skip

    def _to_detections(self, boxes, scores, classes, H: int, W: int) -> list[Detection]:
        out = []
        for b, s, c in zip(boxes, scores, classes, strict=True):
            x0, x1 = (np.clip(b[[0, 2]], 0.0, 1.0) * W).round().astype(int)
            y0, y1 = (np.clip(b[[1, 3]], 0.0, 1.0) * H).round().astype(int)
            if x1 <= x0 or y1 <= y0:
                continue
            mask = np.zeros((H, W), bool)
            mask[y0:y1, x0:x1] = True
            out.append(Detection(self.class_names[int(c)], float(s), mask,
                                 (int(x0), int(y0), int(x1 - x0), int(y1 - y0))))  # fmt: skip
        return out
