"""Box geometry for the learned detectors: IoU, SSD default boxes, box encoding, matching and
non-maximum suppression, in JAX (batched with ``vmap``, jittable, fixed shapes).

Conventions: a box is ``(x0, y0, x1, y1)`` corners ("xyxy"), in pixels or in image fractions
as the caller chooses; default boxes and box encodings use the centre form ``(cx, cy, w, h)``
("cxcywh") in image fractions; COCO's annotations are ``(x, y, w, h)`` from the top-left corner
("xywh"). Ground truth comes padded to a fixed number of boxes with a ``valid`` mask, so that a
batch of images with different object counts is one array.

Encoding (SSD, Liu et al. 2016; paper D predicts [dcx, dcy, dw, dh] per default box): for a
ground-truth box g matched to a default box d,

    t = ((g_cx - d_cx) / (d_w v0), (g_cy - d_cy) / (d_h v0),
         log(g_w / d_w) / v1,         log(g_h / d_h) / v1)

with variances (v0, v1) = (0.1, 0.2), which scale the targets to about unit spread.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

VARIANCES = (0.1, 0.2)  # SSD's encoding scales for the centre and the size terms
_EPS = 1e-9


def xyxy_to_cxcywh(b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """Corners -> centre form."""
    return jnp.concatenate([(b[..., :2] + b[..., 2:]) / 2.0, b[..., 2:] - b[..., :2]], axis=-1)


def cxcywh_to_xyxy(b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """Centre form -> corners."""
    return jnp.concatenate([b[..., :2] - b[..., 2:] / 2.0, b[..., :2] + b[..., 2:] / 2.0], axis=-1)


def xywh_to_xyxy(b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """COCO (x, y, w, h) -> corners."""
    return jnp.concatenate([b[..., :2], b[..., :2] + b[..., 2:]], axis=-1)


def xyxy_to_xywh(b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """Corners -> COCO (x, y, w, h)."""
    return jnp.concatenate([b[..., :2], b[..., 2:] - b[..., :2]], axis=-1)


def area(b: Float[Array, "... 4"]) -> Float[Array, "..."]:
    """Area of corner boxes (0 for an empty or inverted box)."""
    wh = jnp.maximum(b[..., 2:] - b[..., :2], 0.0)
    return wh[..., 0] * wh[..., 1]


def iou(a: Float[Array, "... N 4"], b: Float[Array, "... M 4"]) -> Float[Array, "... N M"]:
    """Intersection over union of every box of ``a`` with every box of ``b`` (corners); 0 where
    both are empty."""
    lo = jnp.maximum(a[..., :, None, :2], b[..., None, :, :2])
    hi = jnp.minimum(a[..., :, None, 2:], b[..., None, :, 2:])
    wh = jnp.maximum(hi - lo, 0.0)
    inter = wh[..., 0] * wh[..., 1]
    union = area(a)[..., :, None] + area(b)[..., None, :] - inter
    return inter / jnp.maximum(union, _EPS)


def default_boxes(
    feature_sizes: Sequence[int],
    scales: Sequence[float],
    aspect_ratios: Sequence[float] = (1.0, 2.0, 0.5),
) -> np.ndarray:
    """SSD default boxes (P, 4) in centre form [image fractions], feature map by feature map,
    row-major over the cells, then box by box within a cell: ``k = len(aspect_ratios) + 1``
    boxes per cell (paper D: k = 4), the aspect ratios at the map's scale s_i plus a square box
    of scale sqrt(s_i s_{i+1}) (the last map uses s_{i+1} = 1).

    Args:
      feature_sizes: side of each (square) feature map, e.g. (20, 10, 5).
      scales: box scale of each map as a fraction of the image side, one per map, increasing.
      aspect_ratios: width / height of the boxes at each cell (besides the extra square one).
    """
    if len(feature_sizes) != len(scales) or not feature_sizes:
        raise ValueError(
            f"feature_sizes and scales must be non-empty and of one length, got "
            f"{len(feature_sizes)} and {len(scales)}"
        )
    if any(int(f) < 1 for f in feature_sizes):
        raise ValueError(f"feature_sizes must be >= 1, got {tuple(feature_sizes)}")
    if any(not 0.0 < s <= 1.0 for s in scales) or list(scales) != sorted(scales):
        raise ValueError(f"scales must be increasing, in (0, 1], got {tuple(scales)}")
    if not aspect_ratios or any(not r > 0 for r in aspect_ratios):
        raise ValueError(f"aspect_ratios must be positive, got {tuple(aspect_ratios)}")
    out = []
    for i, (f, s) in enumerate(zip(feature_sizes, scales, strict=True)):
        s_next = scales[i + 1] if i + 1 < len(scales) else 1.0
        shapes = [(s * np.sqrt(r), s / np.sqrt(r)) for r in aspect_ratios]
        shapes.append((np.sqrt(s * s_next),) * 2)
        c = (np.arange(f) + 0.5) / f
        cy, cx = np.meshgrid(c, c, indexing="ij")
        for y, x in zip(cy.ravel(), cx.ravel(), strict=True):
            out.extend((x, y, w, h) for w, h in shapes)
    return np.clip(np.asarray(out, np.float32), 0.0, 1.0)


def encode(
    gt_xyxy: Float[Array, "... 4"], priors_cxcywh: Float[Array, "... 4"], variances=VARIANCES
) -> Float[Array, "... 4"]:
    """Regression targets of ground-truth boxes against their default boxes (module docstring)."""
    g = xyxy_to_cxcywh(gt_xyxy)
    d = priors_cxcywh
    centre = (g[..., :2] - d[..., :2]) / (d[..., 2:] * variances[0])
    size = jnp.log(jnp.maximum(g[..., 2:], _EPS) / d[..., 2:]) / variances[1]
    return jnp.concatenate([centre, size], axis=-1)


def decode(
    deltas: Float[Array, "... 4"], priors_cxcywh: Float[Array, "... 4"], variances=VARIANCES
) -> Float[Array, "... 4"]:
    """Boxes (corners) from predicted encodings: the inverse of ``encode``. The size term is
    clipped before ``exp`` so that a wild prediction gives a large box, never inf."""
    d = priors_cxcywh
    centre = d[..., :2] + deltas[..., :2] * variances[0] * d[..., 2:]
    size = d[..., 2:] * jnp.exp(jnp.clip(deltas[..., 2:] * variances[1], -10.0, 10.0))
    return cxcywh_to_xyxy(jnp.concatenate([centre, size], axis=-1))


class Match(NamedTuple):
    """Training targets of one image's default boxes (P of them)."""

    labels: Int[Array, " P"]  # class index + 1 of the matched object, 0 = background
    targets: Float[Array, "P 4"]  # ``encode`` of the matched box (meaningless where labels == 0)
    iou: Float[Array, " P"]  # IoU with the matched ground-truth box


