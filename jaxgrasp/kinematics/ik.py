"""Batched, multi-seed Levenberg-Marquardt inverse kinematics on the full 6-D pose error.

For each target, ``num_seeds`` starting configurations (random inside the limits, the first one
replaced by ``q_init`` when given) run projected Levenberg-Marquardt in parallel:

    e   = W [p_target - p(q);  log(R_target R(q)^T)]          (base frame, W = diag(1, 1, 1, w_rot))
    dq  = (J_W^T J_W + lambda I)^-1 J_W^T e,   lambda = mu * |e|^2 + lambda_min
    q'  = clip(q + dq, lower, upper)              accepted only if |e(q')| < |e(q)|

with mu shrinking after an accepted step and growing after a rejected one. The error-dependent
damping (Sugihara, "Solvability-unconcerned inverse kinematics by the Levenberg-Marquardt
method", 2011) gives Gauss-Newton's quadratic convergence near a solution and a short, safe step
far from it or near a singularity; the accept test makes every iterate at least as good as the
last; clipping keeps q inside the limits at every step. A seed that stops making progress (a local
minimum, often pinned at a joint limit) restarts from the next point of a Kronecker (golden
ratio) sequence started at its random seed: deterministic, cheap, and well spread. A target stops
iterating once any of its seeds is within tolerance or after ``max_iters``; the best seed is
returned. The batch is worked in rounds of the targets still searching (``rounds.py``), so a few
slow targets do not make every target pay for their iterations.

Speed: the loop body is scalar code vmapped over targets and seeds (see ``fk.py``): the normal
equations are built entry by entry and solved by an unrolled Cholesky factorisation, the rotation
log map picks its pivot with ``where`` instead of an argmax (``unrolled.py``), and the loop state
is a tuple of scalars (no stacked (n,) vectors), so one LM iteration of the whole batch is a few
fused elementwise kernels, with no batched ``dot`` or LAPACK call.

Fixed joints (paper D fixes q4 = 0 and sets q6 from the object) are left out of the normal
equations, so they keep their ``q_fixed`` value exactly. Position-only targets zero the rotation
rows of W.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial, reduce
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.kinematics import se3
from jaxgrasp.kinematics.chain import DHChain, check_q
from jaxgrasp.kinematics.fk import cross3, jacobian_columns, walk
from jaxgrasp.kinematics.rounds import iterate_in_rounds
from jaxgrasp.kinematics.serial import SerialChain
from jaxgrasp.kinematics.unrolled import rotation_log, spd_solve


@struct.dataclass
class IKResult:
    """Result of ``jg.ik`` for a batch of targets (leading axes ``...`` of T_target).

    Attributes:
      q: (..., n) best joint angles found [rad], always finite and inside the limits.
      pos_err: (...,) TCP position error at q [m].
      rot_err: (...,) geodesic rotation error at q [rad] (not part of success if position_only).
      success: (...,) pos_err <= pos_tol, rot_err <= rot_tol (unless position_only), q inside the
        limits and the target finite.
      iterations: (...,) LM iterations spent on the target.
    """

    q: Float[Array, "*batch n"]
    pos_err: Float[Array, "*batch"]
    rot_err: Float[Array, "*batch"]
    success: Bool[Array, "*batch"]
    iterations: Int[Array, "*batch"]


class _Options(struct.PyTreeNode):
    """Static solver settings (hashable; part of the jit cache key)."""

    num_seeds: int = struct.field(pytree_node=False)
    position_only: bool = struct.field(pytree_node=False)
    axis: int = struct.field(pytree_node=False)  # -1: full rotation; 0/1/2: align that TCP axis
    free: tuple[bool, ...] = struct.field(pytree_node=False)
    posture: bool = struct.field(pytree_node=False, default=False)  # pull towards q_rest


class _Target(NamedTuple):
    """One target's data, fixed during the search (tuples of scalars)."""

    R_t: tuple  # 3x3 target rotation, rows
    p_t: tuple  # target position [m]
    q_fixed: tuple  # n joint values [rad], clipped to the limits (used for the fixed joints)
    q_rest: tuple  # n rest joint values [rad] (posture term)
    u0: tuple  # n arrays (S,): each seed's start in the unit cube of joint ranges
    ok: jax.Array  # target and fixed values finite


