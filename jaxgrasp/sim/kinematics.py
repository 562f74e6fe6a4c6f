"""Site poses from MuJoCo (CPU, float64) and MJX (batched), for cross-checks and benchmarks."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx


def _site_id(model: mujoco.MjModel, site: str) -> int:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise ValueError(f"site {site!r} is not in the model")
    return sid


def mj_site_poses(model: mujoco.MjModel, qpos: np.ndarray, site: str = "tcp") -> np.ndarray:
    """(B, 4, 4) T_world_site from ``mujoco.mj_kinematics`` for qpos (B, nq)."""
    qpos = np.atleast_2d(np.asarray(qpos, np.float64))
    if qpos.shape[-1] != model.nq:
        raise ValueError(f"qpos must have shape (B, {model.nq}), got {qpos.shape}")
    sid = _site_id(model, site)
    data = mujoco.MjData(model)
    out = np.tile(np.eye(4), (qpos.shape[0], 1, 1))
    for b, q in enumerate(qpos):  # MuJoCo's C API is one configuration per call
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[b, :3, :3] = data.site_xmat[sid].reshape(3, 3)
        out[b, :3, 3] = data.site_xpos[sid]
    return out


def mjx_site_poses(model: mujoco.MjModel, site: str = "tcp"):
    """A jitted function qpos (B, nq) -> (B, 4, 4) T_world_site through ``mjx.kinematics``."""
    sid = _site_id(model, site)
    mx = mjx.put_model(model)
    dx0 = mjx.make_data(mx)

    def one(q):
        dx = mjx.kinematics(mx, dx0.replace(qpos=q))
        top = jnp.concatenate([dx.site_xmat[sid], dx.site_xpos[sid][:, None]], axis=1)
        return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]], top.dtype)], axis=0)

    return jax.jit(jax.vmap(one))
