"""Action-primitive recognition from video (paper B, Secs. 4.3 and 5.5): a per-frame CNN gives
each frame a feature vector, a sequence model labels a sliding window of 15 frames, and every
window votes its label onto its frames; each frame takes the label with most votes.

Paper B's CNN is GoogLeNet pretrained on HMDB51 (pool5: 1,024 features per frame) feeding an
LSTM with 2,000 hidden units and dropout. No pretrained weights are reachable here, so
``FrameCNN`` is trained from scratch on the rendered demonstrations: 3 x 3 convolutions whose
last map gives the frame's feature vector by a spatial soft-argmax (128 features at the default
widths), learnt by classifying the frame's primitive and locating the hand (the script's truth; the
hand's place is what tells a straight move from a curved one over a window). The sequence
models then see those features, frozen, as paper B's LSTM sees GoogLeNet's:

The sequence models also see where paper B's two stickers (on the hand and on the manipulated
object) are found in each frame (``track_features``):

* ``LSTMClassifier``: dense projection -> LSTM (flax.linen RNN of an OptimizedLSTMCell) ->
  dropout -> dense -> softmax, read at the window's last frame;
* ``TemporalConvClassifier``: the same projection -> residual dilated temporal convolutions
  (kernel 3, dilations 1, 2, 4) -> mean over the window -> dense -> softmax.

A window's label is the label most of its frames carry (its centre frame's on a tie): with that
target, the vote of the windows over a frame recovers the boundaries between primitives
exactly when every window is right (``window_vote``).

Shapes: frames (N, S, S, 3) uint8 RGB; features (N, F); windows (B, W, F); labels int in
[0, n_classes).
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import steps as step_loop

WINDOW = 15  # paper B's sliding window [frames]


# ---------------------------------------------------------------------------------- windows


def window_starts(n_frames: int, window: int = WINDOW) -> np.ndarray:
    """First frame of each sliding window over ``n_frames`` frames (stride 1): one window of
    the whole video when it is shorter than ``window``."""
    if int(n_frames) < 1:
        raise ValueError(f"n_frames must be >= 1 (an empty video has no windows), got {n_frames}")
    if int(window) < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    return np.arange(max(1, n_frames - window + 1))


def window_targets(labels, window: int = WINDOW, n_classes: int = 5) -> np.ndarray:
    """(n_windows,) the label most frames of each window carry; a tie goes to the label of
    the window's centre frame (of the tied ones), else the smallest tied label."""
    labels = _check_labels(labels, n_classes)
    w = min(window, len(labels))
    starts = window_starts(len(labels), window)
    onehot = np.eye(n_classes, dtype=np.int64)[labels]
    cum = np.vstack([np.zeros((1, n_classes), np.int64), np.cumsum(onehot, 0)])
    counts = cum[starts + w] - cum[starts]  # (n_windows, C)
    centre = labels[starts + (w - 1) // 2]
    best = counts.max(1, keepdims=True)
    tied = counts == best
    return np.where(tied[np.arange(len(starts)), centre], centre, np.argmax(tied, 1))


def window_vote(
    window_labels, n_frames: int, window: int = WINDOW, n_classes: int = 5
) -> np.ndarray:
    """Paper B's vote: window k (frames k .. k + window - 1) votes its label onto each of its
    frames; each frame takes the label with most votes. A tie goes to the label of the window
    whose centre is nearest the frame, if tied, else the smallest tied label. Returns (n_frames,)
    labels."""
    n_frames = int(n_frames)
    starts = window_starts(n_frames, window)
    wl = _check_labels(window_labels, n_classes, name="window_labels")
    if len(wl) != len(starts):
        raise ValueError(
            f"window_labels must have {len(starts)} entries for {n_frames} frames "
            f"and window {window}, got {len(wl)}"
        )
    w = min(window, n_frames)
    diff = np.zeros((n_frames + 1, n_classes), np.int64)
    np.add.at(diff, (starts, wl), 1)
    np.add.at(diff, (starts + w, wl), -1)
    votes = np.cumsum(diff, 0)[:n_frames]
    nearest = centred_window_labels(wl, n_frames, window, n_classes)
    tied = votes == votes.max(1, keepdims=True)
    return np.where(tied[np.arange(n_frames), nearest], nearest, np.argmax(tied, 1))


def centred_window_labels(
    window_labels, n_frames: int, window: int = WINDOW, n_classes: int = 5
) -> np.ndarray:
    """Without the vote: each frame takes the label of the window whose centre is nearest
    (the window centred on it, away from the ends). Returns (n_frames,) labels."""
    wl = _check_labels(window_labels, n_classes, name="window_labels")
    starts = window_starts(int(n_frames), window)
    if len(wl) != len(starts):
        raise ValueError(f"window_labels must have {len(starts)} entries, got {len(wl)}")
    k = np.clip(np.arange(int(n_frames)) - (min(window, n_frames) - 1) // 2, 0, len(starts) - 1)
    return wl[k]


def _check_labels(labels, n_classes: int, name: str = "labels") -> np.ndarray:
    a = np.asarray(labels)
    if a.ndim != 1 or len(a) == 0:
        raise ValueError(f"{name} must be a non-empty (T,) sequence, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.integer) or a.min() < 0 or a.max() >= n_classes:
        raise ValueError(
            f"{name} must be integers in [0, {n_classes}), got {a.dtype} in [{a.min()}, {a.max()}]"
        )
    return a.astype(np.int64)


# ----------------------------------------------------------------------------------- models


@flax.struct.dataclass
class FrameHeads:
    """FrameCNN's outputs: features (N, F); logits (N, n_classes) of the frame's primitive;
    hand (N, 3): the hand's image position in [-1, 1] (u, v) and the logit of its being in
    view; state (N, 3): the hand's height and opening (standardised) and the logit of its
    holding the object."""

    features: jax.Array
    logits: jax.Array
    hand: jax.Array
    state: jax.Array


class FrameCNN(nn.Module):
    """3 x 3 convolutions (GroupNorm, ReLU), the first ``n_strided`` of stride 2; the frame's
    features are a spatial soft-argmax of the last map (each channel's expected (u, v) in
    [-1, 1], as in deep visuomotor policies: where things are, whatever the layout) with each
    channel's max and mean. Input (N, S, S, 3) uint8 or floats in [0, 255]; features (N, 4 x
    the last width)."""

    widths: tuple = (16, 32, 32, 32)
    n_strided: int = 2
    n_classes: int = 5

    @nn.compact
    def __call__(self, frames) -> FrameHeads:
        x = jnp.asarray(frames, jnp.float32) / 127.5 - 1.0
        for i, w in enumerate(self.widths):
            x = nn.Conv(w, (3, 3), strides=2 if i < self.n_strided else 1)(x)
            x = nn.relu(nn.GroupNorm(num_groups=min(8, w))(x))
        n, h, w, c = x.shape
        attention = jax.nn.softmax(x.reshape(n, h * w, c), axis=1)
        v, u = jnp.meshgrid(jnp.linspace(-1, 1, h), jnp.linspace(-1, 1, w), indexing="ij")
        grid = jnp.stack([u.ravel(), v.ravel()], -1)  # (h w, 2)
        keypoints = jnp.einsum("npc,pk->nck", attention, grid).reshape(n, 2 * c)
        f = jnp.concatenate([keypoints, x.max((1, 2)), x.mean((1, 2))], -1)
        return FrameHeads(f, nn.Dense(self.n_classes)(f), nn.Dense(3)(f), nn.Dense(3)(f))


def with_differences(windows):
    """(B, W, F) -> (B, W, 2F): each frame's features and their change since the frame before
    (zero at the first): motion made explicit, as a two-stream network's flow input does."""
    d = jnp.diff(windows, axis=1)
    return jnp.concatenate([windows, jnp.pad(d, ((0, 0), (1, 0), (0, 0)))], -1)


class LSTMClassifier(nn.Module):
    """Window (B, W, F) of frame features (with their differences) -> (B, n_classes) logits
    at the last frame."""

    hidden: int = 256
    projection: int = 128
    dropout: float = 0.3
    n_classes: int = 5

    @nn.compact
    def __call__(self, windows, train: bool = False):
        h = nn.relu(nn.Dense(self.projection)(with_differences(windows)))
        y = nn.RNN(nn.OptimizedLSTMCell(self.hidden))(h)
        last = nn.Dropout(self.dropout, deterministic=not train)(y[:, -1])
        return nn.Dense(self.n_classes)(last)


class TemporalConvClassifier(nn.Module):
    """Window (B, W, F) of frame features (with their differences) -> (B, n_classes) logits:
    residual dilated temporal convolutions, then a dense layer over the whole window (where in
    the window a feature occurs matters: a path's bend is its middle's offset from the line
    between its ends)."""

    channels: int = 128
    dilations: tuple = (1, 2, 4)
    dropout: float = 0.3
    n_classes: int = 5

    @nn.compact
    def __call__(self, windows, train: bool = False):
        h = nn.relu(nn.Dense(self.channels)(with_differences(windows)))
        for d in self.dilations:
            h = h + nn.relu(nn.Conv(self.channels, (3,), kernel_dilation=d, padding="SAME")(h))
        h = nn.relu(nn.Dense(self.channels)(h.reshape(h.shape[0], -1)))
        h = nn.Dropout(self.dropout, deterministic=not train)(h)
        return nn.Dense(self.n_classes)(h)


# --------------------------------------------------------------------------------- training


@dataclasses.dataclass(frozen=True)
class RecognitionSettings:
    """Steps, minibatch size (frames for the CNN, windows for a sequence model), peak learning
    rate (Adam, warm-up over 5% of the steps then cosine to zero), checkpoint interval, and the
    weight of the hand-position loss (FrameCNN only)."""

    steps: int = 1500
    batch_size: int = 64
    learning_rate: float = 1e-3
    checkpoint_every: int = 250
    hand_weight: float = 1.0

    def __post_init__(self):
        for name in ("steps", "batch_size", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not self.hand_weight >= 0:
            raise ValueError(f"hand_weight must be >= 0, got {self.hand_weight}")


def _adam(s: RecognitionSettings):
    warmup = max(1, s.steps // 20)
    return optax.adam(
        optax.warmup_cosine_decay_schedule(0.0, s.learning_rate, warmup, max(s.steps, warmup + 1))
    )


def check_frames(frames, labels, n_classes: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """frames (N, S, S, 3) uint8 and labels (N,), or a ValueError naming the argument."""
    f = np.asarray(frames)
    if f.ndim != 4 or f.shape[-1] != 3 or f.shape[1] != f.shape[2] or len(f) == 0:
        raise ValueError(f"frames must be (N, S, S, 3) with N >= 1, got shape {f.shape}")
    if f.dtype != np.uint8:
        raise ValueError(f"frames must be uint8, got {f.dtype}")
    if f.shape[1] < 16:
        raise ValueError(f"frames must be at least 16 x 16, got {f.shape[1]}")
    lab = _check_labels(labels, n_classes)
    if len(lab) != len(f):
        raise ValueError(f"labels must have one entry per frame ({len(f)}), got {len(lab)}")
    return f, lab


def train_frame_cnn(
    model: FrameCNN,
    s: RecognitionSettings,
    frames,
    labels,
    hand_px,
    hand_state,
    *,
    seed: int = 0,
    checkpoint_dir=None,
    progress=True,
    mesh=None,
) -> tuple[dict, np.ndarray]:
    """Train ``model`` on frames (N, S, S, 3) uint8, their primitives (N,), the hand's pixel
    (N, 2) (NaN out of view) and state (N, 3) (height [m], opening [m], holding 0 / 1): cross
    entropy of the primitive + hand_weight x (squared errors of the position and the
    standardised height and opening where the hand is in view + cross entropies of its being
    in view and holding). ``mesh``: data-parallel over its devices (``jaxgrasp.sharding``).
    Returns (params, losses)."""
    f, lab = check_frames(frames, labels, model.n_classes)
    hand = np.asarray(hand_px, np.float64)
    if hand.shape != (len(f), 2):
        raise ValueError(f"hand_px must be ({len(f)}, 2), got {hand.shape}")
    st = np.asarray(hand_state, np.float64)
    if st.shape != (len(f), 3) or not np.all(np.isfinite(st)):
        raise ValueError(f"hand_state must be finite ({len(f)}, 3), got {st.shape}")
    # heights and openings in units of their spread over the set
    st_n = ((st[:, :2] - st[:, :2].mean(0)) / (st[:, :2].std(0) + 1e-6)).astype(np.float32)
    held = st[:, 2].astype(np.float32)
    S = f.shape[1]
    seen = np.all(np.isfinite(hand), 1)
    uv = np.where(seen[:, None], hand / (S - 1) * 2 - 1, 0.0).astype(np.float32)
    tx = _adam(s)
    params = jax.jit(model.init)(jax.random.key(seed), jnp.zeros((1, S, S, 3), jnp.uint8))["params"]

    def step(state, frames_d, lab_d, uv_d, seen_d, st_d, held_d, key):
        k_ids, k_light, k_tint, k_shift, k_flip = jax.random.split(key, 5)
        B = s.batch_size
        ids = jax.random.choice(k_ids, frames_d.shape[0], (B,), replace=False)
        # brightness and colour-balance jitter per frame (the videos' lighting varies)
        gain = jax.random.uniform(k_light, (B, 1, 1, 1), minval=0.8, maxval=1.2)
        gain = gain * jax.random.uniform(k_tint, (B, 1, 1, 3), minval=0.9, maxval=1.1)
        x = jnp.clip(frames_d[ids].astype(jnp.float32) * gain, 0, 255)
        # shifts of up to an eighth of the frame and left-right mirror images, the hand's
        # target moved alike: a layout cannot be learnt by heart (neither changes a path's
        # straightness)
        m = S // 8
        shift = jax.random.randint(k_shift, (B, 2), -m, m + 1)
        padded = jnp.pad(x, ((0, 0), (m, m), (m, m), (0, 0)), mode="edge")
        x = jax.vmap(lambda im, d: jax.lax.dynamic_slice(im, (m - d[1], m - d[0], 0), (S, S, 3)))(
            padded, shift
        )
        flip = jax.random.bernoulli(k_flip, 0.5, (B,))
        x = jnp.where(flip[:, None, None, None], x[:, :, ::-1], x)
        uv = uv_d[ids] + shift * (2.0 / (S - 1))
        uv = uv.at[:, 0].set(jnp.where(flip, -uv[:, 0], uv[:, 0]))
        x, uv, lab_b, seen_b, st_b, held_b = sharding.constrain_batch(
            (x, uv, lab_d[ids], seen_d[ids], st_d[ids], held_d[ids]), mesh
        )

        def loss_fn(p):
            out = model.apply({"params": p}, x)
            ce = optax.softmax_cross_entropy_with_integer_labels(out.logits, lab_b).mean()
            vis = seen_b.astype(jnp.float32)
            pos = (vis * jnp.sum((out.hand[:, :2] - uv) ** 2, -1)).sum() / (vis.sum() + 1)
            bce = optax.sigmoid_binary_cross_entropy(out.hand[:, 2], vis).mean()
            hz = (vis * jnp.sum((out.state[:, :2] - st_b) ** 2, -1)).sum() / (vis.sum() + 1)
            bce_held = optax.sigmoid_binary_cross_entropy(out.state[:, 2], held_b).mean()
            return ce + s.hand_weight * (pos + bce + hz + bce_held)

        value, grads = jax.value_and_grad(loss_fn)(state["params"])
        updates, opt = tx.update(grads, state["opt"], state["params"])
        return {"params": optax.apply_updates(state["params"], updates), "opt": opt}, value

    state, losses = step_loop.run_steps(
        jax.jit(step, donate_argnums=0),
        {"params": params, "opt": tx.init(params)},
        (
            jnp.asarray(f),
            jnp.asarray(lab, jnp.int32),
            jnp.asarray(uv),
            jnp.asarray(seen),
            jnp.asarray(st_n),
            jnp.asarray(held),
        ),
        steps=s.steps,
        seed=seed,
        checkpoint_dir=checkpoint_dir,
        checkpoint_every=s.checkpoint_every,
        progress=progress,
        desc="train frame CNN",
        mesh=mesh,
    )
    return state["params"], losses


def frame_outputs(model: FrameCNN, params, frames, batch: int = 256) -> FrameHeads:
    """FrameCNN on every frame (N, S, S, 3), in fixed-size batches (one compiled shape).
    Returns FrameHeads of NumPy arrays."""
    f = np.asarray(frames)
    if f.ndim != 4 or f.dtype != np.uint8 or len(f) == 0:
        raise ValueError(
            f"frames must be a non-empty (N, S, S, 3) uint8 array, got {f.dtype} {f.shape}"
        )
    apply = _jitted_apply(model)
    outs = []
    for i in range(0, len(f), batch):
        chunk = f[i : i + batch]
        pad = np.concatenate([chunk, np.zeros((batch - len(chunk), *f.shape[1:]), np.uint8)])
        n = len(chunk)
        outs.append(jax.tree.map(lambda a: np.asarray(a[:n]), apply(params, pad)))  # noqa: B023
    return jax.tree.map(lambda *a: np.concatenate(a), *outs)


_APPLY_CACHE: dict = {}


def _jitted_apply(model):
    if model not in _APPLY_CACHE:
        _APPLY_CACHE[model] = jax.jit(lambda p, x: model.apply({"params": p}, x))
    return _APPLY_CACHE[model]


def track_features(tracks, side_px: int) -> np.ndarray:
    """Marker tracks (N, 2K) [px] (K markers' (u, v); NaN where a marker was not found) ->
    (N, 3K) features: each marker's (u, v) scaled to [-1, 1] (0 where not found) and 1 / 0 for
    found / not found; with two markers (paper B's stickers: the hand's, then the manipulated
    object's) also the hand's offset from the object (2 more; 0 unless both were found)."""
    t = np.asarray(tracks, np.float64)
    if t.ndim != 2 or t.shape[1] % 2 or len(t) == 0:
        raise ValueError(f"tracks must be a non-empty (N, 2K) array, got shape {t.shape}")
    if int(side_px) < 2:
        raise ValueError(f"side_px must be >= 2, got {side_px}")
    out, uvs = [], []
    for k in range(t.shape[1] // 2):
        uv = t[:, 2 * k : 2 * k + 2]
        found = np.all(np.isfinite(uv), 1)
        uvs.append(np.where(found[:, None], uv / (side_px - 1) * 2 - 1, np.nan))
        out += [np.nan_to_num(uvs[-1]), found[:, None]]
    if len(uvs) == 2:
        out.append(np.nan_to_num(uvs[0] - uvs[1]))
    return np.concatenate(out, 1).astype(np.float32)


def state_features(heads: FrameHeads) -> np.ndarray:
    """(N, 4) what FrameCNN's heads estimate of each frame: the logit of the hand's being in
    view, its height and opening (standardised), the logit of its holding the object."""
    return np.concatenate([np.asarray(heads.hand)[:, 2:], np.asarray(heads.state)], 1)


def demo_windows(start: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """The first frames (global indices) of every window inside each demonstration, given the
    demonstrations' frame offsets ``start`` (D + 1,)."""
    return np.concatenate(
        [
            start[d] + window_starts(int(start[d + 1] - start[d]), window)
            for d in range(len(start) - 1)
        ]
    )


@flax.struct.dataclass
class WindowModel:
    """A trained window classifier: the flax module, its parameters and the mean and standard
    deviation (F,) of the training features, which standardise its input."""

    model: nn.Module = flax.struct.field(pytree_node=False)
    params: dict
    feature_mean: jax.Array
    feature_std: jax.Array


def train_sequence_model(
    model: nn.Module,
    s: RecognitionSettings,
    features,
    labels,
    start,
    *,
    window: int = WINDOW,
    seed: int = 0,
    checkpoint_dir=None,
    progress=True,
    desc: str = "train sequence model",
    mesh=None,
) -> tuple[WindowModel, np.ndarray]:
    """Train a window classifier on frame features (N, F) of demonstrations whose frame
    offsets are ``start`` (D + 1,) (every demonstration at least ``window`` frames): each step
    draws ``batch_size`` windows; the target is ``window_targets``' label. ``mesh``:
    data-parallel over its devices (``jaxgrasp.sharding``). Returns (the WindowModel, the loss
    of each step)."""
    feats = np.asarray(features, np.float32)
    if feats.ndim == 2 and len(feats):
        mean, std = feats.mean(0), feats.std(0) + 1e-6
        feats = (feats - mean) / std
    lab = _check_labels(labels, model.n_classes)
    if feats.ndim != 2 or len(feats) != len(lab):
        raise ValueError(f"features must be (N, F) with N = len(labels), got {feats.shape}")
    start = np.asarray(start, np.int64)
    if np.any(np.diff(start) < window) or start[0] != 0 or start[-1] != len(lab):
        raise ValueError(f"start must run from 0 to N with demonstrations of >= {window} frames")
    first = demo_windows(start, window)
    targets = np.concatenate(
        [
            window_targets(lab[start[d] : start[d + 1]], window, model.n_classes)
            for d in range(len(start) - 1)
        ]
    )
    tx = _adam(s)
    params = jax.jit(model.init)(jax.random.key(seed), jnp.zeros((1, window, feats.shape[1])))[
        "params"
    ]
    offsets = jnp.arange(window)

    def step(state, feats_d, first_d, targets_d, key):
        k_ids, k_drop = jax.random.split(key)
        ids = jax.random.choice(k_ids, first_d.shape[0], (s.batch_size,), replace=False)
        x, y = sharding.constrain_batch(
            (feats_d[first_d[ids][:, None] + offsets], targets_d[ids]), mesh
        )

        def loss_fn(p):
            logits = model.apply({"params": p}, x, train=True, rngs={"dropout": k_drop})
            return optax.softmax_cross_entropy_with_integer_labels(logits, y).mean()

        value, grads = jax.value_and_grad(loss_fn)(state["params"])
        updates, opt = tx.update(grads, state["opt"], state["params"])
        return {"params": optax.apply_updates(state["params"], updates), "opt": opt}, value

    if s.batch_size > len(first):
        raise ValueError(f"batch_size {s.batch_size} is larger than the windows ({len(first)})")
    state, losses = step_loop.run_steps(
        jax.jit(step, donate_argnums=0),
        {"params": params, "opt": tx.init(params)},
        (jnp.asarray(feats), jnp.asarray(first), jnp.asarray(targets, jnp.int32)),
        steps=s.steps,
        seed=seed,
        checkpoint_dir=checkpoint_dir,
        checkpoint_every=s.checkpoint_every,
        progress=progress,
        desc=desc,
        mesh=mesh,
    )
    return WindowModel(model, state["params"], jnp.asarray(mean), jnp.asarray(std)), losses


def window_probabilities(
    trained: WindowModel, features, window: int = WINDOW, batch: int = 512
) -> np.ndarray:
    """Softmax of a trained window classifier on every window of one video's features (T, F)
    -> (n_windows, C)."""
    feats = np.asarray(features, np.float32)
    if feats.ndim != 2 or len(feats) == 0:
        raise ValueError(f"features must be a non-empty (T, F) array, got shape {feats.shape}")
    if feats.shape[1] != trained.feature_mean.shape[0]:
        raise ValueError(
            f"features must have {trained.feature_mean.shape[0]} columns, got {feats.shape[1]}"
        )
    feats = (feats - np.asarray(trained.feature_mean)) / np.asarray(trained.feature_std)
    model, params = trained.model, trained.params
    first = window_starts(len(feats), window)
    w = min(window, len(feats))
    idx = first[:, None] + np.arange(w)
    apply = _jitted_apply_seq(model)
    out = []
    for i in range(0, len(idx), batch):
        chunk = idx[i : i + batch]
        pad = np.concatenate([chunk, np.repeat(chunk[-1:], batch - len(chunk), 0)])
        out.append(np.asarray(apply(params, feats[pad]))[: len(chunk)])
    return np.concatenate(out)


def _jitted_apply_seq(model):
    key = ("seq", model)
    if key not in _APPLY_CACHE:
        _APPLY_CACHE[key] = jax.jit(lambda p, x: jax.nn.softmax(model.apply({"params": p}, x)))
    return _APPLY_CACHE[key]