def match(
    gt_xyxy: Float[Array, "M 4"],
    gt_labels: Int[Array, " M"],
    gt_valid: Bool[Array, " M"],
    priors_cxcywh: Float[Array, "P 4"],
    iou_threshold: float = 0.5,
    variances=VARIANCES,
) -> Match:
    """SSD matching of one image: a default box is positive for the object it overlaps most when
    that IoU exceeds ``iou_threshold`` (paper D: 0.5), and every object also claims the default
    box that overlaps it most (so that none goes unmatched, however small). Padded entries
    (``gt_valid`` False) match nothing. ``vmap`` it over a batch."""
    overlaps = iou(gt_xyxy, cxcywh_to_xyxy(priors_cxcywh))  # (M, P)
    overlaps = jnp.where(gt_valid[:, None], overlaps, -1.0)
    best_gt = jnp.argmax(overlaps, axis=0)  # (P,)
    best_iou = jnp.max(overlaps, axis=0)
    # each valid object's own best default box is forced to it (two objects with the same best
    # box: one of them gets it)
    best_prior = jnp.argmax(overlaps, axis=1)  # (M,)
    M = gt_xyxy.shape[0]
    forced = jnp.where(gt_valid, best_prior, overlaps.shape[1])  # out of range: dropped
    best_gt = best_gt.at[forced].set(jnp.arange(M), mode="drop")
    best_iou = best_iou.at[forced].set(2.0, mode="drop")
    positive = best_iou > iou_threshold
    labels = jnp.where(positive, gt_labels[best_gt] + 1, 0)
    targets = encode(gt_xyxy[best_gt], priors_cxcywh, variances)
    return Match(
        labels=labels.astype(jnp.int32),
        targets=jnp.where(positive[:, None], targets, 0.0),
        iou=jnp.clip(best_iou, 0.0, 1.0),
    )


