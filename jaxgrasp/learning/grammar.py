"""Decoding a video's primitives with the task grammar (beyond paper B, which votes window by
window): the labelling that follows the grammar and scores best under the recognisers'
per-frame probabilities, found by dynamic programming (Viterbi over a left-to-right chain).

A grammar is a sequence of slots, each a tuple of the labels it may take, e.g. paper B's
<idle, move, pick, move, place, move, idle> with move = MoveJ or MoveL:
``((0,), (1, 2), (3,), (1, 2), (4,), (1, 2), (0,))``. Every slot holds one run of at least one
frame with a single label; the runs follow the slots in order, first to last.
"""

from __future__ import annotations

import numpy as np


def runs(labels) -> list[tuple[int, int, int]]:
    """(label, start, end) of each maximal run of equal labels in a (T,) sequence (end
    exclusive)."""
    labels = np.asarray(labels)
    if labels.ndim != 1:
        raise ValueError(f"labels must be (T,), got shape {labels.shape}")
    if len(labels) == 0:
        return []
    edges = np.flatnonzero(np.diff(labels)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(labels)]
    return [(int(labels[s]), int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def soft_vote(window_probabilities, n_frames: int, window: int) -> np.ndarray:
    """(n_windows, C) window probabilities (window k covers frames k .. k + window - 1; one
    window for a video shorter than ``window``) -> (n_frames, C): each frame's mean over the
    windows that cover it (the vote, with probabilities instead of labels)."""
    p = np.asarray(window_probabilities, np.float64)
    n_frames = int(n_frames)
    w = min(int(window), n_frames)
    if p.ndim != 2 or len(p) != max(1, n_frames - w + 1):
        raise ValueError(f"window_probabilities must be ({max(1, n_frames - w + 1)}, C) for "
                         f"{n_frames} frames and window {window}, got shape {p.shape}")  # fmt: skip
    cum = np.vstack([np.zeros((1, p.shape[1])), np.cumsum(p, 0)])
    f = np.arange(n_frames)
    first = np.clip(f - w + 1, 0, len(p))  # windows covering frame f: first .. last
    last = np.clip(f, 0, len(p) - 1)
    return (cum[last + 1] - cum[first]) / (last - first + 1)[:, None]


def decode(frame_probabilities, grammar, *, floor: float = 1e-6) -> np.ndarray:
    """(T, C) per-frame probabilities -> (T,) labels: the most probable labelling that follows
    ``grammar`` (maximising the sum of log probabilities; ``floor`` keeps log of 0 finite).
    Raises ValueError if the video has fewer frames than the grammar has slots."""
    p = np.asarray(frame_probabilities, np.float64)
    if p.ndim != 2 or len(p) == 0:
        raise ValueError(f"frame_probabilities must be a non-empty (T, C) array, got {p.shape}")
    slots = [tuple(int(c) for c in s) for s in grammar]
    if not slots or any(not s for s in slots):
        raise ValueError("grammar must be a non-empty sequence of non-empty label tuples")
    if any(c < 0 or c >= p.shape[1] for s in slots for c in s):
        raise ValueError(f"grammar names a label outside [0, {p.shape[1]})")
    if len(p) < len(slots):
        raise ValueError(f"a video of {len(p)} frames cannot hold the grammar's {len(slots)} slots")
    # states: (slot, label); a state may stay, or step to any state of the next slot
    states = [(i, c) for i, s in enumerate(slots) for c in s]
    S, T = len(states), len(p)
    logp = np.log(np.maximum(p, floor))[:, [c for _, c in states]]  # (T, S)
    slot = np.array([i for i, _ in states])
    score = np.full(S, -np.inf)
    score[slot == 0] = logp[0, slot == 0]
    back = np.zeros((T, S), np.int64)
    for t in range(1, T):
        stay = score
        # the best state of the previous slot, for each state (-inf for the first slot)
        prev_best = np.full(S, -np.inf)
        prev_arg = np.zeros(S, np.int64)
        for i in range(1, len(slots)):
            cand = np.flatnonzero(slot == i - 1)
            j = cand[np.argmax(score[cand])]
            prev_best[slot == i], prev_arg[slot == i] = score[j], j
        step = prev_best > stay
        back[t] = np.where(step, prev_arg, np.arange(S))
        score = np.where(step, prev_best, stay) + logp[t]
    end = np.flatnonzero(slot == len(slots) - 1)
    s = end[np.argmax(score[end])]
    path = np.empty(T, np.int64)
    for t in range(T - 1, -1, -1):
        path[t] = s
        s = back[t, s]
    return np.array([states[k][1] for k in path])