class _Lane(NamedTuple):
    """One seed's state in the LM loop: q and best_q are tuples of n joint scalars [rad]."""

    q: tuple
    mu: jax.Array  # damping scale (lambda = mu |e|^2 + lambda_min)
    stall: jax.Array  # iterations since the last 10% cut of the error
    restarts: jax.Array  # restarts so far (the Kronecker sequence's index)
    best_q: tuple
    best_cost: jax.Array
    best_ok: jax.Array  # the best iterate is within tolerance


_PROGRESS = 0.9  # an iteration "progresses" if it cuts the squared error by 10% or more
_STALL = 6  # iterations without progress before a seed is restarted
# Kronecker sequence steps (fractional parts of square roots of primes): restart k of a seed
# starts at frac(u0 + k * _KRONECKER) in the unit cube of joint ranges.
_KRONECKER = tuple(float(np.sqrt(p) % 1.0) for p in (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37))


class _LM:
    """Projected Levenberg-Marquardt towards one target from ``num_seeds`` seeds (module
    docstring); ``prepare``, ``iterate`` and ``finish`` act on one target and are vmapped over
    the batch."""

    def __init__(self, chain, tols, opts: _Options):
        self.chain, self.opts = chain, opts
        (self.pos_tol, self.rot_tol, rot_weight, self.lambda_min, self.max_step,
         self.posture_weight) = tols  # fmt: skip
        n = chain.n_joints
        self.n = n
        self.free = [i for i in range(n) if opts.free[i]]
        self.lo = [chain.lower[i] for i in range(n)]
        self.hi = [chain.upper[i] for i in range(n)]
        self.w_rot = jnp.zeros_like(rot_weight) if opts.position_only else rot_weight
        self.W = (1.0, 1.0, 1.0, self.w_rot, self.w_rot, self.w_rot)

    def weighted_error(self, tgt: _Target, w) -> list:  # Walk -> 6 scalars
        opts, R_t = self.opts, tgt.R_t
        cols = (w.tcp.x, w.tcp.y, w.tcp.z)
        if opts.position_only:
            e_rot = (0.0, 0.0, 0.0)
        elif opts.axis >= 0:  # align one TCP axis: residual a_target - a (chord, 2 sin(angle/2))
            e_rot = tuple(R_t[k][opts.axis] - cols[opts.axis][k] for k in range(3))
        else:
            R_err = [
                [sum(R_t[r][k] * cols[k][c] for k in range(3)) for c in range(3)] for r in range(3)
            ]
            e_rot = rotation_log(R_err)
        e = [tgt.p_t[k] - w.tcp.p[k] for k in range(3)] + list(e_rot)
        return [e[r] * self.W[r] for r in range(6)]

    def converged(self, e_w):
        ok = e_w[0] ** 2 + e_w[1] ** 2 + e_w[2] ** 2 <= self.pos_tol**2
        if not self.opts.position_only:
            # axis mode: the residual is the chord 2 sin(angle / 2) of the axis angle
            bound = 2.0 * jnp.sin(0.5 * self.rot_tol) if self.opts.axis >= 0 else self.rot_tol
            ok &= e_w[3] ** 2 + e_w[4] ** 2 + e_w[5] ** 2 <= (bound * self.w_rot) ** 2
        return ok

    def kronecker(self, tgt: _Target, u0, restarts):  # a restart point in q (n scalars)
        lo, hi = self.lo, self.hi
        return tuple(
            lo[i] + jnp.mod(u0[i] + restarts * _KRONECKER[i], 1.0) * (hi[i] - lo[i])
            if self.opts.free[i]
            else tgt.q_fixed[i]
            for i in range(self.n)
        )

    def prepare(self, T_target, key, q_fixed, q_init, q_rest) -> tuple[_Target, _Lane]:
        """The target's data and its seeds' starting lanes (S,)."""
        n, S, opts, lo, hi = self.n, self.opts.num_seeds, self.opts, self.lo, self.hi
        dtype = T_target.dtype
        ok = jnp.all(jnp.isfinite(T_target))
        # A non-finite target is replaced by a harmless one so that the iterates stay finite;
        # it can never count as a success.
        T_t = jnp.where(ok, T_target, jnp.eye(4, dtype=dtype))
        # Non-finite fixed values make the target unsolvable (success=False), never NaN in q.
        for i in range(n):
            if not opts.free[i]:
                ok &= jnp.isfinite(q_fixed[i])
        u0 = jax.random.uniform(key, (S, n), dtype=dtype)
        tgt = _Target(
            R_t=tuple(tuple(T_t[r, c] for c in range(3)) for r in range(3)),
            p_t=tuple(T_t[r, 3] for r in range(3)),
            q_fixed=tuple(
                jnp.clip(jnp.where(jnp.isfinite(q_fixed[i]), q_fixed[i], 0.0), lo[i], hi[i])
                for i in range(n)
            ),
            q_rest=tuple(q_rest[i] for i in range(n)),
            u0=tuple(u0[:, i] for i in range(n)),
            ok=ok,
        )
        q0 = self.kronecker(tgt, tgt.u0, jnp.zeros((S,), dtype))
        # seed 0 starts at the user's guess (or the rest configuration, given by ik() then); a
        # non-finite guess (NaN: none given) is ignored, that seed stays random
        seed0 = jnp.arange(S) == 0
        q0 = tuple(
            jnp.where(seed0 & jnp.isfinite(q_init[i]), q_init[i], q0[i]) if opts.free[i] else q0[i]
            for i in range(n)
        )
        q0 = tuple(jnp.broadcast_to(jnp.clip(v, lo[i], hi[i]), (S,)) for i, v in enumerate(q0))
        e0 = jax.vmap(lambda q: self.weighted_error(tgt, walk(self.chain, q)))(q0)
        cost0 = sum(v * v for v in e0)
        zeros_i = jnp.zeros((S,), jnp.int32)
        lanes = _Lane(q0, jnp.ones((S,), dtype), zeros_i, jnp.zeros((S,), dtype), q0, cost0,
                      self.converged(e0))  # fmt: skip
        return tgt, lanes

    def step(self, tgt: _Target, lane: _Lane, u0) -> _Lane:
        """One LM iteration of one seed."""
        chain, opts, free, lo, hi, W = self.chain, self.opts, self.free, self.lo, self.hi, self.W
        q, mu, stall, restarts, best_q, best_cost, best_ok = lane
        w = walk(chain, q)
        e_w = self.weighted_error(tgt, w)
        cost = sum(v * v for v in e_w)
        J = jacobian_columns(chain, w)
        if opts.axis >= 0:  # rotation rows become d(a)/dq_i = omega_i x a
            a = (w.tcp.x, w.tcp.y, w.tcp.z)[opts.axis]
            J = [col[:3] + cross3(col[3:], a) for col in J]
        Jw = {i: [J[i][r] * W[r] for r in range(6)] for i in free}
        lam = mu * cost + self.lambda_min
        A = [
            [sum(Jw[a][r] * Jw[b][r] for r in range(6)) + (lam if a == b else 0.0) for b in free]
            for a in free
        ]
        g = [sum(Jw[a][r] * e_w[r] for r in range(6)) for a in free]
        dq = spd_solve(A, g)

        def trial(dq):  # capped, clipped to the limits, evaluated
            # the linearisation is not trusted over more than max_step rad per joint
            biggest = reduce(jnp.maximum, [jnp.abs(v) for v in dq])
            shrink = jnp.minimum(1.0, self.max_step / (biggest + 1e-12))
            dq = [jnp.where(jnp.isfinite(v), v * shrink, 0.0) for v in dq]
            q_new = list(q)
            for k, i in enumerate(free):
                q_new[i] = jnp.clip(q[i] + dq[k], lo[i], hi[i])
            e_new = self.weighted_error(tgt, walk(chain, q_new))
            return q_new, e_new, sum(v * v for v in e_new)

        q_new, e_new, cost_new = trial(dq)
        if opts.posture:
            # redundancy: also a step towards q_rest projected on the task's null space,
            # v - Jw^T (Jw Jw^T + lambda I)^-1 Jw v (to first order it leaves the error as it
            # is), taken when the combined step is at least as good as the plain one, or keeps a
            # converged seed converged; it shrinks as the damping grows
            v = [self.posture_weight / (1.0 + mu) * (tgt.q_rest[i] - q[i]) for i in free]
            Jv = [sum(Jw[a][r] * v[k] for k, a in enumerate(free)) for r in range(6)]
            M = [
                [sum(Jw[a][r] * Jw[a][c] for a in free) + lam * (r == c) for c in range(6)]
                for r in range(6)
            ]
            y = spd_solve(M, Jv)
            null = [v[k] - sum(Jw[a][r] * y[r] for r in range(6)) for k, a in enumerate(free)]
            q_p, e_p, cost_p = trial([dq[k] + null[k] for k in range(len(free))])
            use = (cost_p <= cost_new) | (self.converged(e_p) & self.converged(e_new))
            q_new = [jnp.where(use, a, b) for a, b in zip(q_p, q_new, strict=True)]
            e_new = [jnp.where(use, a, b) for a, b in zip(e_p, e_new, strict=True)]
            cost_new = jnp.where(use, cost_p, cost_new)
        better = cost_new < cost
        progress = cost_new < _PROGRESS * cost
        q = tuple(jnp.where(better, a, b) for a, b in zip(q_new, q, strict=True))
        cost = jnp.where(better, cost_new, cost)
        ok = jnp.where(better, self.converged(e_new), self.converged(e_w))
        mu = jnp.where(better, mu * 0.5, mu * 4.0)
        # the best iterate so far ranks converged first, then by cost (lexicographic: an offset
        # like cost + 1e6 would swallow float32 costs of ~1e-8)
        take = (ok & ~best_ok) | ((ok == best_ok) & (cost < best_cost))
        best_q = tuple(jnp.where(take, a, b) for a, b in zip(q, best_q, strict=True))
        best_cost = jnp.where(take, cost, best_cost)
        best_ok = best_ok | ok
        # A seed that has not cut its error by 10% for _STALL iterations restarts.
        stall = jnp.where(progress, 0, stall + 1)
        restart = stall >= _STALL
        restarts = jnp.where(restart, restarts + 1, restarts)
        fresh = self.kronecker(tgt, u0, restarts)
        q = tuple(jnp.where(restart, a, b) for a, b in zip(fresh, q, strict=True))
        mu = jnp.where(restart, 1.0, mu)
        stall = jnp.where(restart, 0, stall)
        return _Lane(q, mu, stall, restarts, best_q, best_cost, best_ok)

    def iterate(self, tgt: _Target, lanes: _Lane) -> _Lane:
        """One LM iteration of all the target's seeds."""
        return jax.vmap(self.step, in_axes=(None, 0, 0))(tgt, lanes, tgt.u0)

    def finish(self, tgt: _Target, lanes: _Lane):
        """(q (n,), pos_err, rot_err, success) of the best seed."""
        chain, opts = self.chain, self.opts
        best_q, best_cost, best_ok = lanes.best_q, lanes.best_cost, lanes.best_ok
        # the cheapest converged seed, else the cheapest seed
        rank = best_cost
        if opts.posture:  # of the converged seeds, the one nearest the rest configuration
            dist = sum((best_q[i] - tgt.q_rest[i]) ** 2 for i in self.free)
            rank = jnp.where(best_ok, dist, best_cost)
        best = jnp.argmin(jnp.where(best_ok == jnp.any(best_ok), rank, jnp.inf))
        q_best = jnp.stack([v[best] for v in best_q])
        w = walk(chain, q_best)
        T = jnp.stack(w.tcp.rows12()).reshape(3, 4)
        R_t = jnp.array(tgt.R_t)
        pos_err = se3.safe_norm(jnp.stack(tgt.p_t) - T[:, 3])
        if opts.axis >= 0:
            a_t, a = R_t[:, opts.axis], T[:, opts.axis]
            rot_err = jnp.arctan2(se3.safe_norm(jnp.cross(a_t, a)), jnp.dot(a_t, a))
        else:
            rot_err = se3.rotation_angle(R_t, T[:, :3])
        in_limits = jnp.all((q_best >= chain.lower) & (q_best <= chain.upper))
        success = (pos_err <= self.pos_tol) & in_limits & tgt.ok
        if not opts.position_only:
            success &= rot_err <= self.rot_tol
        return q_best, pos_err, rot_err, success


