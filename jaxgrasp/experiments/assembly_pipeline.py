"""Paper D's pipeline from a grasp on the table to the e.DO's joints: the self-supervised IK MLP
(joints 1, 2, 3, 5; joint 4 = 0) for every waypoint of a request, optionally refined by
``ik_mlp.refine``, joint 6 from the jaw's turn (``grasp.assembly.joint6_for_jaw``).

A request's waypoints (paper D's sequence): the reaching pose ``REACH_ABOVE_M`` above the grasp,
the grasp, the same pose above it again (the lift), and the handover location. Every waypoint is
a vertical grasp (the TCP's approach axis down). The jaw keeps the grasp's turn until the
handover, where it turns to the arm's radial direction, so that a tool held across the jaw
points away from the plane of joints 2, 3 and 5 (paper D's handover). Units: metres, radians.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg
from jaxgrasp.grasp.assembly import GraspTarget, joint6_for_jaw
from jaxgrasp.learning import ik_mlp
from jaxgrasp.sim.assembly_cell import REACH_ABOVE_M

DOWN = (0.0, 0.0, -1.0)  # the approach axis of a vertical grasp, base frame
WAYPOINTS = ("reach", "grasp", "lift", "handover")


class ArmJoints(NamedTuple):
    """Joints for k targets and how far their TCP is from them (jg.fk).

    Attributes:
      q: (k, 6) joint angles [rad].
      pos_err_m: (k,) distance of the TCP from the target position [m].
      rot_err_rad: (k,) angle between the TCP's approach axis and the target's [rad].
    """

    q: np.ndarray
    pos_err_m: np.ndarray
    rot_err_rad: np.ndarray


def waypoints(grasp: GraspTarget, handover_m) -> tuple[np.ndarray, np.ndarray]:
    """The request's four TCP positions (4, 3) [m] (``WAYPOINTS`` order) and jaw yaws (4,)
    [rad] (NaN: any, joint 6 at 0)."""
    p = np.asarray(grasp.position_m, np.float64)
    h = np.asarray(handover_m, np.float64)
    finite = np.all(np.isfinite(p)) and np.all(np.isfinite(h))
    if p.shape != (3,) or h.shape != (3,) or not finite:
        raise ValueError(f"grasp position and handover_m must be finite (3,) points [m], got "
                         f"{p!r} and {h!r}")  # fmt: skip
    above = p + [0.0, 0.0, REACH_ABOVE_M]
    yaw = grasp.jaw_yaw_rad
    return np.stack([above, p, above, h]), np.array([yaw, yaw, yaw, np.arctan2(h[1], h[0])])


def arm_joints(model: ik_mlp.IKMLP, params, task: ik_mlp.Task, positions_m, jaw_yaw_rad,
               refine_steps: int = 0) -> ArmJoints:  # fmt: skip
    """The e.DO's joints for vertical grasps at ``positions_m`` (k, 3) [m] with the jaw turned
    to ``jaw_yaw_rad`` (k,) [rad]: the MLP's prediction (paper D), refined by ``refine_steps``
    Levenberg-Marquardt steps of ``ik_mlp.refine`` where > 0, then joint 6 set for the jaw
    (which moves neither the TCP's position nor its approach axis)."""
    X = np.asarray(positions_m, np.float64)
    yaw = np.asarray(jaw_yaw_rad, np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or not np.all(np.isfinite(X)):
        raise ValueError(f"positions_m must be finite (k, 3) [m], got shape {X.shape}")
    if yaw.shape != X.shape[:1]:
        raise ValueError(f"jaw_yaw_rad must be ({X.shape[0]},), got {yaw.shape}")
    if tuple(task.predicted) != (0, 1, 2, 4) or task.axes != (2,):
        raise ValueError("task must be paper D's: joints 1, 2, 3, 5 predicted, the z axis given")
    if int(refine_steps) < 0:
        raise ValueError(f"refine_steps must be >= 0, got {refine_steps}")
    dt = task.q_fixed.dtype
    Xj = jnp.asarray(X, dt)
    o = jnp.broadcast_to(jnp.asarray(DOWN, dt), Xj.shape)
    if refine_steps == 0:
        q = ik_mlp.predict_q(model, params, task, Xj, o)
    else:
        q = ik_mlp.refine(model, params, task, Xj, o, steps=int(refine_steps)).q
    q = q.at[:, 5].set(joint6_for_jaw(task.chain, q, jnp.asarray(yaw, dt)))
    T = jg.fk(task.chain, q)
    pos_err = jnp.linalg.norm(T[:, :3, 3] - Xj, axis=-1)
    z = T[:, :3, 2]
    rot_err = jnp.arctan2(jnp.linalg.norm(jnp.cross(z, o), axis=-1), jnp.sum(z * o, axis=-1))
    return ArmJoints(np.asarray(q, np.float64), np.asarray(pos_err, np.float64),
                     np.asarray(rot_err, np.float64))  # fmt: skip
