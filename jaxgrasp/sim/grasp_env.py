"""The grasp-trial scene as a brax environment (``brax.envs.Env`` on the MJX pipeline), so that
brax's wrappers and agents (PPO, SAC, ...) run on it unchanged.

Registered as ``"jaxgrasp_grasp"``: ``brax.envs.get_environment("jaxgrasp_grasp", shape=...,
size=...)`` after ``import jaxgrasp.sim.grasp_env``.

Action (5,) in [-1, 1]: the gripper's position targets x, y (within +-``reach`` m of the object's
start), height z (0 .. 0.2 m above the table), yaw (+-pi/2) and the finger closure (-1 open ..
1 squeeze). Observation (16,): the gripper's 6 joint positions, the object's position, the
object relative to the pads' centre, the object's lift, and the 3 in-plane rotation terms
(cos 2 yaw, sin 2 yaw of the object, and its up-axis tilt). Reward: closeness of the pads'
centre to the object (exp of minus the distance over 5 cm) + 10 x its lift (clipped at 0.1 m) +
a bonus of 1 while lifted more than 5 cm. Episodes are truncated by brax's EpisodeWrapper.
"""

from __future__ import annotations

import brax.envs
import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf as brax_mjcf

from jaxgrasp.sim import grasp_trials as G


def _brax_jax_compat() -> None:
    """brax 0.14's training loops call ``jax.device_put_replicated``, which JAX >= 0.10 removed
    (it now raises). Restore it as a stack along a new leading device axis, the layout pmap
    expects (one copy per local device)."""
    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:

        def device_put_replicated(x, devices):
            n = len(devices)
            return jax.tree.map(lambda a: jnp.broadcast_to(a, (n,) + jnp.shape(a)), x)

        jax.device_put_replicated = device_put_replicated


_brax_jax_compat()


class GraspEnv(PipelineEnv):
    """One object (``shape``, ``size``) and the free-floating gripper of ``grasp_trials``."""

    def __init__(
        self,
        shape: str = "box",
        size: tuple = (0.04, 0.025, 0.03),
        reach: float = 0.1,
        n_frames: int = 10,
        **kwargs,
    ):
        self.obj = G.TrialObject(shape, tuple(size))
        self.gripper = G.Gripper()
        self.mj_model = mujoco.MjModel.from_xml_string(G.trial_mjcf(self.obj, gripper=self.gripper))
        sys = brax_mjcf.load_model(self.mj_model)
        self.reach = float(reach)
        self._f_max = 0.5 * self.gripper.max_opening + 0.02
        kwargs.setdefault("backend", "mjx")
        super().__init__(sys=sys, n_frames=n_frames, **kwargs)

    @property
    def action_size(self) -> int:
        return 5  # x, y, z, yaw targets and one closure for both fingers

    def _pads_centre(self, q):
        # gripper body origin is at (gx, gy, 0.3 + gz); the pads are centred on it
        return jnp.stack([q[0], q[1], 0.3 + q[2]])

    def _obs(self, q):
        obj = q[6:9]
        quat = q[9:13]
        yaw = 2 * jnp.arctan2(quat[3], quat[0])
        tilt = 1 - 2 * (quat[1] ** 2 + quat[2] ** 2)  # z component of the object's up axis
        return jnp.concatenate(
            [
                q[:6],
                obj,
                obj - self._pads_centre(q),
                jnp.array([obj[2] - self.obj.half_height]),
                jnp.array([jnp.cos(2 * yaw), jnp.sin(2 * yaw), tilt]),
            ]
        )

    def reset(self, rng: jax.Array) -> State:
        k1, k2 = jax.random.split(rng)
        xy = jax.random.uniform(k1, (2,), minval=-0.05, maxval=0.05)
        yaw = jax.random.uniform(k2, (), minval=-jnp.pi, maxval=jnp.pi)
        q = jnp.zeros(self.sys.nq)
        q = q.at[2].set(0.1 + self.obj.half_height - 0.3)  # 10 cm above the object's middle
        q = q.at[6:9].set(jnp.concatenate([xy, jnp.array([self.obj.half_height + 1e-4])]))
        q = q.at[9:13].set(jnp.stack([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        pipeline_state = self.pipeline_init(q, jnp.zeros(self.sys.nv))
        obs = self._obs(pipeline_state.q)
        zero = jnp.zeros(())
        metrics = {"lift": zero, "reach_distance": zero}
        return State(pipeline_state, obs, zero, zero, metrics)

    def step(self, state: State, action: jax.Array) -> State:
        a = jnp.clip(action, -1.0, 1.0)
        ctrl = jnp.stack(
            [
                self.reach * a[0],
                self.reach * a[1],
                0.1 * (a[2] + 1.0) - 0.3 + 0.002,
                0.5 * jnp.pi * a[3],
                0.5 * (a[4] + 1.0) * self._f_max,
                0.5 * (a[4] + 1.0) * self._f_max,
            ]
        )
        pipeline_state = self.pipeline_step(state.pipeline_state, ctrl)
        q = pipeline_state.q
        obs = self._obs(q)
        dist = jnp.linalg.norm(q[6:9] - self._pads_centre(q))
        lift = q[8] - self.obj.half_height
        reward = jnp.exp(-dist / 0.05) + 10 * jnp.clip(lift, 0.0, 0.1) + (lift > 0.05)
        bad = ~jnp.all(jnp.isfinite(q))
        state.metrics.update(lift=lift, reach_distance=dist)
        return state.replace(
            pipeline_state=pipeline_state,
            obs=jnp.where(bad, 0.0, obs),
            reward=jnp.where(bad, 0.0, reward),
            done=jnp.where(bad, 1.0, 0.0),
        )


brax.envs.register_environment("jaxgrasp_grasp", GraspEnv)