@partial(jax.jit, static_argnames=("opts",))
def _ik_kernel(chain, T_target, q_init, q_fixed, q_rest, key, tols, max_iters, opts: _Options):
    # max_iters is traced (the while_loop's bound), so changing it does not recompile
    batch = T_target.shape[:-2]
    n = chain.n_joints
    T_flat = T_target.reshape((-1, 4, 4))
    B = T_flat.shape[0]
    keys = jax.random.split(key, B)
    q_fixed_flat = jnp.broadcast_to(q_fixed, batch + (n,)).reshape(B, n)
    q_init_flat = jnp.broadcast_to(q_init, batch + (n,)).reshape(B, n)
    q_rest_flat = jnp.broadcast_to(q_rest, batch + (n,)).reshape(B, n)
    lm = _LM(chain, tols, opts)
    tgts, lanes = jax.vmap(lm.prepare)(T_flat, keys, q_fixed_flat, q_init_flat, q_rest_flat)
    lanes, it = iterate_in_rounds(
        lm.iterate, lambda lanes: jnp.any(lanes.best_ok), tgts, lanes, max_iters
    )
    q, pos_err, rot_err, success = jax.vmap(lm.finish)(tgts, lanes)
    return IKResult(
        q=q.reshape(batch + (n,)),
        pos_err=pos_err.reshape(batch),
        rot_err=rot_err.reshape(batch),
        success=success.reshape(batch),
        iterations=it.reshape(batch),
    )


