"""Labelling every frame of a whole demonstration video at once (beyond paper B, whose LSTM sees
a 15-frame window): a bidirectional LSTM reads the video's per-frame features forwards and
backwards, so each frame's label draws on everything before and after it (a pick comes before
the place; a move's whole path shows whether it bends). Its per-frame probabilities feed the
grammar decoding (``learning.grammar.decode``).

``VideoLabeller``: dense projection -> ``layers`` x bidirectional LSTM (flax.linen RNNs of
OptimizedLSTMCells, each direction ``hidden`` units; padded frames past a video's length are
ignored through ``seq_lengths``) -> dropout -> dense -> logits per frame.

Each frame's features are the given ones with their change since the frame before (motion made
explicit), standardised with the training set's mean and spread. Training draws whole videos;
optionally each is mirrored left-right (``mirror_sign``: the sign each feature column takes in
the mirror image, e.g. -1 for a horizontal image coordinate), which keeps a path's straightness.

Shapes: features (N, F) of videos concatenated frame by frame, their offsets ``start`` (D + 1,);
labels (N,) int in [0, n_classes); one video's probabilities (T, n_classes).
"""

from __future__ import annotations

import flax.linen as nn
import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import steps as step_loop
from jaxgrasp.learning.action_recognition import RecognitionSettings

_CELLS = {"lstm": nn.OptimizedLSTMCell, "gru": nn.GRUCell}


class VideoLabeller(nn.Module):
    """(B, T, F) standardised features and (B,) lengths -> (B, T, n_classes) logits. cell:
    "lstm" or "gru" (as good here and nearly twice as fast on the CPU)."""

    hidden: int = 64
    layers: int = 2
    dropout: float = 0.2
    n_classes: int = 5
    cell: str = "lstm"

    @nn.compact
    def __call__(self, videos, lengths, train: bool = False):
        if self.cell not in _CELLS:
            raise ValueError(f"cell must be one of {sorted(_CELLS)}, got {self.cell!r}")
        cell = _CELLS[self.cell]
        x = nn.relu(nn.Dense(self.hidden)(videos))
        for _ in range(self.layers):
            x = nn.Bidirectional(nn.RNN(cell(self.hidden)), nn.RNN(cell(self.hidden)))(
                x, seq_lengths=lengths
            )
            x = nn.Dropout(self.dropout, deterministic=not train)(x)
        return nn.Dense(self.n_classes)(x)


@flax.struct.dataclass
class VideoModel:
    """A trained VideoLabeller: the module, its parameters, and the mean and spread (2F,) of
    the training features with their differences, which standardise its input."""

    model: nn.Module = flax.struct.field(pytree_node=False)
    params: dict
    feature_mean: jax.Array
    feature_std: jax.Array


def with_change(features):
    """Features (..., T, F) -> (..., T, 2F): each frame's features and their change since the
    frame before (zero at the first frame). NumPy or JAX arrays."""
    xp = jnp if isinstance(features, jax.Array) else np
    f = features if xp is jnp else np.asarray(features, np.float32)
    return xp.concatenate([f, xp.diff(f, axis=-2, prepend=f[..., :1, :])], -1)


def time_warp(videos, labels, lengths, rate):
    """Videos (B, T, F) [and labels (B, T), lengths (B,)] replayed at ``rate`` (B,) times their
    speed: frame i of the result is frame i x rate of the original (features interpolated
    linearly, the label of the nearest frame); the new lengths are floor((L - 1) / rate) + 1
    (at most T). Returns (videos, labels, lengths)."""
    T = videos.shape[1]
    new_len = jnp.minimum(jnp.floor((lengths - 1) / rate).astype(jnp.int32) + 1, T)
    pos = jnp.minimum(jnp.arange(T)[None] * rate[:, None], (lengths - 1)[:, None])  # (B, T)
    i0 = jnp.clip(jnp.floor(pos).astype(jnp.int32), 0, T - 2)
    w = (pos - i0)[..., None]
    take = jax.vmap(lambda a, i: a[i])
    x = take(videos, i0) * (1 - w) + take(videos, i0 + 1) * w
    y = take(labels, jnp.round(pos).astype(jnp.int32))
    return x, y, new_len


def _padded(features, labels, start, n_classes: int):
    feats = np.asarray(features, np.float32)
    if feats.ndim != 2 or len(feats) == 0 or not np.all(np.isfinite(feats)):
        raise ValueError(f"features must be a finite non-empty (N, F) array, got {feats.shape}")
    lab = np.asarray(labels)
    if lab.shape != (len(feats),) or not np.issubdtype(lab.dtype, np.integer):
        raise ValueError(f"labels must be ({len(feats)},) integers, got {lab.dtype} {lab.shape}")
    if lab.min() < 0 or lab.max() >= n_classes:
        raise ValueError(f"labels must be in [0, {n_classes}), got [{lab.min()}, {lab.max()}]")
    start = np.asarray(start, np.int64)
    if start.ndim != 1 or len(start) < 2 or start[0] != 0 or start[-1] != len(feats):
        raise ValueError(f"start must run from 0 to N = {len(feats)}, got {start[:3]}...")
    lengths = np.diff(start)
    if np.any(lengths < 2):
        raise ValueError("every video must have at least 2 frames")
    T = int(lengths.max())
    x = np.zeros((len(lengths), T, feats.shape[1]), np.float32)
    y = np.zeros((len(lengths), T), np.int32)
    for d, (a, b) in enumerate(zip(start[:-1], start[1:], strict=True)):
        x[d, : b - a] = feats[a:b]
        x[d, b - a :] = feats[b - 1]  # held at the last frame: no change past the end
        y[d, : b - a] = lab[a:b]
    return x, y, lengths


