"""SE(3) / SO(3) helpers: rotation error, quaternions (wxyz), axis-angle, pose errors.

Every function here works on one transform or a batch (leading ``...`` axes) and is finite and
differentiable everywhere, including at zero error and at 180-degree rotations: square roots and
divisions that are singular at a point use the "double where" pattern (jaxlie ``_so3.py``) so that
neither the value nor the gradient becomes NaN there.

Conventions: homogeneous transforms ``T_a_b`` (..., 4, 4) map coordinates in frame ``b`` to frame
``a``; rotations ``R_a_b`` (..., 3, 3); quaternions are ``wxyz``; angles in radians, lengths in
metres.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


def safe_norm(v: Float[Array, "... k"], axis: int = -1) -> Float[Array, ...]:
    """Euclidean norm whose gradient is 0 (not NaN) at v = 0."""
    sq = jnp.sum(v * v, axis=axis)
    is_zero = sq <= 0.0
    safe_sq = jnp.where(is_zero, 1.0, sq)
    return jnp.where(is_zero, 0.0, jnp.sqrt(safe_sq))


def rotmat_to_quat(R: Float[Array, "... 3 3"]) -> Float[Array, "... 4"]:
    """Rotation matrix -> unit quaternion wxyz with w >= 0 (Shepperd's method, branch-free).

    All four candidate formulas are evaluated and the numerically largest pivot is selected, so the
    result is accurate for every rotation, 180 degrees included.
    """
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    # 4 w^2, 4 x^2, 4 y^2, 4 z^2 (each minus 1 rearranged): the largest is the stable pivot.
    pivots = jnp.stack(
        [1.0 + tr, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], axis=-1
    )
    cand = jnp.stack(
        [
            jnp.stack([pivots[..., 0], m21 - m12, m02 - m20, m10 - m01], axis=-1),
            jnp.stack([m21 - m12, pivots[..., 1], m01 + m10, m02 + m20], axis=-1),
            jnp.stack([m02 - m20, m01 + m10, pivots[..., 2], m12 + m21], axis=-1),
            jnp.stack([m10 - m01, m02 + m20, m12 + m21, pivots[..., 3]], axis=-1),
        ],
        axis=-2,
    )  # (..., 4 candidates, 4 components), each proportional to q with scale 2 sqrt(pivot)
    # One-hot select (not a gather): fuses into elementwise code and keeps gradients simple.
    pick = jax.nn.one_hot(jnp.argmax(pivots, axis=-1), 4, dtype=R.dtype)
    q = jnp.sum(pick[..., :, None] * cand, axis=-2)
    q = q / safe_norm(q)[..., None]
    # Canonical hemisphere: w >= 0, so the log map below returns angles in [0, pi].
    return jnp.where(q[..., :1] < 0.0, -q, q)


def quat_to_rotmat(q_wxyz: Float[Array, "... 4"]) -> Float[Array, "... 3 3"]:
    """Unit quaternion wxyz -> rotation matrix (the quaternion is normalised first)."""
    q = q_wxyz / safe_norm(q_wxyz)[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def so3_log(R: Float[Array, "... 3 3"]) -> Float[Array, "... 3"]:
    """Axis-angle vector (rotation vector, |v| = angle in [0, pi]) of a rotation matrix."""
    q = rotmat_to_quat(R)
    w, xyz = q[..., 0], q[..., 1:]
    s = safe_norm(xyz)
    angle = 2.0 * jnp.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0 (w -> 1): double where keeps value and gradient finite.
    small = s < 1e-6
    safe_s = jnp.where(small, 1.0, s)
    scale = jnp.where(small, 2.0 / jnp.where(small, w, 1.0), angle / safe_s)
    return xyz * scale[..., None]


def so3_exp(omega: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Rotation matrix of a rotation vector (Rodrigues), finite and differentiable at 0."""
    theta_sq = jnp.sum(omega * omega, axis=-1)
    small = theta_sq < 1e-8
    safe_sq = jnp.where(small, 1.0, theta_sq)
    theta = jnp.sqrt(safe_sq)
    a = jnp.where(small, 1.0 - theta_sq / 6.0, jnp.sin(theta) / theta)
    b = jnp.where(small, 0.5 - theta_sq / 24.0, (1.0 - jnp.cos(theta)) / safe_sq)
    K = skew(omega)
    eye = jnp.eye(3, dtype=omega.dtype)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def skew(v: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Cross-product matrix: skew(a) @ b == cross(a, b)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = jnp.zeros_like(x)
    return jnp.stack(
        [jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2
    )


def rotation_angle(
    R_a_b: Float[Array, "... 3 3"], R_a_c: Float[Array, "... 3 3"]
) -> Float[Array, ...]:
    """Geodesic angle [rad] between two rotations, in [0, pi].

    Uses atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2) of the relative rotation, which is accurate at
    both 0 and pi (arccos of the trace is not: its derivative is infinite at 0).
    """
    R = jnp.swapaxes(R_a_b, -1, -2) @ R_a_c
    vee = jnp.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )
    sin_part = 0.5 * safe_norm(vee)
    cos_part = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    return jnp.arctan2(sin_part, cos_part)


def position_error(
    T_a_b: Float[Array, "... 4 4"], T_a_c: Float[Array, "... 4 4"]
) -> Float[Array, ...]:
    """Distance [m] between the origins of two poses (gradient finite at zero distance)."""
    return safe_norm(T_a_b[..., :3, 3] - T_a_c[..., :3, 3])


def pose_error(
    T_a_b: Float[Array, "... 4 4"], T_a_c: Float[Array, "... 4 4"]
) -> tuple[Float[Array, ...], Float[Array, ...]]:
    """(position error [m], rotation error [rad]) between two poses."""
    return position_error(T_a_b, T_a_c), rotation_angle(T_a_b[..., :3, :3], T_a_c[..., :3, :3])


def pose_error_vector(
    T_base_target: Float[Array, "... 4 4"], T_base_current: Float[Array, "... 4 4"]
) -> Float[Array, "... 6"]:
    """6-vector [dp; dtheta] in the base frame that moves `current` onto `target`.

    dp = p_target - p_current [m]; dtheta = log(R_target R_current^T) [rad], so that a geometric
    Jacobian J (linear rows first, base frame) satisfies J dq ~ error for small steps.
    """
    dp = T_base_target[..., :3, 3] - T_base_current[..., :3, 3]
    R_err = T_base_target[..., :3, :3] @ jnp.swapaxes(T_base_current[..., :3, :3], -1, -2)
    return jnp.concatenate([dp, so3_log(R_err)], axis=-1)


def make_transform(
    R: Float[Array, "... 3 3"] | None = None, p: Float[Array, "... 3"] | None = None
) -> Float[Array, "... 4 4"]:
    """Homogeneous transform from a rotation and a translation (either may be omitted)."""
    if R is None and p is None:
        return jnp.eye(4)
    if R is None:
        p = jnp.asarray(p)
        R = jnp.broadcast_to(jnp.eye(3, dtype=p.dtype), p.shape[:-1] + (3, 3))
    if p is None:
        R = jnp.asarray(R)
        p = jnp.zeros(R.shape[:-2] + (3,), R.dtype)
    R, p = jnp.asarray(R), jnp.asarray(p)
    top = jnp.concatenate([R, p[..., :, None]], axis=-1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], top.dtype), top.shape[:-2] + (1, 4))
    return jnp.concatenate([top, bottom], axis=-2)


def inverse(T_a_b: Float[Array, "... 4 4"]) -> Float[Array, "... 4 4"]:
    """T_b_a from T_a_b (rigid inverse, no matrix inversion)."""
    R_t = jnp.swapaxes(T_a_b[..., :3, :3], -1, -2)
    p = -(R_t @ T_a_b[..., :3, 3:4])[..., 0]
    return make_transform(R_t, p)