def _check_broadcast(x, batch: tuple[int, ...], name: str):
    try:
        ok = np.broadcast_shapes(x.shape[:-1], batch) == batch
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"{name} must broadcast to {batch + x.shape[-1:]}, got {x.shape}")
    return x


def _check_positive(value, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def ik(
    chain: DHChain,
    T_target: Float[Array, "*batch 4 4"],
    *,
    key: Array,
    q_init: Float[Array, "*batch n"] | None = None,
    num_seeds: int | None = None,
    max_iters: int = 100,
    pos_tol: float = 1e-4,
    rot_tol: float = 1e-3,
    position_only: bool = False,
    orientation_axis: int | None = None,
    fixed_joints: Sequence[int] = (),
    q_fixed: Float[Array, "*batch n"] | None = None,
    rot_weight: float = 0.2,
    lambda_min: float = 1e-6,
    max_step: float = 0.5,
    q_rest: Float[Array, "*batch n"] | None = None,
    posture_weight: float = 0.5,
) -> IKResult:
    """Solve T_base_tcp(q) = T_target for a batch of targets.

    Args:
      chain: the robot (``jg.robots.load`` / ``jg.dh_chain``).
      T_target: (..., 4, 4) target TCP poses in the base frame [m]; with ``position_only`` also
        (..., 3) positions.
      key: a ``jax.random`` key; the result is deterministic for a given key.
      q_init: optional (..., n) initial guess, used as the first seed (others stay random).
      num_seeds: starting configurations per target, run in parallel (None: 8, or 16 for a
        chain of more than six joints, whose redundancy needs more starts).
      max_iters: LM iterations at most (an int, or a traced integer: changing it never
        recompiles; nor do new tolerances or targets, or another batch shape of as many
        targets).
      pos_tol, rot_tol: success tolerances [m], [rad] (defaults 0.1 mm, 0.001 rad).
      position_only: ignore the orientation of the target.
      orientation_axis: 0, 1 or 2: match only that axis (x, y, z) of the target's rotation, e.g.
        2 for a gripper's approach axis (paper D's orientation vector); rot_err is then the angle
        between the two axes. None (default): the full rotation.
      fixed_joints: indices (0-based) of joints held at their ``q_fixed`` values.
      q_fixed: (..., n) or (n,) values of the fixed joints (other entries ignored); default 0.
      rot_weight: weight of the rotation error against the position error [m/rad].
      lambda_min: damping floor (keeps steps finite at singular configurations).
      max_step: largest joint change per iteration [rad].
      q_rest: optional (..., n) or (n,) rest configuration for redundant arms: each iteration
        also steps towards it in the null space of the task (leaving the pose error as it is to
        first order), seed 0 starts there (unless ``q_init``), and of the seeds that converge
        the one nearest to it is returned.
      posture_weight: the share of the way to ``q_rest`` a null-space step goes (before
        damping), in (0, 1].

    Returns:
      IKResult with q (..., n), pos_err, rot_err, success, iterations (...).

    Raises:
      ValueError: for wrong shapes of T_target / q_init / q_fixed, bad joint indices or
        non-positive tolerances (checked before tracing). Non-finite or unreachable targets are
        not errors: they give success=False with finite q.
    """
    if not isinstance(chain, DHChain | SerialChain):
        raise ValueError(f"chain must be a DHChain or a SerialChain, got {type(chain)}")
    n = chain.n_joints
    T_target = jnp.asarray(T_target)
    dtype = jnp.result_type(
        T_target.dtype if jnp.issubdtype(T_target.dtype, jnp.floating) else chain.dtype, chain.dtype
    )
    T_target = T_target.astype(dtype)
    if (
        position_only
        and T_target.ndim >= 1
        and T_target.shape[-1] == 3
        and (T_target.ndim < 2 or T_target.shape[-2:] != (4, 4))
    ):
        T_target = se3.make_transform(p=T_target)
    if T_target.ndim < 2 or T_target.shape[-2:] != (4, 4):
        raise ValueError(
            f"T_target must have shape (..., 4, 4) (or (..., 3) with position_only=True), "
            f"got {T_target.shape}"
        )
    batch = T_target.shape[:-2]
    if q_init is not None:
        q_init = _check_broadcast(check_q(chain, q_init, "q_init").astype(dtype), batch, "q_init")
    if orientation_axis is not None and orientation_axis not in (0, 1, 2):
        raise ValueError(f"orientation_axis must be None, 0, 1 or 2, got {orientation_axis!r}")
    if n > len(_KRONECKER):
        raise ValueError(f"chain: ik supports up to {len(_KRONECKER)} joints, got {n}")
    fixed = tuple(int(i) for i in fixed_joints)
    for i in fixed:
        if not 0 <= i < n:
            raise ValueError(f"fixed_joints must hold indices in [0, {n}), got {fixed}")
    if len(set(fixed)) == n:
        raise ValueError(f"fixed_joints fixes all {n} joints: nothing left to solve for")
    if q_fixed is None:
        q_fixed = jnp.zeros((n,), dtype)
    else:
        q_fixed = check_q(chain, q_fixed, "q_fixed").astype(dtype)
        q_fixed = _check_broadcast(q_fixed, batch, "q_fixed")
    if num_seeds is None:
        num_seeds = 16 if n > 6 else 8
    if q_rest is None:
        q_rest_arr = jnp.zeros((n,), dtype)
    else:
        q_rest_arr = check_q(chain, q_rest, "q_rest").astype(dtype)
        q_rest_arr = _check_broadcast(q_rest_arr, batch, "q_rest")
        if not isinstance(q_rest_arr, jax.core.Tracer) and not bool(
            jnp.all(jnp.isfinite(q_rest_arr))
        ):
            raise ValueError("q_rest must be finite")
    if not 0.0 < float(posture_weight) <= 1.0:
        raise ValueError(f"posture_weight must be in (0, 1], got {posture_weight!r}")
    if int(num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {num_seeds}")
    if isinstance(max_iters, jax.core.Tracer):  # a traced bound (e.g. under jit): unchecked
        iters = jnp.asarray(max_iters, jnp.int32)
    elif int(max_iters) < 0:
        raise ValueError(f"max_iters must be >= 0, got {max_iters}")
    else:
        iters = jnp.asarray(int(max_iters), jnp.int32)
    opts = _Options(
        num_seeds=int(num_seeds),
        position_only=bool(position_only),
        axis=-1 if orientation_axis is None else int(orientation_axis),
        free=tuple(i not in fixed for i in range(n)),
        posture=q_rest is not None,
    )
    scalars = [
        jnp.asarray(_check_positive(v, name), dtype)
        for v, name in (
            (pos_tol, "pos_tol"),
            (rot_tol, "rot_tol"),
            (rot_weight, "rot_weight"),
            (lambda_min, "lambda_min"),
            (max_step, "max_step"),
            (posture_weight, "posture_weight"),
        )
    ]
    # The kernel sees one flat batch and always a guess (NaN where none was given: ignored),
    # so that every batch shape of B targets, with or without q_init, shares one compiled kernel.
    B = math.prod(batch)

    def flat(x):
        if x.shape == (n,):
            return x
        return jnp.broadcast_to(x, batch + (n,)).reshape(B, n)

    if q_init is None:  # with a rest configuration, seed 0 starts there
        q_init = q_rest_arr if q_rest is not None else jnp.full((n,), jnp.nan, dtype)
    res = _ik_kernel(
        chain,
        T_target.reshape((B, 4, 4)),
        jnp.broadcast_to(q_init, batch + (n,)).reshape(B, n),
        flat(q_fixed),
        flat(q_rest_arr),
        key,
        tuple(scalars),
        iters,
        opts=opts,
    )
    return jax.tree.map(lambda x: x.reshape(batch + x.shape[1:]), res)
