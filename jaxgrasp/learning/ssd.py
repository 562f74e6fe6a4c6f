"""SSD detector of paper D on a small depthwise-separable backbone (flax.linen), its loss and its
decoding to boxes.

Paper D (Sec. 2.1) runs SSD on a MobileNet: ``k`` = 4 default boxes per cell of each feature
map, 3 x 3 convolutions predicting, per default box, the offsets [dcx, dcy, dw, dh] and the
class scores [c1..cN], default boxes matched to objects at IoU > 0.5, and the loss of its eq. 1,
cross entropy of the classes plus the squared error of the box offsets over the matched boxes.
Here the backbone is a MobileNet-style stack of depthwise-separable convolutions (no
pretrained weights are reachable offline: it trains from scratch on our renders), with heads on
three scales, and SSD's hard negative mining (the background boxes with the highest loss, three
per positive) keeps the background from swamping the class term.

Shapes: images (B, H, W, 3) float in [0, 1]; predictions (B, P, 4) offsets and (B, P, C + 1)
class logits (class 0 = background), P = the number of default boxes
(``boxes.default_boxes(model.feature_sizes(H), ...)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.learning import backbone, boxes

NEGATIVES_PER_POSITIVE = 3  # SSD's hard negative mining ratio


class SSD(nn.Module):
    """SSD with a depthwise-separable backbone and heads on its last three scales.

    Attributes:
      num_classes: object classes (background excluded).
      width: channels of the first layer; later stages double it up to 8x.
      boxes_per_cell: default boxes per cell (paper D: 4), len(aspect_ratios) + 1.
    """

    num_classes: int
    width: int = 16
    boxes_per_cell: int = 4

    # stride of the three feature maps the heads read, relative to the input
    STRIDES = backbone.STRIDES

    def feature_sizes(self, image_side: int) -> tuple[int, ...]:
        """Sides of the head feature maps for a square input of ``image_side`` px."""
        return tuple(-(-image_side // s) for s in self.STRIDES)

    @nn.compact
    def __call__(self, images: Float[Array, "B H W 3"], train: bool = False):
        if images.ndim != 4 or images.shape[-1] != 3:
            raise ValueError(f"images must be (B, H, W, 3), got {images.shape}")
        maps = backbone.MobileNetFeatures(self.width)(images, train)
        k, n = self.boxes_per_cell, self.num_classes + 1
        offsets, logits = [], []
        for m in maps:
            B = m.shape[0]
            offsets.append(nn.Conv(k * 4, (3, 3))(m).reshape(B, -1, 4))
            logits.append(nn.Conv(k * n, (3, 3))(m).reshape(B, -1, n))
        return jnp.concatenate(offsets, 1), jnp.concatenate(logits, 1)


class Loss(NamedTuple):
    """Paper D's eq. 1 terms, averaged over the positives of the batch."""

    total: jax.Array
    classes: jax.Array  # cross entropy of positives and mined negatives
    boxes: jax.Array  # squared error of the positives' offsets
    positives: jax.Array  # matched default boxes in the batch


def loss(
    offsets: Float[Array, "B P 4"],
    logits: Float[Array, "B P C1"],
    labels: Int[Array, "B P"],
    targets: Float[Array, "B P 4"],
    box_weight: float = 1.0,
) -> Loss:
    """Eq. 1: (cross entropy over positives and the hardest negatives + box_weight * squared
    offset error over positives) / positives. ``labels`` / ``targets`` from ``boxes.match``."""
    positive = labels > 0
    ce = -jnp.take_along_axis(jax.nn.log_softmax(logits), labels[..., None], -1)[..., 0]
    # hard negative mining per image: the NEGATIVES_PER_POSITIVE * n_pos background boxes of
    # highest loss (a rank below that count, by a double argsort)
    n_pos = jnp.sum(positive, axis=1, keepdims=True)
    neg_ce = jnp.where(positive, -jnp.inf, ce)
    rank = jnp.argsort(jnp.argsort(-neg_ce, axis=1), axis=1)
    negative = ~positive & (rank < NEGATIVES_PER_POSITIVE * jnp.maximum(n_pos, 1))
    denom = jnp.maximum(jnp.sum(positive), 1).astype(offsets.dtype)
    cls = jnp.sum(jnp.where(positive | negative, ce, 0.0)) / denom
    sq = jnp.sum(jnp.where(positive[..., None], (offsets - targets) ** 2, 0.0)) / denom
    return Loss(cls + box_weight * sq, cls, sq, jnp.sum(positive))


