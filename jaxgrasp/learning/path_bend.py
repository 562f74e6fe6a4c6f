"""MoveJ or MoveL from the shape of the hand's tracked path (beyond paper B, whose LSTM tells
them apart from a 15-frame window): a joint-interpolated move bends, a linear move does not,
and a whole move segment shows which.

A segment's *bend ratio* is the largest distance of its tracked points from the chord between
its first and last tracked points, divided by the chord's length (the sagitta over the chord
for a circular arc; 0 for a straight line). Seen from above, a straight 3-D line stays straight
in a pinhole image, so the ratio is measured on the image track itself. The threshold between
the two kinds is learnt from training segments (``fit_threshold``: a one-parameter classifier,
the cut that classifies most training moves right).

Shapes: a track (T, 2) [px], NaN where the marker was not found; labels (T,) int.
"""

from __future__ import annotations

import numpy as np

from jaxgrasp.learning.grammar import runs
from jaxgrasp.learning.program import PRIMITIVES

MOVEJ, MOVEL = PRIMITIVES.index("MoveJ"), PRIMITIVES.index("MoveL")


def bend_ratio(track_px, min_chord_px: float = 5.0) -> float:
    """Bend ratio of one tracked path (T, 2) [px] (rows with NaN are skipped): the largest
    distance of a point from the chord / max(chord length, ``min_chord_px``) (short chords are
    floored so that tracking noise on a hand nearly at rest does not read as a bend); 0 with
    fewer than 3 tracked points."""
    t = np.asarray(track_px, np.float64)
    if t.ndim != 2 or t.shape[1] != 2:
        raise ValueError(f"track_px must be (T, 2), got shape {t.shape}")
    if not min_chord_px > 0:
        raise ValueError(f"min_chord_px must be > 0, got {min_chord_px}")
    t = t[np.all(np.isfinite(t), 1)]
    if len(t) < 3:
        return 0.0
    chord = t[-1] - t[0]
    length = float(np.hypot(*chord))
    if length < 1e-9:
        return float(np.linalg.norm(t - t[0], axis=1).max() / min_chord_px)
    normal = np.array([-chord[1], chord[0]]) / length
    return float(np.abs((t - t[0]) @ normal).max() / max(length, min_chord_px))


def move_segments(labels, track_px) -> list[tuple[int, int, int, float]]:
    """(label, first frame, end frame, bend ratio) of each MoveJ or MoveL run in ``labels``
    (T,), the ratio measured on ``track_px`` (T, 2) over the run."""
    t = np.asarray(track_px, np.float64)
    labels = np.asarray(labels)
    if t.shape != (len(labels), 2):
        raise ValueError(f"track_px must be ({len(labels)}, 2), got shape {t.shape}")
    return [(lab, a, b, bend_ratio(t[a:b])) for lab, a, b in runs(labels) if lab in (MOVEJ, MOVEL)]


def fit_threshold(ratios, is_movej) -> float:
    """The bend ratio above which a move is taken for MoveJ: of the cuts midway between sorted
    training ratios, those that classify most of them right span a range; its geometric middle
    (ratios are scale-like: a bend twice as large is as far from one half as large). ratios,
    is_movej: (M,) with both kinds present."""
    r = np.asarray(ratios, np.float64)
    j = np.asarray(is_movej, bool)
    if r.ndim != 1 or r.shape != j.shape or not np.all(np.isfinite(r)):
        raise ValueError(
            f"ratios and is_movej must be finite (M,) arrays, got {r.shape}, {j.shape}"
        )
    if j.all() or not j.any():
        raise ValueError("fit_threshold needs training moves of both kinds")
    order = np.argsort(r)
    r, j = r[order], j[order]
    cuts = np.r_[r[0] - 1e-9, (r[1:] + r[:-1]) / 2]
    # right answers at cut k: MoveL among the first k, MoveJ among the rest
    right = np.r_[0, np.cumsum(~j)[:-1]] + (j.sum() - np.r_[0, np.cumsum(j)[:-1]])
    best = cuts[right == right.max()]
    lo, hi = best.min(), best.max()
    return float(np.sqrt(lo * hi)) if lo > 0 else float((lo + hi) / 2)


def assign_move_kinds(labels, track_px, threshold: float) -> np.ndarray:
    """(T,) labels with every MoveJ / MoveL run relabelled by its bend ratio on ``track_px``
    (T, 2): MoveJ above ``threshold``, MoveL otherwise. Other labels are kept."""
    out = np.array(labels, copy=True)
    for _, a, b, ratio in move_segments(out, track_px):
        out[a:b] = MOVEJ if ratio > threshold else MOVEL
    return out
