"""Learned grasp selection from a top view: paper B's GraspNet (thesis Sec. 4.2.3) and a
GG-CNN-style dense network (Morrison et al., 2018) as the comparison.

``GraspNet``, as paper B specifies it: an RGB crop centred on a grasp candidate -> four 5 x 5
convolutions of 8, 8, 16 and 16 filters, stride 2 -> global average pooling -> two fully
connected layers -> the grasp quality Q (a sigmoid: the success probability of grasping at the
crop's centre) and (O1, O2), the closing direction's doubled angle on the unit circle, decoded
by eq. 4-1: Phi = 1/2 atan2(O2, O1) (a parallel-jaw grasp at Phi is the one at Phi + pi).

``GGCNN``: fully convolutional (9 x 9 / 3, 5 x 5 / 2, 3 x 3 / 2 down, the same up as sub-pixel
convolutions, 2 x 2 heads; 69,788 parameters on RGB, GG-CNN's 62,420 on depth): per pixel the
quality, cos 2 Phi, sin 2 Phi and the opening, trained by squared error against maps drawn
from labelled grasps.

Angles are in the crop's frame: from its +x (columns rightwards) towards +y (rows upwards), the
``jaxgrasp.sim.grasp_views`` convention; the closing direction is the line the jaws move on.

A sample can be good at several angles (a disc at every one, a square at two): GraspNet's angle
loss is the squared distance of (O1, O2) to the *nearest* good angle's code, so the network
learns to point at one of them instead of their useless mean.

Shapes: crops (B, S, S, 3) uint8; angles (B, K) [rad]; maps (B, S, S).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import steps as step_loop

_FORMAT = "jaxgrasp-grasp-network-1"


def grasp_angle(o):
    """Eq. 4-1: (..., 2) (O1, O2) -> Phi = 1/2 atan2(O2, O1) in (-pi/2, pi/2] [rad]."""
    o = jnp.asarray(o)
    return 0.5 * jnp.arctan2(o[..., 1], o[..., 0])


def angle_code(phi):
    """The inverse of ``grasp_angle``: (...) [rad] -> (..., 2) (cos 2 Phi, sin 2 Phi)."""
    phi = jnp.asarray(phi)
    return jnp.stack([jnp.cos(2 * phi), jnp.sin(2 * phi)], axis=-1)


def _as_input(crops):
    return crops.astype(jnp.float32) / 255.0 - 0.5


class GraspNetOutput(NamedTuple):
    """quality_logit (B,): Q before its sigmoid; o (B, 2): (O1, O2)."""

    quality_logit: jax.Array
    o: jax.Array


class GraspNet(nn.Module):
    """Paper B's GraspNet (see the module docstring); ``hidden``: the first dense layer's
    width (the thesis does not give it)."""

    filters: tuple = (8, 8, 16, 16)
    kernel: int = 5
    hidden: int = 32

    @nn.compact
    def __call__(self, crops) -> GraspNetOutput:
        x = _as_input(crops)
        for f in self.filters:
            x = nn.relu(nn.Conv(f, (self.kernel, self.kernel), strides=2, padding="SAME")(x))
        x = x.mean(axis=(1, 2))  # global average pooling
        x = nn.relu(nn.Dense(self.hidden)(x))
        y = nn.Dense(3)(x)
        return GraspNetOutput(y[:, 0], y[:, 1:])


class GGCNNMaps(NamedTuple):
    """Per-pixel (B, S, S): quality, cos 2 Phi, sin 2 Phi, opening / ``WIDTH_SCALE_M``."""

    quality: jax.Array
    cos2: jax.Array
    sin2: jax.Array
    width: jax.Array


WIDTH_SCALE_M = 0.1  # GG-CNN's width map is the opening over this [m]


def _depth_to_space(x, s: int):
    """(B, H, W, s * s * C) -> (B, s * H, s * W, C): each pixel's channels become an s x s
    block (the sub-pixel convolution's shuffle)."""
    B, H, W, D = x.shape
    C = D // (s * s)
    return x.reshape(B, H, W, s, s, C).transpose(0, 1, 3, 2, 4, 5).reshape(B, H * s, W * s, C)


class GGCNN(nn.Module):
    """GG-CNN's layout on RGB (input side a multiple of 12). Its transposed convolutions
    (k x k, stride s) are sub-pixel convolutions: a ceil(k / s)-wide convolution to s * s times
    the channels, then depth-to-space, which is the same map as a transposed convolution of
    kernel s * ceil(k / s) (exactly GG-CNN's 9 x 9 / 3) and runs faster on XLA:CPU, where a
    strided transposed convolution multiplies the inserted zeros too."""

    filters: tuple = (32, 16, 8)
    kernels: tuple = (9, 5, 3)
    strides: tuple = (3, 2, 2)

    @nn.compact
    def __call__(self, images) -> GGCNNMaps:
        x = _as_input(images)
        for f, k, s in zip(self.filters, self.kernels, self.strides, strict=True):
            x = nn.relu(nn.Conv(f, (k, k), strides=s, padding="SAME")(x))
        ups = zip(self.filters[::-1], self.kernels[::-1], self.strides[::-1], strict=True)
        for f, k, s in ups:
            w = -(-k // s)
            x = nn.relu(_depth_to_space(nn.Conv(f * s * s, (w, w), padding="SAME")(x), s))
        heads = [nn.Conv(1, (2, 2), padding="SAME")(x)[..., 0] for _ in range(4)]
        return GGCNNMaps(*heads)


# ------------------------------------------------------------------------------ training data


class GraspSamples(NamedTuple):
    """GraspNet's training set: crops (N, S, S, 3) uint8 centred on a candidate; quality (N,)
    in [0, 1] (the target of Q); angles (N, K) [rad] and angle_ok (N, K) bool: the closing
    directions that are good there (no angle loss where none is)."""

    crops: np.ndarray
    quality: np.ndarray
    angles: np.ndarray
    angle_ok: np.ndarray


class GraspMaps(NamedTuple):
    """GG-CNN's training set: images (N, S, S, 3) uint8 and the target maps (N, S, S):
    quality in [0, 1], cos 2 Phi, sin 2 Phi, opening / ``WIDTH_SCALE_M``."""

    images: np.ndarray
    quality: np.ndarray
    cos2: np.ndarray
    sin2: np.ndarray
    width: np.ndarray


def check_samples(s: GraspSamples) -> GraspSamples:
    """``s`` as float32 / bool arrays, or a ValueError naming the field."""
    crops = _check_images(s.crops, "crops")
    n = len(crops)
    q = np.asarray(s.quality, np.float32)
    if q.shape != (n,) or not np.all((q >= 0) & (q <= 1)):
        raise ValueError(f"quality must be ({n},) in [0, 1], got shape {q.shape}")
    a = np.asarray(s.angles, np.float32)
    ok = np.asarray(s.angle_ok, bool)
    if a.ndim != 2 or len(a) != n or ok.shape != a.shape or not np.all(np.isfinite(a)):
        raise ValueError(f"angles and angle_ok must be finite ({n}, K), got {a.shape}, {ok.shape}")
    return GraspSamples(crops, q, a, ok)


def _check_images(images, name: str) -> np.ndarray:
    x = np.asarray(images)
    if x.ndim != 4 or x.shape[-1] != 3 or x.shape[1] != x.shape[2] or len(x) == 0:
        raise ValueError(f"{name} must be (N, S, S, 3) with N >= 1, got shape {x.shape}")
    if x.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8 RGB, got {x.dtype}")
    if x.shape[1] < 16:
        raise ValueError(f"{name} must be at least 16 x 16 px, got {x.shape[1]}")
    return x


def grasp_maps(side_px: int, pixels, angles, good, width_m, radius_px: float = 2.0):
    """GG-CNN's target maps from labelled grasps: (N, C, 2) centres (column, row) in an
    ``side_px`` view, (N, C) closing angles [rad], good (N, C) bool, openings (N, C) [m].
    Every good grasp paints a disc of ``radius_px`` with quality 1 and its angle and opening
    (a later one over an earlier one, as GG-CNN draws its rectangles); elsewhere all zeros.
    Returns (quality, cos2, sin2, width), each (N, side_px, side_px) float32."""
    p = np.asarray(pixels, np.float64)
    a, g, w = np.asarray(angles), np.asarray(good, bool), np.asarray(width_m)
    N, C = g.shape
    if p.shape != (N, C, 2) or a.shape != (N, C) or w.shape != (N, C):
        raise ValueError(f"pixels must be (N, C, 2) and angles, width_m (N, C) like good {g.shape}")
    jj, ii = np.meshgrid(np.arange(side_px), np.arange(side_px))
    maps = np.zeros((4, N, side_px, side_px), np.float32)
    for c in range(C):  # C is a handful of candidates per view: vectorised over views
        inside = (jj[None] - p[:, c, 0, None, None]) ** 2 + (ii[None] - p[:, c, 1, None, None]) ** 2
        paint = (inside <= radius_px**2) & g[:, c, None, None]
        vals = (1.0, np.cos(2 * a[:, c]), np.sin(2 * a[:, c]), w[:, c] / WIDTH_SCALE_M)
        for m, v in zip(maps, vals, strict=True):
            m[:] = np.where(paint, np.reshape(v, (-1, 1, 1)), m)
    return tuple(maps)


# ---------------------------------------------------------------------------- augmentation


def _dihedral(x, k, flip):
    """Images (B, S, S, ...) turned by k x 90 deg (counter-clockwise as seen) and then, where
    ``flip``, mirrored left-right; k (B,) int, flip (B,) bool."""
    turns = jnp.stack([jnp.rot90(x, r, axes=(1, 2)) for r in range(4)])
    x = jnp.take_along_axis(turns, k.reshape((1, -1) + (1,) * (x.ndim - 1)), axis=0)[0]
    return jnp.where(flip.reshape((-1,) + (1,) * (x.ndim - 1)), x[:, :, ::-1], x)


def _turned_angle(theta, k, flip):
    """A closing angle (B, ...) after ``_dihedral``'s turn and mirror."""
    shape = (-1,) + (1,) * (theta.ndim - 1)
    t = theta + 0.5 * jnp.pi * k.reshape(shape)
    return jnp.where(flip.reshape(shape), jnp.pi - t, t)


def _group_draw(key, B: int, group: str):
    """k, flip of a random element of the symmetry group: "dihedral" (the 8 turns and
    mirrors), "klein" (half turns and mirrors only: for labels that depend on the direction
    the demonstrator stands in, which a quarter turn would change)."""
    k_key, f_key = jax.random.split(key)
    k = jax.random.randint(k_key, (B,), 0, 4)
    if group == "klein":
        k = 2 * (k // 2)
    return k, jax.random.bernoulli(f_key, 0.5, (B,))


def _lighting(key, x):
    g_key, t_key = jax.random.split(key)
    B = x.shape[0]
    gain = jax.random.uniform(g_key, (B, 1, 1, 1), minval=0.8, maxval=1.2)
    gain = gain * jax.random.uniform(t_key, (B, 1, 1, 3), minval=0.9, maxval=1.1)
    return jnp.clip(x.astype(jnp.float32) * gain, 0, 255).astype(jnp.uint8)


# --------------------------------------------------------------------------------- training


@dataclasses.dataclass(frozen=True)
class GraspTrainSettings:
    """steps, batch_size, learning_rate (Adam, warm-up then cosine), angle_weight (GraspNet's
    angle loss against its quality loss), group ("dihedral" or "klein", see ``_group_draw``),
    checkpoint_every [steps]."""

    steps: int = 2000
    batch_size: int = 64
    learning_rate: float = 2e-3
    angle_weight: float = 1.0
    group: str = "dihedral"
    checkpoint_every: int = 500

    def __post_init__(self):
        if self.steps < 1 or self.batch_size < 1 or not self.learning_rate > 0:
            raise ValueError("steps and batch_size must be >= 1 and learning_rate > 0")
        if self.group not in ("dihedral", "klein"):
            raise ValueError(f"group must be 'dihedral' or 'klein', got {self.group!r}")


def _adam(s: GraspTrainSettings):
    warmup = max(1, s.steps // 20)
    return optax.adam(
        optax.warmup_cosine_decay_schedule(0.0, s.learning_rate, warmup, max(s.steps, warmup + 1))
    )


def graspnet_loss(out: GraspNetOutput, quality, angles, angle_ok, angle_weight: float):
    """Binary cross entropy of Q + angle_weight x the squared distance of (O1, O2) to the
    nearest good angle's code, averaged over the samples that have one."""
    bce = optax.sigmoid_binary_cross_entropy(out.quality_logit, quality).mean()
    d = jnp.sum((out.o[:, None, :] - angle_code(angles)) ** 2, axis=-1)  # (B, K)
    nearest = jnp.min(jnp.where(angle_ok, d, jnp.inf), axis=1)
    has = jnp.any(angle_ok, axis=1)
    ang = jnp.sum(jnp.where(has, nearest, 0.0)) / jnp.maximum(has.sum(), 1)
    return bce + angle_weight * ang


def _fit(model, s: GraspTrainSettings, data: tuple, batch_loss, *, side_px: int, seed: int,
         checkpoint_dir, progress: bool, desc: str, mesh) -> tuple[dict, np.ndarray]:  # fmt: skip
    """Adam on ``batch_loss(apply, data, key)`` (the minibatch drawn inside from ``key``;
    ``apply(x)`` runs the network on x split along the batch over ``mesh``, if one is given:
    data-parallel) for s.steps steps through ``steps.run_steps``."""
    tx = _adam(s)
    params = jax.jit(model.init)(
        jax.random.key(seed), jnp.zeros((1, side_px, side_px, 3), jnp.uint8)
    )["params"]

    def step(state, *data_and_key):
        *arrays, key = data_and_key

        def loss_fn(p):
            def apply(x):
                return model.apply({"params": p}, sharding.constrain_batch(x, mesh))

            return batch_loss(apply, arrays, key)

        value, grads = jax.value_and_grad(loss_fn)(state["params"])
        updates, opt = tx.update(grads, state["opt"], state["params"])
        return {"params": optax.apply_updates(state["params"], updates), "opt": opt}, value

    state, losses = step_loop.run_steps(
        jax.jit(step, donate_argnums=0),
        {"params": params, "opt": tx.init(params)},
        tuple(jnp.asarray(v) for v in data),
        steps=s.steps,
        seed=seed,
        checkpoint_dir=checkpoint_dir,
        checkpoint_every=s.checkpoint_every,
        progress=progress,
        desc=desc,
        mesh=mesh,
    )
    return state["params"], losses


def train_graspnet(
    model: GraspNet,
    s: GraspTrainSettings,
    samples: GraspSamples,
    *,
    seed: int = 0,
    checkpoint_dir=None,
    progress: bool = True,
    mesh=None,
) -> tuple[dict, np.ndarray]:
    """Train ``model`` on ``samples`` (random minibatches, turns / mirrors of ``s.group`` with
    the angles turned alike, lighting jitter); ``mesh``: data-parallel over its devices
    (``jaxgrasp.sharding``). Returns (params, the loss of each step)."""
    d = check_samples(samples)

    def batch_loss(apply, arrays, key):
        crops, quality, angles, ok = arrays
        k_ids, k_group, k_light = jax.random.split(key, 3)
        B = s.batch_size
        ids = jax.random.randint(k_ids, (B,), 0, crops.shape[0])
        k, flip = _group_draw(k_group, B, s.group)
        x = _lighting(k_light, _dihedral(crops[ids], k, flip))
        a = _turned_angle(angles[ids], k, flip)
        return graspnet_loss(apply(x), quality[ids], a, ok[ids], s.angle_weight)

    return _fit(model, s, tuple(d), batch_loss, side_px=d.crops.shape[1], seed=seed,
                checkpoint_dir=checkpoint_dir, progress=progress, desc="GraspNet",
                mesh=mesh)  # fmt: skip


def _turned_maps(m: GraspMaps, k, flip) -> GraspMaps:
    """The target maps after ``_dihedral``: the pixels move, and the doubled angle turns by
    k x 180 deg (cos and sin change sign for odd k) and mirrors (sin changes sign)."""
    images, q, c, s_, w = (_dihedral(v, k, flip) for v in m)
    sign = jnp.where(k % 2 == 1, -1.0, 1.0)[:, None, None]
    c, s_ = c * sign, s_ * sign
    s_ = jnp.where(flip[:, None, None], -s_, s_)
    return GraspMaps(images, q, c, s_, w)


def train_ggcnn(
    model: GGCNN,
    s: GraspTrainSettings,
    maps: GraspMaps,
    *,
    seed: int = 0,
    checkpoint_dir=None,
    progress: bool = True,
    mesh=None,
) -> tuple[dict, np.ndarray]:
    """Train ``model`` on ``maps`` by GG-CNN's loss (the mean squared error of the four maps),
    turns and mirrors of ``s.group`` applied to images and maps alike; ``mesh``: data-parallel
    over its devices. Returns (params, the loss of each step)."""
    images = _check_images(maps.images, "images")
    N, S = images.shape[:2]
    rest = [np.asarray(v, np.float32) for v in maps[1:]]
    if any(v.shape != (N, S, S) for v in rest):
        raise ValueError(f"every target map must be ({N}, {S}, {S})")

    def batch_loss(apply, arrays, key):
        k_ids, k_group, k_light = jax.random.split(key, 3)
        B = s.batch_size
        ids = jax.random.randint(k_ids, (B,), 0, arrays[0].shape[0])
        k, flip = _group_draw(k_group, B, s.group)
        t = _turned_maps(GraspMaps(*(v[ids] for v in arrays)), k, flip)
        out = apply(_lighting(k_light, t.images))
        return sum(jnp.mean((o - y) ** 2) for o, y in zip(out, t[1:], strict=True))

    return _fit(model, s, (images, *rest), batch_loss, side_px=S, seed=seed,
                checkpoint_dir=checkpoint_dir, progress=progress, desc="GG-CNN",
                mesh=mesh)  # fmt: skip


# ------------------------------------------------------------------------------- inference


class GraspChoice(NamedTuple):
    """The chosen grasp of each view: index (B,) of the candidate (GraspNet) or the flat pixel
    index row * S + column (GG-CNN); pixel (B, 2) (column, row) of its centre in the crop or
    view; angle (B,) [rad] in that frame; quality (B,) (GraspNet: Q in [0, 1])."""

    index: jax.Array
    pixel: jax.Array
    angle: jax.Array
    quality: jax.Array


@jax.jit
def _pick(q, phi):
    i = jnp.argmax(q, axis=1)
    take = lambda v: jnp.take_along_axis(v, i[:, None], axis=1)[:, 0]  # noqa: E731
    return i, take(q), take(phi)


def graspnet_choose(model: GraspNet, params, crops) -> GraspChoice:
    """GraspNet on (B, C, S, S, 3) crops, C candidates per view: the candidate of highest Q and
    its angle (eq. 4-1). ``pixel`` is the crop's centre (every candidate's grasp point)."""
    c = np.asarray(crops)
    if c.ndim != 5:
        raise ValueError(f"crops must be (B, C, S, S, 3), got shape {c.shape}")
    B, C, S = c.shape[:3]
    _check_images(c.reshape(B * C, S, S, 3), "crops")
    out = _apply(model, params, jnp.asarray(c.reshape(B * C, S, S, 3)))
    q = jax.nn.sigmoid(out.quality_logit).reshape(B, C)
    i, quality, phi = _pick(q, grasp_angle(out.o).reshape(B, C))
    centre = jnp.full((B, 2), (S - 1) / 2)
    return GraspChoice(i, centre, phi, quality)


_SMOOTH = np.exp(-0.5 * (np.arange(-4, 5) / 2.0) ** 2)  # GG-CNN filters its quality, sigma 2 px
_SMOOTH = (np.outer(_SMOOTH, _SMOOTH) / np.outer(_SMOOTH, _SMOOTH).sum()).astype(np.float32)


def ggcnn_choose(model: GGCNN, params, images) -> GraspChoice:
    """GG-CNN on (B, S, S, 3) views: the pixel of highest smoothed quality and its angle."""
    x = _check_images(images, "images")
    B, S = x.shape[:2]
    out = _apply(model, params, jnp.asarray(x))
    q = jax.lax.conv_general_dilated(
        out.quality[:, None], jnp.asarray(_SMOOTH)[None, None], (1, 1), "SAME"
    )[:, 0]
    phi = 0.5 * jnp.arctan2(out.sin2, out.cos2)
    i, quality, angle = _pick(q.reshape(B, -1), phi.reshape(B, -1))
    return GraspChoice(i, jnp.stack([i % S, i // S], axis=-1).astype(jnp.float32), angle, quality)


_APPLY = {}


def _apply(model, params, x):
    if model not in _APPLY:  # one jitted apply per model (flax modules hash by their fields)
        _APPLY[model] = jax.jit(lambda p, v: model.apply({"params": p}, v))
    return _APPLY[model](params, x)


def parameter_count(params) -> int:
    return int(sum(np.prod(np.shape(v)) for v in jax.tree.leaves(params)))


# ------------------------------------------------------------------------------ save / load

_MODELS = {"graspnet": GraspNet, "ggcnn": GGCNN}


def save(folder: str | Path, model: GraspNet | GGCNN, params, *, side_px: int, meta=None) -> Path:
    """Write a trained network to ``folder``: ``network.json`` (its kind, fields, input side
    and ``meta``) and ``params.msgpack`` (flax msgpack, no pickle), both atomically."""
    from flax import serialization

    from jaxgrasp import io

    kind = {v: k for k, v in _MODELS.items()}.get(type(model))
    if kind is None:
        raise ValueError(f"model must be a GraspNet or a GGCNN, got {type(model).__name__}")
    folder = Path(folder)
    fields = {
        f.name: list(getattr(model, f.name))
        if isinstance(getattr(model, f.name), tuple)
        else getattr(model, f.name)
        for f in dataclasses.fields(model)
        if f.name not in ("parent", "name")
    }
    with io.atomic_path(folder / "params.msgpack") as tmp:
        tmp.write_bytes(serialization.msgpack_serialize(jax.device_get(params)))
    io.write_json_atomic(
        {
            "format": _FORMAT,
            "kind": kind,
            "fields": fields,
            "side_px": int(side_px),
            "meta": meta or {},
        },
        folder / "network.json",
    )
    return folder


class SavedNetwork(NamedTuple):
    model: GraspNet | GGCNN
    params: dict
    side_px: int
    meta: dict


def load(folder: str | Path) -> SavedNetwork:
    """The network ``save`` wrote to ``folder``; its parameters must fit the described model
    (a ValueError names what does not)."""
    from flax import serialization

    folder = Path(folder)
    try:
        spec = json.loads((folder / "network.json").read_text())
        blob = (folder / "params.msgpack").read_bytes()
    except (OSError, ValueError) as e:
        raise ValueError(f"{folder}: not a saved grasp network ({e})") from None
    if not isinstance(spec, dict) or spec.get("format") != _FORMAT:
        raise ValueError(f"{folder}/network.json: format must be {_FORMAT}")
    if spec.get("kind") not in _MODELS or not isinstance(spec.get("fields"), dict):
        raise ValueError(f"{folder}/network.json: kind must be one of {sorted(_MODELS)}")
    try:
        fields = {k: tuple(v) if isinstance(v, list) else v for k, v in spec["fields"].items()}
        model = _MODELS[spec["kind"]](**fields)
        side = int(spec["side_px"])
        like = jax.eval_shape(
            model.init, jax.random.key(0), jnp.zeros((1, side, side, 3), jnp.uint8)
        )
    except (TypeError, ValueError, KeyError) as e:
        raise ValueError(f"{folder}/network.json: does not describe a network ({e})") from None
    try:
        params = serialization.msgpack_restore(blob)
    except Exception as e:  # msgpack raises several types for corrupt bytes
        raise ValueError(f"{folder}/params.msgpack: unreadable ({e})") from None
    want = jax.tree.map(lambda a: (a.shape, str(a.dtype)), like["params"])
    try:
        got = jax.tree.map(lambda a: (np.shape(a), str(np.asarray(a).dtype)), params)
    except TypeError:
        got = None
    if got != want:
        raise ValueError(f"{folder}/params.msgpack: parameters do not fit the described network")
    return SavedNetwork(model, jax.tree.map(jnp.asarray, params), side, dict(spec.get("meta", {})))
