"""YOLO-style grid detectors (flax.linen): paper B's single-scale YOLOv2 form and paper A's
two-head YOLOv3 form on SqueezeNet features, with paper A's class-balanced cross entropy.

The image is cut into an S x S grid per head; each cell predicts, for each of its A anchor
boxes, [tx, ty, tw, th, objectness, c1..cC] (paper B's S x S x (B * 5 + C) with B = A = 1):

    cx = (col + sigmoid(tx)) / S     w = anchor_w * exp(tw)     (image fractions)
    cy = (row + sigmoid(ty)) / S     h = anchor_h * exp(th)
    score of class c = sigmoid(objectness) * softmax(c1..cC)[c]

An object is assigned to the one slot (head, cell, anchor) whose anchor shape overlaps its own
best (IoU of the widths and heights) in the cell holding its centre (YOLOv3); with
``match_ratio`` r, also to every other anchor of its centre cells (one per head) whose width and
height are both within a factor r of its own (YOLOv5's rule, r = 4 there), which gives an
object several positive slots and the network more to learn from per image. Where two objects
claim a slot, the larger keeps it.

The loss per image (YOLOv3's, summed over slots, averaged over the batch): binary cross entropy
of the objectness (positive at assigned slots; negative elsewhere, except at slots whose
predicted box already overlaps an object by more than ``ignore_iou``), squared error of
(sigmoid(tx), sigmoid(ty), tw, th) at assigned slots scaled by 2 - w h, and the class term of
paper A's eq. 15: cross entropy weighted per class by lambda_i = C_n / (n N_i) (eq. 16: C_n
training objects in all, n classes, N_i objects of class i).

The two heads follow YOLOv3: the coarser head's features are upsampled and concatenated with
the backbone map of the finer head. Anchors come from the training boxes (``anchor_shapes``:
k-means with 1 - IoU as the distance, YOLOv2's choice), largest to the coarsest head.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.learning import backbone, boxes

OBJECT_PRIOR = 0.01  # objectness bias starts at logit(0.01): few slots hold an object
MAX_LOG_SCALE = 4.0  # tw, th clipped when decoding (exp(4) = 55 anchors wide)


def _leaky(x):
    return nn.leaky_relu(x, 0.1)  # paper A's eq. 13


class YOLO(nn.Module):
    """Grid detector: a backbone, then one head per stride in ``head_strides`` (coarse first).

    Attributes:
      num_classes: object classes C.
      anchors_per_cell: A anchor boxes per cell and head (paper B: 1).
      head_strides: strides of the heads, decreasing (paper A: (16, 8); paper B: (16,)).
      backbone: "squeezenet" (paper A) or "mobilenet".
      width: the backbone's first-layer channels.

    Output (B, P, 5 + C) raw predictions, P = sum over heads of S^2 * A, ordered head by head,
    then row, column, anchor.
    """

    num_classes: int
    anchors_per_cell: int = 3
    head_strides: tuple = (16, 8)
    backbone: str = "squeezenet"
    width: int = 16

    def grid_sizes(self, image_side: int) -> tuple[int, ...]:
        """S of each head for a square input of ``image_side`` px."""
        return tuple(-(-int(image_side) // s) for s in self.head_strides)

    @nn.compact
    def __call__(self, images: Float[Array, "B H W 3"], train: bool = False):
        if images.ndim != 4 or images.shape[-1] != 3:
            raise ValueError(f"images must be (B, H, W, 3), got {images.shape}")
        strides = tuple(self.head_strides)
        if list(strides) != sorted(set(strides), reverse=True) or not set(strides) <= set(
            backbone.STRIDES
        ):
            raise ValueError(f"head_strides must be decreasing, from {backbone.STRIDES}")
        if self.backbone not in backbone.BACKBONES:
            raise ValueError(f"backbone must be one of {sorted(backbone.BACKBONES)}")
        stages = backbone.STRIDES.index(strides[0]) + 1  # up to the coarsest head
        features = backbone.BACKBONES[self.backbone](self.width, stages)(images, train)
        maps = dict(zip(backbone.STRIDES[:stages], features, strict=True))
        B, A, n = images.shape[0], self.anchors_per_cell, 5 + self.num_classes

        def conv_bn(x, features, size):
            x = nn.Conv(features, (size, size), use_bias=False)(x)
            return _leaky(nn.BatchNorm(use_running_average=not train)(x))

        def head_bias(key, shape, dtype=jnp.float32):
            bias = jnp.zeros(shape, dtype).reshape(A, n)
            return bias.at[:, 4].set(np.log(OBJECT_PRIOR / (1 - OBJECT_PRIOR))).reshape(shape)

        outputs, carried = [], None
        for s in strides:
            x = maps[s]
            if carried is not None:  # YOLOv3: the coarser head's features, upsampled
                up = jax.image.resize(carried, (B, *x.shape[1:3], carried.shape[-1]), "nearest")
                x = jnp.concatenate([x, up], -1)
            channels = 4 * self.width
            x = conv_bn(x, channels, 3)
            carried = conv_bn(x, channels // 2, 1)
            out = nn.Conv(A * n, (1, 1), bias_init=head_bias)(x)
            outputs.append(out.reshape(B, -1, n))
        return jnp.concatenate(outputs, 1)


class Slots(NamedTuple):
    """Geometry of every prediction slot (P of them): its cell and grid, its anchor."""

    col: np.ndarray  # (P,) cell column
    row: np.ndarray  # (P,) cell row
    grid: np.ndarray  # (P,) S of the slot's head
    anchor_wh: np.ndarray  # (P, 2) image fractions
    head: np.ndarray  # (P,) head index


def slots_for(model: YOLO, image_side: int, anchors_wh: np.ndarray) -> Slots:
    """Slot geometry at ``image_side`` for anchors (heads, A, 2) in image fractions."""
    anchors_wh = np.asarray(anchors_wh, np.float32)
    sizes = model.grid_sizes(image_side)
    if anchors_wh.shape != (len(sizes), model.anchors_per_cell, 2):
        raise ValueError(f"anchors_wh must be {(len(sizes), model.anchors_per_cell, 2)}, got "
                         f"{anchors_wh.shape}")  # fmt: skip
    parts = []
    for h, S in enumerate(sizes):
        row, col, a = np.meshgrid(np.arange(S), np.arange(S), np.arange(model.anchors_per_cell),
                                  indexing="ij")  # fmt: skip
        parts.append((col.ravel(), row.ravel(), np.full(col.size, S), anchors_wh[h][a.ravel()],
                      np.full(col.size, h)))  # fmt: skip
    return Slots(*(np.concatenate(p) for p in zip(*parts, strict=True)))


def _wh_iou(wh_a, wh_b):
    # IoU of boxes sharing a centre: (..., N, 2) with (..., M, 2) -> (..., N, M)
    inter = jnp.prod(jnp.minimum(wh_a[..., :, None, :], wh_b[..., None, :, :]), -1)
    union = jnp.prod(wh_a, -1)[..., :, None] + jnp.prod(wh_b, -1)[..., None, :] - inter
    return inter / jnp.maximum(union, 1e-12)


def anchor_shapes(wh: np.ndarray, heads: int, per_head: int, seed: int = 0,
                  iterations: int = 100) -> np.ndarray:  # fmt: skip
    """Anchor (w, h) from training boxes (N, 2) [image fractions] by k-means with distance
    1 - IoU (YOLOv2; k-means++ seeding, medians as centres), k = heads * per_head, sorted by
    area and split largest-first over the heads (coarse head first): (heads, per_head, 2)."""
    wh = np.asarray(wh, np.float64)
    k = int(heads) * int(per_head)
    if wh.ndim != 2 or wh.shape[1] != 2 or len(wh) < k or np.any(wh <= 0):
        raise ValueError(f"wh must be (N >= {k}, 2) positive widths and heights, got {wh.shape}")
    rng = np.random.default_rng(seed)
    # k-means++ seeding: each next centre drawn with probability ~ its squared distance
    centres = wh[[rng.integers(len(wh))]]
    while len(centres) < k:
        d2 = np.min(1.0 - np.asarray(_wh_iou(wh, centres)), 1) ** 2
        pick = rng.choice(len(wh), p=d2 / d2.sum()) if d2.sum() > 0 else rng.integers(len(wh))
        centres = np.concatenate([centres, wh[[pick]]])
    for _ in range(iterations):
        nearest = np.argmax(np.asarray(_wh_iou(wh, centres)), 1)
        new = np.array([np.median(wh[nearest == j], 0) if np.any(nearest == j) else centres[j]
                        for j in range(k)])  # fmt: skip
        if np.allclose(new, centres):
            break
        centres = new
    centres = centres[np.argsort(-np.prod(centres, 1))]
    return centres.reshape(heads, per_head, 2).astype(np.float32)


def class_weights(labels: np.ndarray, valid: np.ndarray, num_classes: int) -> np.ndarray:
    """Paper A's eq. 16, lambda_i = C_n / (n N_i), from the training labels (N, M) and valid
    mask: (num_classes,). A class with no training object gets weight 0 (it never appears)."""
    labels, valid = np.asarray(labels), np.asarray(valid, bool)
    if labels.shape != valid.shape or np.any(valid & ((labels < 0) | (labels >= num_classes))):
        raise ValueError(f"labels and valid must share a shape {valid.shape} and valid labels "
                         f"lie in [0, {num_classes}), got labels {labels.shape}")  # fmt: skip
    counts = np.bincount(labels[valid], minlength=num_classes)
    counts = counts[:num_classes].astype(np.float64)
    lam = np.where(counts > 0, counts.sum() / (num_classes * np.maximum(counts, 1)), 0.0)
    return lam.astype(np.float32)


class Assignment(NamedTuple):
    """Training targets of a batch: per slot whether an object is assigned and its targets."""

    positive: Bool[Array, "B P"]
    label: Int[Array, "B P"]  # 0-based class (0 where not positive)
    txy: Float[Array, "B P 2"]  # centre within the cell, [0, 1)
    twh: Float[Array, "B P 2"]  # log(size / anchor)
    box_scale: Float[Array, "B P"]  # 2 - w h of the object
    gt_boxes: Float[Array, "B M 4"]  # for the ignore test
    gt_valid: Bool[Array, "B M"]


class Loss(NamedTuple):
    """The YOLO loss and its terms, per image averaged over the batch."""

    total: jax.Array
    objectness: jax.Array
    boxes: jax.Array
    classes: jax.Array
    positives: jax.Array  # assigned slots in the batch


@dataclasses.dataclass(frozen=True, eq=False)
class YOLOSpec:
    """A YOLO at a square input side with its anchors, class weights and ignore threshold:
    what training and detection need besides the parameters (as ``ssd.SSDSpec``).

    Args:
      anchors_wh: (heads, A, 2) anchor sizes [image fractions] (``anchor_shapes``).
      class_weights: (C,) lambda_i of eq. 16 (``class_weights``); ones for plain cross entropy.
      ignore_iou: predicted boxes overlapping an object by more than this take no negative
        objectness loss.
      match_ratio: None for one slot per object; r > 1 for every anchor within a factor r
        (module docstring).
    """

    model: YOLO
    image_side: int
    anchors_wh: np.ndarray
    class_weights: np.ndarray | None = None
    ignore_iou: float = 0.5
    match_ratio: float | None = None

    def __post_init__(self):
        if int(self.image_side) < 32:
            raise ValueError(f"image_side must be >= 32 px, got {self.image_side}")
        if self.match_ratio is not None and not (np.isfinite(self.match_ratio)
                                                 and self.match_ratio > 1.0):  # fmt: skip
            raise ValueError(f"match_ratio must be None or > 1, got {self.match_ratio}")
        object.__setattr__(self, "slots", slots_for(self.model, self.image_side, self.anchors_wh))
        lam = np.ones(self.num_classes, np.float32) if self.class_weights is None else (
            np.asarray(self.class_weights, np.float32))  # fmt: skip
        if lam.shape != (self.num_classes,) or not np.all(np.isfinite(lam)) or np.any(lam < 0):
            raise ValueError(f"class_weights must be ({self.num_classes},) finite and >= 0")
        object.__setattr__(self, "lam", lam)

    @property
    def num_classes(self) -> int:
        return self.model.num_classes

    def _boxes(self, raw: Float[Array, "B P N"]) -> Float[Array, "B P 4"]:
        sl = self.slots
        cx = (sl.col + jax.nn.sigmoid(raw[..., 0])) / sl.grid
        cy = (sl.row + jax.nn.sigmoid(raw[..., 1])) / sl.grid
        wh = sl.anchor_wh * jnp.exp(jnp.minimum(raw[..., 2:4], MAX_LOG_SCALE))
        return boxes.cxcywh_to_xyxy(jnp.concatenate([jnp.stack([cx, cy], -1), wh], -1))

    def assign(self, gt_boxes: Float[Array, "B M 4"], gt_labels: Int[Array, "B M"],
               gt_valid: Bool[Array, "B M"]) -> Assignment:  # fmt: skip
        """Each valid object to its slot (module docstring)."""
        sl = self.slots
        anchors = jnp.asarray(self.anchors_wh).reshape(-1, 2)  # (heads * A, 2)
        A = self.model.anchors_per_cell
        slot_anchor = jnp.asarray(sl.head * A + np.tile(np.arange(A), len(sl.head) // A))  # (P,)
        grid = jnp.asarray(sl.grid, jnp.float32)

        def one(b, lab, v):
            c = boxes.xyxy_to_cxcywh(b)
            wh = jnp.maximum(c[:, 2:], 1e-6)
            best = jnp.argmax(_wh_iou(wh, anchors), 1)  # (M,) index over heads * A
            # each slot against each object's centre cell in the slot's own grid: (M, P)
            col = jnp.clip(jnp.floor(c[:, :1] * grid), 0, grid - 1)
            row = jnp.clip(jnp.floor(c[:, 1:2] * grid), 0, grid - 1)
            in_cell = (col == sl.col) & (row == sl.row)
            match = slot_anchor[None] == best[:, None]
            if self.match_ratio is not None:
                r = wh[:, None, :] / jnp.asarray(sl.anchor_wh)[None]  # (M, P, 2)
                match |= jnp.max(jnp.maximum(r, 1.0 / r), -1) < self.match_ratio
            claims = v[:, None] & in_cell & match  # (M, P)
            # the largest object keeps a contested slot (argmax: the first of equals)
            priority = jnp.where(claims, (wh[:, 0] * wh[:, 1])[:, None], -1.0)
            winner = jnp.argmax(priority, 0)  # (P,)
            positive = jnp.any(claims, 0)
            cw = c[winner]
            txy = jnp.stack([cw[:, 0] * grid - sl.col, cw[:, 1] * grid - sl.row], -1)
            twh = jnp.log(jnp.maximum(cw[:, 2:], 1e-6) / sl.anchor_wh)
            return (positive, jnp.where(positive, lab[winner], 0), txy, twh,
                    2.0 - cw[:, 2] * cw[:, 3])  # fmt: skip

        pos, label, txy, twh, scale = jax.vmap(one)(gt_boxes, gt_labels, gt_valid)
        return Assignment(pos, label, txy, twh, scale, gt_boxes, gt_valid)

    def loss(self, raw: Float[Array, "B P N"], t: Assignment) -> Loss:
        """The YOLO loss (module docstring) of raw predictions against ``assign``'s targets."""
        pos = t.positive
        obj = raw[..., 4]
        overlap = boxes.iou(jax.lax.stop_gradient(self._boxes(raw)), t.gt_boxes)  # (B, P, M)
        ignored = jnp.max(jnp.where(t.gt_valid[:, None, :], overlap, 0.0), -1) > self.ignore_iou
        # binary cross entropy on logits: -log sigmoid(z) = softplus(-z), -log(1 - s) = softplus(z)
        obj_term = jnp.where(pos, jax.nn.softplus(-obj),
                             jnp.where(ignored, 0.0, jax.nn.softplus(obj)))  # fmt: skip
        box_err = jnp.sum((jax.nn.sigmoid(raw[..., :2]) - t.txy) ** 2, -1) + jnp.sum(
            (raw[..., 2:4] - t.twh) ** 2, -1
        )
        box_term = jnp.where(pos, t.box_scale * box_err, 0.0)
        logp = jax.nn.log_softmax(raw[..., 5:])
        ce = -jnp.take_along_axis(logp, t.label[..., None], -1)[..., 0]
        cls_term = jnp.where(pos, jnp.asarray(self.lam)[t.label] * ce, 0.0)
        B = raw.shape[0]
        o, bx, cl = (jnp.sum(x) / B for x in (obj_term, box_term, cls_term))
        return Loss(o + bx + cl, o, bx, cl, jnp.sum(pos))

    def decode(self, raw, score_threshold=0.3, iou_threshold=0.45, max_out=50) -> boxes.Detections:
        """Detections: per slot its best class, scored sigmoid(objectness) * class probability,
        through class-wise NMS (``boxes.select``)."""
        probs = jax.nn.sigmoid(raw[..., 4:5]) * jax.nn.softmax(raw[..., 5:])
        return boxes.select(self._boxes(raw), jnp.max(probs, -1), jnp.argmax(probs, -1),
                            score_threshold, iou_threshold, max_out)  # fmt: skip
