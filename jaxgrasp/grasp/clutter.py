"""Clutter analysis of paper A (Figs. 13, 16): the k nearest objects around a target (k = 5:
the target and four neighbours), a circle of the gripper's finger span around the target and
one of each neighbour's extent; a neighbour whose circle overlaps the target's is an obstacle,
the most overlapping one is pushed first, along the line from the target through it.

Pure JAX, jit and vmap friendly (scenes padded to a fixed number of objects with ``valid``).
Units: metres in the tray plane (any planar frame).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int


class Obstacles(NamedTuple):
    """The target's k - 1 nearest neighbours (nearest first): index (-1 where the scene has
    fewer objects), centre distance [m], circle overlap [m] (r_target + r_neighbour - distance;
    > 0: the circles overlap), is_obstacle (bool), and ``worst``: the index of the most
    overlapping obstacle (-1 if none)."""

    index: Int[Array, "*batch k1"]
    distance: Float[Array, "*batch k1"]
    overlap: Float[Array, "*batch k1"]
    is_obstacle: Bool[Array, "*batch k1"]
    worst: Int[Array, "*batch"]


@functools.partial(jax.jit, static_argnames=("k",))
def _knn(centres, radii, valid, target, span_radius, margin, k: int = 5):
    d = jnp.linalg.norm(centres - centres[target], axis=-1)
    n = centres.shape[0]
    usable = valid & (jnp.arange(n) != target)
    key = jnp.where(usable, d, jnp.inf)
    neg, idx = jax.lax.top_k(-key, k - 1)
    found = jnp.isfinite(neg)
    dist = jnp.where(found, -neg, jnp.inf)
    overlap = jnp.where(found, span_radius + radii[idx] + margin - dist, -jnp.inf)
    obstacle = found & (overlap > 0)
    worst_slot = jnp.argmax(jnp.where(obstacle, overlap, -jnp.inf))
    worst = jnp.where(jnp.any(obstacle), idx[worst_slot], -1)
    return Obstacles(jnp.where(found, idx, -1), dist, overlap, obstacle, worst)


def knn_obstacles(
    centres: Float[Array, "*batch N 2"],
    radii: Float[Array, "*batch N"],
    target: Int[Array, "*batch"] | int,
    *,
    span_radius: float,
    k: int = 5,
    valid: Bool[Array, "*batch N"] | None = None,
    margin: float = 0.0,
) -> Obstacles:
    """Paper A's kNN obstacle test around object ``target``.

    Args:
      centres: (..., N, 2) object centres [m]; radii: (..., N) each object's circle radius [m]
        (e.g. sqrt(area / pi) of its footprint).
      target: index of the target in each scene.
      span_radius: radius of the target's circle: half the gripper's finger span [m].
      k: neighbourhood size including the target (paper A: 5).
      valid: (..., N) False for padding.
      margin: extra clearance [m] added to every overlap.
    """
    c = jnp.asarray(centres)
    r = jnp.asarray(radii, c.dtype)
    if c.ndim < 2 or c.shape[-1] != 2:
        raise ValueError(f"centres must have shape (..., N, 2), got {c.shape}")
    if r.shape != c.shape[:-1]:
        raise ValueError(f"radii must have shape {c.shape[:-1]}, got {r.shape}")
    if not k >= 2 or k - 1 > c.shape[-2]:
        raise ValueError(f"k must be in 2..N + 1 = {c.shape[-2] + 1}, got {k}")
    if not span_radius > 0:
        raise ValueError(f"span_radius must be > 0, got {span_radius}")
    v = jnp.ones(c.shape[:-1], bool) if valid is None else jnp.asarray(valid, bool)
    if v.shape != c.shape[:-1]:
        raise ValueError(f"valid must have shape {c.shape[:-1]}, got {v.shape}")
    t = jnp.broadcast_to(jnp.asarray(target, jnp.int32), c.shape[:-2])
    fn = lambda cc, rr, vv, tt: _knn(cc, rr, vv, tt, span_radius, margin, k=k)  # noqa: E731
    for _ in range(c.ndim - 2):
        fn = jax.vmap(fn)
    return fn(c, r, v, t)


class Push(NamedTuple):
    """A straight push in the plane: the pushing pad descends at ``start`` [m] beside the
    obstacle, on the target's side, and moves to ``end`` [m] along ``direction``."""

    start: Float[Array, "*batch 2"]
    end: Float[Array, "*batch 2"]
    direction: Float[Array, "*batch 2"]


def plan_push(
    target_xy: Float[Array, "*batch 2"],
    obstacle_xy: Float[Array, "*batch 2"],
    obstacle_radius: Float[Array, "*batch"],
    overlap: Float[Array, "*batch"],
    lo: Float[Array, "2"],
    hi: Float[Array, "2"],
    pad_half_width: float = 0.007,
    extra: float = 0.03,
) -> Push:
    """Push the obstacle directly away from the target until the circles clear by ``extra``:
    start at the obstacle's near side (its radius + ``pad_half_width``, half the pushing pad's
    thickness plus a clearance, from its centre, towards the target), travel overlap + extra +
    the start offset, the end clipped to the box [lo, hi] (the tray's inside). Coincident
    centres push along +x."""
    t, o = jnp.asarray(target_xy), jnp.asarray(obstacle_xy)
    if t.shape[-1:] != (2,) or o.shape[-1:] != (2,):
        raise ValueError(f"target_xy and obstacle_xy must be (..., 2), got {t.shape}, {o.shape}")
    lo_a, hi_a = jnp.asarray(lo), jnp.asarray(hi)
    if lo_a.shape != (2,) or hi_a.shape != (2,):
        raise ValueError(f"lo and hi must be (2,) corners, got {lo_a.shape}, {hi_a.shape}")
    args = (t, o, jnp.asarray(obstacle_radius), jnp.asarray(overlap))
    # values are checked when concrete (under an outer jit only the shapes can be)
    if not any(isinstance(a, jax.core.Tracer) for a in (*args, lo_a, hi_a)):
        if not all(bool(jnp.all(jnp.isfinite(a))) for a in (*args, lo_a, hi_a)):
            raise ValueError("plan_push inputs must be finite")
        if not bool(jnp.all(lo_a <= hi_a)):
            raise ValueError(f"lo must be <= hi, got {lo}, {hi}")
    return _plan_push(*args, lo_a, hi_a, pad_half_width, extra)


@jax.jit
def _plan_push(t, o, obstacle_radius, overlap, lo, hi, pad_half_width, extra) -> Push:
    d = o - t
    n = jnp.linalg.norm(d, axis=-1, keepdims=True)
    u = jnp.where(n > 1e-9, d / jnp.maximum(n, 1e-9), jnp.array([1.0, 0.0], d.dtype))
    back = (jnp.asarray(obstacle_radius) + pad_half_width)[..., None]
    start = o - u * back
    travel = (jnp.maximum(jnp.asarray(overlap), 0.0) + extra)[..., None] + back
    end = jnp.clip(start + u * travel, lo, hi)
    return Push(start, end, u)
