"""Unrolled scalar linear algebra for vmapped loop bodies (``jg.ik``): nested lists of scalars
instead of small stacked matrices, so that XLA fuses a whole step into a few elementwise kernels
with no batched ``dot`` or LAPACK call."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def spd_solve(A: list[list], b: list) -> list:
    """Solve A x = b, A symmetric positive definite (nested lists of scalars), by an unrolled
    Cholesky factorisation: O(n^3 / 6) scalar multiply-adds that fuse with the rest of the step.
    Pivots are floored so that a (numerically) singular A gives a finite step instead of NaN."""
    n = len(b)
    tiny = 1e-30 if b[0].dtype == jnp.float64 else 1e-20
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j][j] - sum(L[j][k] * L[j][k] for k in range(j))
        L[j][j] = jnp.sqrt(jnp.maximum(s, tiny))
        for i in range(j + 1, n):
            L[i][j] = (A[i][j] - sum(L[i][k] * L[j][k] for k in range(j))) / L[j][j]
    y = []
    for i in range(n):
        y.append((b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return x


def rotation_log(m: list[list]) -> tuple:
    """Rotation vector of a 3x3 rotation given as nested scalars: Shepperd's quaternion with the
    pivot chosen by ``where`` (no argmax, so it fuses), then 2 atan2(|v|, w) v / |v|."""
    tr = m[0][0] + m[1][1] + m[2][2]
    piv = (
        1.0 + tr,
        1.0 + m[0][0] - m[1][1] - m[2][2],
        1.0 - m[0][0] + m[1][1] - m[2][2],
        1.0 - m[0][0] - m[1][1] + m[2][2],
    )
    a, b, c = m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]  # 4w(x, y, z)
    d, e, f = m[0][1] + m[1][0], m[0][2] + m[2][0], m[1][2] + m[2][1]  # 4(xy, xz, yz)
    cand = ((piv[0], a, b, c), (a, piv[1], d, e), (b, d, piv[2], f), (c, e, f, piv[3]))
    use0 = (piv[0] >= piv[1]) & (piv[0] >= piv[2]) & (piv[0] >= piv[3])
    use1 = (piv[1] >= piv[2]) & (piv[1] >= piv[3])
    use2 = piv[2] >= piv[3]
    qv = [
        jnp.where(
            use0, cand[0][k], jnp.where(use1, cand[1][k], jnp.where(use2, cand[2][k], cand[3][k]))
        )
        for k in range(4)
    ]
    # The chosen pivot is >= 1 (the four sum to 4), so the norm is never 0.
    inv = jax.lax.rsqrt(sum(v * v for v in qv))
    sgn = jnp.where(qv[0] < 0.0, -inv, inv)  # hemisphere w >= 0: angle in [0, pi]
    w, x, y, z = (v * sgn for v in qv)
    s_sq = x * x + y * y + z * z
    small = s_sq < 1e-12
    s = jnp.sqrt(jnp.where(small, 1.0, s_sq))
    scale = jnp.where(small, 2.0 / jnp.maximum(w, 0.5), 2.0 * jnp.arctan2(s, w) / s)
    return (x * scale, y * scale, z * scale)