class Kept(NamedTuple):
    """Result of ``nms``: indices into the input of the kept boxes, best first, padded."""

    index: Int[Array, " K"]  # -1 in the padding
    valid: Bool[Array, " K"]


def nms(
    boxes_xyxy: Float[Array, "N 4"],
    scores: Float[Array, " N"],
    iou_threshold: float = 0.5,
    max_out: int = 100,
    score_threshold: float = 0.0,
) -> Kept:
    """Greedy non-maximum suppression of one image's boxes: in decreasing score, a box is kept
    unless it overlaps a kept box by more than ``iou_threshold``; boxes scoring at or below
    ``score_threshold`` (or NaN) are dropped. Fixed shapes: O(N^2) memory, so select the top
    few hundred candidates first (``jax.lax.top_k``). ``vmap`` it over images."""
    N = boxes_xyxy.shape[0]
    K = min(int(max_out), N)
    order = jnp.argsort(-jnp.nan_to_num(scores, nan=-jnp.inf))
    b, s = boxes_xyxy[order], scores[order]
    over = iou(b, b) > iou_threshold  # (N, N)
    live = s > score_threshold  # NaN compares False

    def visit(i, keep):
        # box i survives if no kept higher-scoring box overlaps it too much
        hit = jnp.any(keep & over[i] & (jnp.arange(N) < i))
        return keep.at[i].set(live[i] & ~hit)

    keep = jax.lax.fori_loop(0, N, visit, jnp.zeros((N,), bool))
    # the kept ones in score order, first K, padded with -1
    rank = jnp.where(keep, jnp.arange(N), N)
    first = jnp.sort(rank)[:K]
    valid = first < N
    return Kept(index=jnp.where(valid, order[jnp.minimum(first, N - 1)], -1), valid=valid)


def batched_nms(
    boxes_xyxy: Float[Array, "N 4"],
    scores: Float[Array, " N"],
    classes: Int[Array, " N"],
    iou_threshold: float = 0.5,
    max_out: int = 100,
    score_threshold: float = 0.0,
) -> Kept:
    """``nms`` within each class (boxes of different classes never suppress each other): each
    class's boxes are shifted by a class-dependent offset larger than the whole extent of the
    boxes, so that boxes of two classes cannot overlap."""
    extent = jnp.max(jnp.abs(jnp.where(jnp.isfinite(boxes_xyxy), boxes_xyxy, 0.0))) * 2.0 + 1.0
    shifted = boxes_xyxy + (classes.astype(boxes_xyxy.dtype) * extent)[:, None]
    return nms(shifted, scores, iou_threshold, max_out, score_threshold)


class Detections(NamedTuple):
    """Detections of a batch, K per image, best first (a learned detector's decoded output)."""

    boxes: Float[Array, "B K 4"]  # corners, image fractions
    scores: Float[Array, "B K"]
    classes: Int[Array, "B K"]  # 0-based object class
    valid: Bool[Array, "B K"]


def select(
    boxes_xyxy: Float[Array, "B P 4"],
    scores: Float[Array, "B P"],
    classes: Int[Array, "B P"],
    score_threshold: float = 0.3,
    iou_threshold: float = 0.45,
    max_out: int = 50,
    candidates: int = 400,
) -> Detections:
    """Per image, the top ``candidates`` predictions by score through class-wise NMS
    (``batched_nms``): the detections a detector reports."""

    def one(b, s, c):
        top_s, top_i = jax.lax.top_k(s, min(candidates, s.shape[0]))
        kept = batched_nms(b[top_i], top_s, c[top_i], iou_threshold, max_out, score_threshold)
        idx = top_i[jnp.maximum(kept.index, 0)]
        return b[idx], jnp.where(kept.valid, s[idx], 0.0), c[idx], kept.valid

    return Detections(*jax.vmap(one)(boxes_xyxy, scores, classes))
