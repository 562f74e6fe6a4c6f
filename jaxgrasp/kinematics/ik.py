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
last; clipping keeps q inside the limits at every step. A target stops iterating once any of its
seeds is within tolerance (the vmapped while loop runs until every target has stopped or
``max_iters``), and the best seed is returned.

The 6x6 (n x n) normal equations are solved by an unrolled Cholesky factorisation written as
elementwise arithmetic, so that one LM iteration of the whole batch fuses into a few GPU kernels
instead of calling a batched LAPACK routine.

Fixed joints (paper D fixes q4 = 0 and sets q6 from the object): their Jacobian columns are zeroed,
so dq is exactly 0 for them and they keep the value from ``q_fixed``. Position-only targets zero
the rotation rows of W.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.kinematics import se3
from jaxgrasp.kinematics.chain import DHChain, check_q
from jaxgrasp.kinematics.fk import _fk_and_jacobian_single, _fk_single


@struct.dataclass
class IKResult:
    """Result of ``jg.ik`` for a batch of targets (leading axes ``...`` of T_target).

    Attributes:
      q: (..., n) best joint angles found [rad], always finite and inside the limits.
      pos_err: (...,) TCP position error at q [m].
      rot_err: (...,) geodesic rotation error at q [rad] (0 weight in success if position_only).
      success: (...,) pos_err <= pos_tol, rot_err <= rot_tol (unless position_only), q inside the
        limits and the target finite.
      iterations: (...,) LM iterations spent on the target.
    """

    q: Float[Array, "*batch n"]
    pos_err: Float[Array, "*batch"]
    rot_err: Float[Array, "*batch"]
    success: Bool[Array, "*batch"]
    iterations: Int[Array, "*batch"]


