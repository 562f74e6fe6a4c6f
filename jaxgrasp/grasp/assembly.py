"""Paper D's grasp of a detected part or tool: where the gripper goes and how its jaw turns, from
the detector's boxes mapped onto the table, and the e.DO's joint 6 from that turn.

Paper D: "The center of the handle bounding box determines the end-effector position, while
the direction perpendicular to the line connecting the centers of the handle and the shank
bounding boxes determines the orientation" (the jaw closes across the handle); the arm grasps
vertically, joint 4 = 0, and "joint 6 ... is constrained by the orientation information from
the object detection and the rotating angle of joint 1". For the round parts (bearing cap,
sheave) the box's centre with any jaw angle; a ring (the belt) is taken by its rim.

Angles: a jaw yaw is the direction [rad] of the fingers' closing axis (the TCP's y axis) in the
table plane, measured from the base's x axis; a parallel jaw is the same turned by pi, so jaw
yaws are kept in [-pi/2, pi/2). Units: metres, radians; base frame (z up, the table at z = 0).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

import jaxgrasp as jg
from jaxgrasp.kinematics.chain import DHChain


class GraspTarget(NamedTuple):
    """Where the TCP (the pads' centre) goes to grasp, in the base frame.

    Attributes:
      position_m: (3,) the TCP's position at the grasp [m].
      jaw_yaw_rad: the fingers' closing direction [rad, in [-pi/2, pi/2)]; NaN: any (a round
        part: the caller picks the one nearest the arm's current joint 6).
    """

    position_m: np.ndarray
    jaw_yaw_rad: float


def half_turn(angle):
    """An angle [rad] reduced to [-pi/2, pi/2) (a parallel jaw's symmetry)."""
    return (np.asarray(angle, np.float64) + np.pi / 2) % np.pi - np.pi / 2


def _z(z_m) -> float:
    if not np.isfinite(z_m):
        raise ValueError(f"z_m must be a finite height [m], got {z_m!r}")
    return float(z_m)


def _xy(name: str, p) -> np.ndarray:
    p = np.asarray(p, np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite (x, y) [m], got {p!r}")
    return p


def tool_grasp(handle_xy, shank_xy, z_m: float) -> GraspTarget:
    """Paper D's tool grasp: at the handle box's centre ``handle_xy`` (table, [m]) and height
    ``z_m``, the jaw closing along the normal to the line from the handle's to the shank's
    box centre (``shank_xy``)."""
    h, s = _xy("handle_xy", handle_xy), _xy("shank_xy", shank_xy)
    d = s - h
    if np.hypot(*d) < 1e-4:
        raise ValueError("handle_xy and shank_xy must be apart (> 0.1 mm): no tool axis")
    axis = np.arctan2(d[1], d[0])
    return GraspTarget(np.array([*h, _z(z_m)]), float(half_turn(axis + np.pi / 2)))


def centre_grasp(centre_xy, z_m: float) -> GraspTarget:
    """A round part (paper D's bearing cap, sheave): at its box's centre, any jaw yaw."""
    return GraspTarget(np.array([*_xy("centre_xy", centre_xy), _z(z_m)]), float("nan"))


def rim_grasp(centre_xy, ring_radius_m: float, z_m: float, toward_xy=(0.0, 0.0)) -> GraspTarget:
    """A ring lying flat (paper D's belt) has nothing at its centre: take its rim at the point
    nearest ``toward_xy`` (default the robot's base axis), the jaw closing across the rim
    (radially)."""
    c, t = _xy("centre_xy", centre_xy), _xy("toward_xy", toward_xy)
    if not ring_radius_m > 0:
        raise ValueError(f"ring_radius_m must be > 0, got {ring_radius_m}")
    d = t - c
    if np.hypot(*d) < 1e-9:
        raise ValueError("toward_xy must differ from the ring's centre")
    radial = np.arctan2(d[1], d[0])
    p = c + ring_radius_m * np.array([np.cos(radial), np.sin(radial)])
    return GraspTarget(np.array([*p, _z(z_m)]), float(half_turn(radial)))


def jaw_yaw_of(T_base_tcp: Float[Array, "... 4 4"]) -> Float[Array, "..."]:
    """The direction [rad] of the TCP's y axis (the fingers' axis) projected on the table."""
    y = T_base_tcp[..., :3, 1]
    return jnp.arctan2(y[..., 1], y[..., 0])


def joint6_for_jaw(
    chain: DHChain, q: Float[Array, "... 6"], jaw_yaw_rad: Float[Array, "..."]
) -> Float[Array, "..."]:
    """Joint 6 [rad] that turns the jaw to ``jaw_yaw_rad`` (mod pi) with joints 1-5 of ``q``
    (its joint 6 is ignored): of the solutions, the one inside the joint's limits nearest 0.
    Joint 6 turns the TCP about its own z axis (the e.DO's tool is a translation along it), so
    the TCP's position and approach axis do not change. A NaN yaw (any) gives 0."""
    q = jnp.asarray(q)
    if q.shape[-1:] != (chain.n_joints,) or chain.n_joints != 6:
        raise ValueError(f"q must be (..., 6) joints of a 6-joint chain, got {q.shape}")
    q0 = q.at[..., 5].set(0.0)
    T0 = jg.fk(chain, q0)
    # turning joint 6 by d turns the TCP's y axis by d about the TCP's z: seen from above, by
    # +d when z points up, -d when it points down (a vertical grasp)
    sign = jnp.where(T0[..., 2, 2] >= 0, 1.0, -1.0)
    target = jnp.asarray(jaw_yaw_rad, q.dtype)
    d = sign * (target - jaw_yaw_of(T0))
    d = (d + jnp.pi / 2) % jnp.pi - jnp.pi / 2  # the nearest solution to 0, mod pi
    lo, hi = chain.lower[5], chain.upper[5]
    # a joint range of less than a full turn may cut the nearest solution: the next one, pi on
    d = jnp.where(d < lo, d + jnp.pi, jnp.where(d > hi, d - jnp.pi, d))
    return jnp.where(jnp.isnan(target), 0.0, d)