Detections = boxes.Detections  # decoded detections, as every learned detector returns


def decode_detections(
    offsets: Float[Array, "B P 4"],
    logits: Float[Array, "B P C1"],
    priors_cxcywh: Float[Array, "P 4"],
    score_threshold: float = 0.3,
    iou_threshold: float = 0.45,
    max_out: int = 50,
    candidates: int = 400,
) -> Detections:
    """Boxes, scores and classes after class-wise NMS: per default box its best object class
    and that class's softmax probability; the top ``candidates`` of them go through NMS."""
    probs = jax.nn.softmax(logits)[..., 1:]
    xyxy = boxes.decode(offsets, priors_cxcywh[None])
    return boxes.select(xyxy, jnp.max(probs, -1), jnp.argmax(probs, -1), score_threshold,
                        iou_threshold, max_out, candidates)  # fmt: skip


def priors_for(model: SSD, image_side: int, scales: Sequence[float] = (0.1, 0.25, 0.5),
               aspect_ratios: Sequence[float] = (1.0, 2.0, 0.5)):  # fmt: skip
    """The default boxes (P, 4) of ``model`` at a square input of ``image_side`` px: one scale
    per head, the aspect ratios (default 1, 2 and 1/2) plus the in-between square (k = 4)."""
    ratios = tuple(float(r) for r in aspect_ratios)
    if len(ratios) != model.boxes_per_cell - 1 or min(ratios) <= 0:
        raise ValueError(
            f"aspect_ratios must be {model.boxes_per_cell - 1} positive numbers "
            f"(boxes_per_cell - 1), got {tuple(aspect_ratios)}"
        )
    return jnp.asarray(boxes.default_boxes(model.feature_sizes(image_side), scales, ratios))


@dataclasses.dataclass(frozen=True, eq=False)
class SSDSpec:
    """An SSD at a square input side with its default boxes and loss weight: what training
    (``detector_train``) and detection (``LearnedDetector``) need besides the parameters.
    Every detector spec (``yolo.YOLOSpec`` too) offers ``assign``, ``loss`` and ``decode``."""

    model: SSD
    image_side: int
    scales: tuple = (0.1, 0.25, 0.5)
    box_weight: float = 1.0
    aspect_ratios: tuple = (1.0, 2.0, 0.5)  # w / h; with the in-between square, k = len + 1

    def __post_init__(self):
        if int(self.image_side) < 32:
            raise ValueError(f"image_side must be >= 32 px, got {self.image_side}")
        priors = priors_for(self.model, self.image_side, self.scales, self.aspect_ratios)
        object.__setattr__(self, "priors", np.asarray(priors, np.float32))  # (P, 4) cxcywh

    @property
    def num_classes(self) -> int:
        return self.model.num_classes

    def assign(self, gt_boxes: Float[Array, "B M 4"], gt_labels: Int[Array, "B M"],
               gt_valid: Bool[Array, "B M"]) -> boxes.Match:  # fmt: skip
        """Training targets of a batch: ``boxes.match`` against the default boxes."""
        priors = jnp.asarray(self.priors)
        return jax.vmap(lambda b, lab, v: boxes.match(b, lab, v, priors))(
            gt_boxes, gt_labels, gt_valid
        )

    def loss(self, outputs, assigned: boxes.Match) -> Loss:
        """Eq. 1 of the model's (offsets, logits) against ``assign``'s targets."""
        offsets, logits = outputs
        return loss(offsets, logits, assigned.labels, assigned.targets, self.box_weight)

    def decode(self, outputs, score_threshold=0.3, iou_threshold=0.45, max_out=50) -> Detections:
        offsets, logits = outputs
        return decode_detections(offsets, logits, jnp.asarray(self.priors), score_threshold,
                                 iou_threshold, max_out)  # fmt: skip