def _spd_solve(A: Float[Array, "n n"], b: Float[Array, n]) -> Float[Array, n]:
    """Solve A x = b for symmetric positive definite A by an unrolled Cholesky factorisation.

    n is static and small (6-7): unrolling turns the solve into O(n^3 / 6) scalar multiply-adds that
    XLA fuses with the rest of the iteration. Pivots are floored so that a singular A (only
    possible if the damping underflows) gives a finite, if poor, step instead of NaN.
    """
    n = A.shape[-1]
    tiny = jnp.asarray(1e-30 if A.dtype == jnp.float64 else 1e-20, A.dtype)
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), jnp.zeros((), A.dtype))
        L[j][j] = jnp.sqrt(jnp.maximum(s, tiny))
        for i in range(j + 1, n):
            s_ij = A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), jnp.zeros((), A.dtype))
            L[i][j] = s_ij / L[j][j]
    y = []
    for i in range(n):
        y.append((b[i] - sum((L[i][k] * y[k] for k in range(i)), jnp.zeros((), A.dtype))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        acc = sum((L[k][i] * x[k] for k in range(i + 1, n)), jnp.zeros((), A.dtype))
        x[i] = (y[i] - acc) / L[i][i]
    return jnp.stack(x)


class _Options(struct.PyTreeNode):
    """Static solver settings (hashable; part of the jit cache key)."""

    num_seeds: int = struct.field(pytree_node=False)
    max_iters: int = struct.field(pytree_node=False)
    position_only: bool = struct.field(pytree_node=False)
    free: tuple[bool, ...] = struct.field(pytree_node=False)


def _solve_one(
    chain: DHChain,
    T_target,
    key,
    q_fixed,
    pos_tol,
    rot_tol,
    rot_weight,
    lambda_min,
    max_step,
    opts: _Options,
    q_init=None,
):
    """LM from ``num_seeds`` parallel seeds towards one target (4, 4), restarting stalled seeds.

    Returns the best configuration seen (a converged one if any), its errors, success and the
    number of iterations.
    """
    dtype = T_target.dtype
    n, S = chain.n_joints, opts.num_seeds
    free = jnp.asarray(opts.free)
    target_ok = jnp.all(jnp.isfinite(T_target))
    # A non-finite target is replaced by a harmless one so that the iterates stay finite; it can
    # never count as a success.
    T_t = jnp.where(target_ok, T_target, jnp.eye(4, dtype=dtype))
    w_rot = jnp.zeros((), dtype) if opts.position_only else rot_weight
    W = jnp.stack([jnp.ones((), dtype)] * 3 + [w_rot] * 3)
    lo, hi = chain.lower, chain.upper

    def random_seeds(k):
        q = lo + jax.random.uniform(k, (S, n), dtype=dtype) * (hi - lo)
        return jnp.where(free, q, jnp.clip(q_fixed, lo, hi))

    def weighted_error(q):  # (n,) -> (6,)
        return se3.pose_error_vector(T_t, _fk_single(chain, q)) * W

    def converged(e_w):  # tolerances apply to the unweighted position / rotation parts
        ok = se3.safe_norm(e_w[:3]) <= pos_tol
        if not opts.position_only:
            ok &= se3.safe_norm(e_w[3:]) <= rot_tol * w_rot
        return ok

    def lm_step(q, mu):
        T, J = _fk_and_jacobian_single(chain, q)
        e_w = se3.pose_error_vector(T_t, T) * W
        cost = jnp.sum(e_w * e_w)
        J_w = J * W[:, None] * free[None, :]
        lam = mu * cost + lambda_min
        A = J_w.T @ J_w + lam * jnp.eye(n, dtype=dtype)
        dq = _spd_solve(A, J_w.T @ e_w)
        # Cap the step: the linearisation is not trusted over more than max_step rad per joint.
        dq = dq * jnp.minimum(1.0, max_step / (jnp.max(jnp.abs(dq)) + 1e-12))
        dq = jnp.where(jnp.isfinite(dq), dq, 0.0)
        q_new = jnp.clip(q + dq, lo, hi)
        e_new = weighted_error(q_new)
        cost_new = jnp.sum(e_new * e_new)
        better = cost_new < cost
        progress = cost_new < _PROGRESS * cost
        return (
            jnp.where(better, q_new, q),
            jnp.where(better, mu * 0.5, mu * 4.0),
            jnp.where(better, cost_new, cost),
            jnp.where(better, converged(e_new), converged(e_w)),
            progress,
        )

    def rank(cost, ok):  # converged first, then by cost
        return jnp.where(ok, cost, cost + 1e6)

    def keep_best(best, q, cost, ok):
        i = jnp.argmin(rank(cost, ok))
        take = rank(cost[i], ok[i]) < rank(best[1], best[2])
        return (
            jnp.where(take, q[i], best[0]),
            jnp.where(take, cost[i], best[1]),
            jnp.where(take, ok[i], best[2]),
        )

    k_seed, k_restart = jax.random.split(key)
    q0 = random_seeds(k_seed)
    if q_init is not None:
        q0 = q0.at[0].set(jnp.where(free, q_init, q_fixed))
    q0 = jnp.clip(q0, lo, hi)
    e0 = jax.vmap(weighted_error)(q0)
    inf = jnp.asarray(jnp.inf, dtype)
    best0 = keep_best(
        (q0[0], inf, jnp.zeros((), bool)), q0, jnp.sum(e0 * e0, -1), jax.vmap(converged)(e0)
    )
    zeros_s = jnp.zeros((S,), jnp.int32)

    def cond(state):
        it, _, _, _, best = state
        return (it < opts.max_iters) & ~best[2]

    def body(state):
        it, q, mu, stall, best = state
        q, mu, cost, ok, progress = jax.vmap(lm_step)(q, mu)
        best = keep_best(best, q, cost, ok)
        # A seed that has not cut its error by 10% for `_STALL` iterations sits in a local minimum
        # (often pinned at a joint limit): restart it from a fresh random configuration.
        stall = jnp.where(progress, 0, stall + 1)
        restart = stall >= _STALL
        fresh = random_seeds(jax.random.fold_in(k_restart, it))
        q = jnp.where(restart[:, None], fresh, q)
        mu = jnp.where(restart, 1.0, mu)
        stall = jnp.where(restart, 0, stall)
        return it + 1, q, mu, stall, best

    state0 = (jnp.zeros((), jnp.int32), q0, jnp.ones((S,), dtype), zeros_s, best0)
    it, _, _, _, (q_best, _, _) = jax.lax.while_loop(cond, body, state0)
    pos_err, rot_err = se3.pose_error(T_t, _fk_single(chain, q_best))
    in_limits = jnp.all((q_best >= lo) & (q_best <= hi))
    success = (pos_err <= pos_tol) & in_limits & target_ok
    if not opts.position_only:
        success &= rot_err <= rot_tol
    return q_best, pos_err, rot_err, success, it


_PROGRESS = 0.9  # an iteration "progresses" if it cuts the squared error by 10% or more
_STALL = 6  # iterations without progress before a seed is restarted


@partial(jax.jit, static_argnames=("opts",))
def _ik_kernel(
    chain,
    T_target,
    q_init,
    q_fixed,
    key,
    pos_tol,
    rot_tol,
    rot_weight,
    lambda_min,
    max_step,
    opts: _Options,
):
    batch = T_target.shape[:-2]
    n = chain.n_joints
    T_flat = T_target.reshape((-1, 4, 4))
    B = T_flat.shape[0]
    keys = jax.random.split(key, B)
    q_fixed_flat = jnp.broadcast_to(q_fixed, batch + (n,)).reshape(B, n)
    solve = partial(
        _solve_one,
        chain,
        pos_tol=pos_tol,
        rot_tol=rot_tol,
        rot_weight=rot_weight,
        lambda_min=lambda_min,
        max_step=max_step,
        opts=opts,
    )
    if q_init is None:
        out = jax.vmap(solve)(T_flat, keys, q_fixed_flat)
    else:
        q_init_flat = jnp.broadcast_to(q_init, batch + (n,)).reshape(B, n)
        out = jax.vmap(lambda T, k, qf, qi: solve(T, k, qf, q_init=qi))(
            T_flat, keys, q_fixed_flat, q_init_flat
        )
    q, pos_err, rot_err, success, it = out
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
    num_seeds: int = 8,
    max_iters: int = 100,
    pos_tol: float = 1e-4,
    rot_tol: float = 1e-3,
    position_only: bool = False,
    fixed_joints: Sequence[int] = (),
    q_fixed: Float[Array, "*batch n"] | None = None,
    rot_weight: float = 0.2,
    lambda_min: float = 1e-6,
    max_step: float = 0.5,
) -> IKResult:
    """Solve T_base_tcp(q) = T_target for a batch of targets.

    Args:
      chain: the robot (``jg.robots.load`` / ``jg.dh_chain``).
      T_target: (..., 4, 4) target TCP poses in the base frame [m]; with ``position_only`` also
        (..., 3) positions.
      key: a ``jax.random`` key; the result is deterministic for a given key.
      q_init: optional (..., n) initial guess, used as the first seed (others stay random).
      num_seeds: starting configurations per target, run in parallel.
      max_iters: LM iterations at most.
      pos_tol, rot_tol: success tolerances [m], [rad] (defaults 0.1 mm, 0.001 rad).
      position_only: ignore the orientation of the target.
      fixed_joints: indices (0-based) of joints held at their ``q_fixed`` values.
      q_fixed: (..., n) or (n,) values of the fixed joints (other entries ignored); default 0.
      rot_weight: weight of the rotation error against the position error [m/rad].
      lambda_min: damping floor (keeps steps finite at singular configurations).
      max_step: largest joint change per iteration [rad].

    Returns:
      IKResult with q (..., n), pos_err, rot_err, success, iterations (...).

    Raises:
      ValueError: for wrong shapes of T_target / q_init / q_fixed, bad joint indices or
        non-positive tolerances (checked before tracing). Non-finite or unreachable targets are
        not errors: they give success=False with finite q.
    """
    if not isinstance(chain, DHChain):
        raise ValueError(f"chain must be a DHChain, got {type(chain)}")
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
    fixed = tuple(int(i) for i in fixed_joints)
    for i in fixed:
        if not 0 <= i < n:
            raise ValueError(f"fixed_joints must hold indices in [0, {n}), got {fixed}")
    if q_fixed is None:
        q_fixed = jnp.zeros((n,), dtype)
    else:
        q_fixed = check_q(chain, q_fixed, "q_fixed").astype(dtype)
        q_fixed = _check_broadcast(q_fixed, batch, "q_fixed")
    if int(num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {num_seeds}")
    if int(max_iters) < 0:
        raise ValueError(f"max_iters must be >= 0, got {max_iters}")
    opts = _Options(
        num_seeds=int(num_seeds),
        max_iters=int(max_iters),
        position_only=bool(position_only),
        free=tuple(i not in fixed for i in range(n)),
    )
    scalars = [
        jnp.asarray(_check_positive(v, name), dtype)
        for v, name in (
            (pos_tol, "pos_tol"),
            (rot_tol, "rot_tol"),
            (rot_weight, "rot_weight"),
            (lambda_min, "lambda_min"),
            (max_step, "max_step"),
        )
    ]
    return _ik_kernel(chain, T_target, q_init, q_fixed, key, *scalars, opts=opts)