def train_video_labeller(
    model: VideoLabeller,
    s: RecognitionSettings,
    features,
    labels,
    start,
    *,
    mirror_sign=None,
    warp: float = 0.0,
    seed: int = 0,
    checkpoint_dir=None,
    progress=True,
    desc: str = "train video labeller",
    mesh=None,
) -> tuple[VideoModel, np.ndarray]:
    """Train ``model`` on whole videos: features (N, F) and labels (N,) of D videos whose frame
    offsets are ``start`` (D + 1,); each step draws ``s.batch_size`` videos (fewer if there are
    fewer) and minimises the mean cross entropy over their frames. ``mirror_sign`` (F,) of +-1:
    each drawn video is mirrored with probability 1/2 (the feature columns times these signs).
    ``warp``: each drawn video is replayed at a speed drawn log-uniformly from [1 / (1 + warp),
    1 + warp] (``time_warp``: people move at their own pace). ``mesh``: data-parallel over its
    devices (``jaxgrasp.sharding``). Returns (the VideoModel, the loss of each step)."""
    x, y, lengths = _padded(features, labels, start, model.n_classes)
    F = x.shape[2]
    if mirror_sign is None:
        sign = np.ones(F, np.float32)
    else:
        sign = np.asarray(mirror_sign, np.float32)
        if sign.shape != (F,) or not np.all(np.abs(sign) == 1):
            raise ValueError(f"mirror_sign must be ({F},) of +-1, got {sign.shape}")
    if not 0 <= warp < 1:
        raise ValueError(f"warp must be in [0, 1), got {warp}")
    # room for the slowest replay of the longest video
    extra = int(np.ceil(x.shape[1] * warp))
    x = np.concatenate([x, np.repeat(x[:, -1:], extra, 1)], 1)
    y = np.concatenate([y, np.repeat(y[:, -1:], extra, 1)], 1)
    valid = np.arange(x.shape[1])[None] < lengths[:, None]
    both = with_change(x)
    mean, std = both[valid].mean(0), both[valid].std(0) + 1e-6
    B = min(int(s.batch_size), len(lengths))
    warmup = max(1, s.steps // 20)  # 5% of the steps, then cosine to zero
    tx = optax.adam(
        optax.warmup_cosine_decay_schedule(0.0, s.learning_rate, warmup, max(s.steps, warmup + 1))
    )
    params = jax.jit(model.init)(
        jax.random.key(seed), jnp.zeros((1, x.shape[1], 2 * F)), jnp.array([x.shape[1]])
    )["params"]
    log_warp = float(np.log1p(warp))

    def step(state, x_d, y_d, len_d, key):
        k_ids, k_flip, k_warp, k_drop = jax.random.split(key, 4)
        ids = jax.random.choice(k_ids, x_d.shape[0], (B,), replace=False)
        flip = jax.random.bernoulli(k_flip, 0.5, (B, 1, 1))
        xb = jnp.where(flip, x_d[ids] * sign, x_d[ids])
        rate = jnp.exp(jax.random.uniform(k_warp, (B,), minval=-log_warp, maxval=log_warp))
        xb, yb, lb = time_warp(xb, y_d[ids], len_d[ids], rate)
        mask = (jnp.arange(x_d.shape[1])[None] < lb[:, None]).astype(jnp.float32)
        xb = (with_change(xb) - mean) / std * mask[..., None]
        xb, yb, lb, mask = sharding.constrain_batch((xb, yb, lb, mask), mesh)

        def loss_fn(p):
            logits = model.apply({"params": p}, xb, lb, train=True, rngs={"dropout": k_drop})
            ce = optax.softmax_cross_entropy_with_integer_labels(logits, yb)
            return (ce * mask).sum() / mask.sum()

        value, grads = jax.value_and_grad(loss_fn)(state["params"])
        updates, opt = tx.update(grads, state["opt"], state["params"])
        return {"params": optax.apply_updates(state["params"], updates), "opt": opt}, value

    state, losses = step_loop.run_steps(
        jax.jit(step, donate_argnums=0),
        {"params": params, "opt": tx.init(params)},
        (jnp.asarray(x), jnp.asarray(y), jnp.asarray(lengths, jnp.int32)),
        steps=s.steps,
        seed=seed,
        checkpoint_dir=checkpoint_dir,
        checkpoint_every=s.checkpoint_every,
        progress=progress,
        desc=desc,
        mesh=mesh,
    )
    return VideoModel(model, state["params"], jnp.asarray(mean), jnp.asarray(std)), losses


_BUCKET = 64  # videos are padded to a multiple of this many frames: few compiled shapes


def video_probabilities(trained: VideoModel, features) -> np.ndarray:
    """Softmax of a trained VideoModel over every frame of one video's features (T, F) ->
    (T, n_classes)."""
    f = np.asarray(features, np.float32)
    F = trained.feature_mean.shape[0] // 2
    if f.ndim != 2 or len(f) < 2 or f.shape[1] != F:
        raise ValueError(f"features must be (T >= 2, {F}), got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("features must be finite")
    T = len(f)
    x = (with_change(f) - np.asarray(trained.feature_mean)) / np.asarray(trained.feature_std)
    padded = np.zeros((1, -(-T // _BUCKET) * _BUCKET, 2 * F), np.float32)
    padded[0, :T] = x
    probs = _jitted_apply(trained.model)(trained.params, padded, np.array([T], np.int32))
    return np.asarray(probs[0, :T])


_APPLY_CACHE: dict = {}


def _jitted_apply(model):
    if model not in _APPLY_CACHE:
        _APPLY_CACHE[model] = jax.jit(
            lambda p, x, n: jax.nn.softmax(model.apply({"params": p}, x, n))
        )
    return _APPLY_CACHE[model]
