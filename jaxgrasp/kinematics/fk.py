"""Forward kinematics, link frames and the geometric Jacobian of a DH chain.

The core math is written for one configuration ``q`` (n,) and vmapped at the boundary; public
functions check shapes eagerly and call a private jitted kernel, so any batch shape works and a
user's own ``jit`` inlines them.

Why the frame is carried as four column 3-vectors (x, y, z axes and origin) instead of a 4x4
matrix: each DH factor (Rz, Rx, Tz, Tx) then touches only two columns with a few multiply-adds, and
the whole chain becomes elementwise arithmetic that XLA fuses into one kernel, instead of a
sequence of tiny batched matrix products (``dot`` ops) that run far from the memory-bandwidth
floor on a GPU.

The Jacobian is analytic (from the joint axes and origins gathered on the way), not autodiff of
the pose: column i is sign_i * [z_i x (p_tcp - p_i); z_i] in the base frame, rows 0-2 linear
[m/rad], rows 3-5 angular [rad/rad].
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxgrasp.kinematics.chain import DHChain, check_q


class _Frame(NamedTuple):
    """A rigid transform T_base_frame as its columns: axes x, y, z and origin p, each (3,)."""

    x: Array
    y: Array
    z: Array
    p: Array

    def as_matrix(self) -> Float[Array, "4 4"]:
        top = jnp.stack([self.x, self.y, self.z, self.p], axis=-1)  # (3, 4)
        bottom = jnp.array([[0.0, 0.0, 0.0, 1.0]], dtype=top.dtype)
        return jnp.concatenate([top, bottom], axis=0)

    def compose(self, T: Float[Array, "4 4"]) -> _Frame:
        """self @ T for a general rigid transform T."""
        cols = [self.x * T[0, j] + self.y * T[1, j] + self.z * T[2, j] for j in range(3)]
        p = self.p + self.x * T[0, 3] + self.y * T[1, 3] + self.z * T[2, 3]
        return _Frame(cols[0], cols[1], cols[2], p)


def _identity_frame(dtype) -> _Frame:
    eye = jnp.eye(3, dtype=dtype)
    return _Frame(eye[0], eye[1], eye[2], jnp.zeros(3, dtype))


def _rz(f: _Frame, c, s) -> _Frame:
    return _Frame(c * f.x + s * f.y, c * f.y - s * f.x, f.z, f.p)


def _rx(f: _Frame, c, s) -> _Frame:
    return _Frame(f.x, c * f.y + s * f.z, c * f.z - s * f.y, f.p)


class _Walk(NamedTuple):
    """Everything one pass down the chain produces for one configuration."""

    links: list[_Frame]  # frame after joint i, i = 1..n (links[-1] is the flange)
    axes: list[_Frame]  # frame whose z axis / origin is joint i's rotation axis / a point on it
    tcp: _Frame


def _walk(chain: DHChain, q: Float[Array, n]) -> _Walk:
    theta = chain.sign * q + chain.offset
    c_t, s_t = jnp.cos(theta), jnp.sin(theta)
    c_a, s_a = jnp.cos(chain.alpha), jnp.sin(chain.alpha)
    f = _identity_frame(q.dtype)
    links, axes = [], []
    for i in range(chain.n_joints):  # static unroll over joints (n is a shape), not over a batch
        if chain.convention == "standard":  # A = Rz(theta) Tz(d) Tx(a) Rx(alpha)
            axes.append(f)
            f = _rz(f, c_t[i], s_t[i])
            f = f._replace(p=f.p + chain.d[i] * f.z + chain.a[i] * f.x)
            f = _rx(f, c_a[i], s_a[i])
        else:  # modified (Craig): A = Rx(alpha) Tx(a) Rz(theta) Tz(d)
            f = f._replace(p=f.p + chain.a[i] * f.x)
            f = _rx(f, c_a[i], s_a[i])
            axes.append(f)
            f = _rz(f, c_t[i], s_t[i])
            f = f._replace(p=f.p + chain.d[i] * f.z)
        links.append(f)
    return _Walk(links, axes, f.compose(chain.tool))


def _jacobian_from_walk(chain: DHChain, w: _Walk) -> Float[Array, "6 n"]:
    cols = []
    for i, ax in enumerate(w.axes):
        lin = jnp.cross(ax.z, w.tcp.p - ax.p)
        cols.append(chain.sign[i] * jnp.concatenate([lin, ax.z]))
    return jnp.stack(cols, axis=-1)


def _fk_single(chain: DHChain, q):
    return _walk(chain, q).tcp.as_matrix()


def _link_frames_single(chain: DHChain, q):
    w = _walk(chain, q)
    base = _identity_frame(q.dtype).as_matrix()
    return jnp.stack([base] + [f.as_matrix() for f in w.links], axis=0)


def _jacobian_single(chain: DHChain, q):
    return _jacobian_from_walk(chain, _walk(chain, q))


def _fk_and_jacobian_single(chain: DHChain, q):
    w = _walk(chain, q)
    return w.tcp.as_matrix(), _jacobian_from_walk(chain, w)


def batched(single):
    """vmap a one-configuration kernel over any leading batch shape of q (..., n)."""

    def run(chain: DHChain, q):
        batch = q.shape[:-1]
        out = jax.vmap(single, in_axes=(None, 0))(chain, q.reshape((-1, q.shape[-1])))
        return jax.tree.map(lambda x: x.reshape(batch + x.shape[1:]), out)

    return run


_fk_kernel = jax.jit(batched(_fk_single))
_link_frames_kernel = jax.jit(batched(_link_frames_single))
_jacobian_kernel = jax.jit(batched(_jacobian_single))
_fk_and_jacobian_kernel = jax.jit(batched(_fk_and_jacobian_single))


def fk(chain: DHChain, q: Float[Array, "*batch n"]) -> Float[Array, "*batch 4 4"]:
    """Pose of the TCP in the base frame, T_base_tcp.

    Args:
      chain: a DHChain (``jg.dh_chain`` or ``jg.robots.load``).
      q: joint angles [rad], shape (..., n), any batch shape.

    Returns:
      (..., 4, 4) homogeneous transforms [m]. Use ``chain.flange()`` for the flange pose.

    Raises:
      ValueError: if q's last axis is not n (checked before tracing).
    """
    return _fk_kernel(chain, check_q(chain, q))


def link_frames(chain: DHChain, q: Float[Array, "*batch n"]) -> Float[Array, "*batch n1 4 4"]:
    """All DH frames: (..., n + 1, 4, 4); index 0 is the base, index i the frame after joint i
    (index n is the flange; the TCP is ``fk``)."""
    return _link_frames_kernel(chain, check_q(chain, q))


def jacobian(chain: DHChain, q: Float[Array, "*batch n"]) -> Float[Array, "*batch 6 n"]:
    """Geometric Jacobian of the TCP, (..., 6, n), base frame; rows 0-2 linear velocity [m/s per
    rad/s], rows 3-5 angular velocity [rad/s per rad/s]."""
    return _jacobian_kernel(chain, check_q(chain, q))


def fk_and_jacobian(
    chain: DHChain, q: Float[Array, "*batch n"]
) -> tuple[Float[Array, "*batch 4 4"], Float[Array, "*batch 6 n"]]:
    """``(fk(chain, q), jacobian(chain, q))`` from one pass down the chain."""
    return _fk_and_jacobian_kernel(chain, check_q(chain, q))
