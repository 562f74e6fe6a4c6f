"""Batched grasp trials in MJX: a free-floating parallel-jaw gripper and one object per
environment, thousands of environments in one vmapped rollout.

The gripper is position-controlled: slide joints x, y, z and a hinge about z carry a palm; two
fingers slide towards each other (box pads). A trial follows paper D's approach and paper B's
protocol: start 100 mm above the grasp pose with the fingers open, descend, close, lift 10 cm,
shake (a yaw and lateral oscillation), hold; success = the object is above a height and still
between the fingers. Contacts use primitives MJX supports (box pads; box, sphere and convex-mesh
objects: a cylinder or a prism is a convex mesh with a few vertices).

Units: metres, radians, seconds, kilograms.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from jaxgrasp.sim.mjcf import format_numbers as nums

OBJECT_SHAPES = ("box", "cylinder", "sphere", "prism")


@dataclasses.dataclass(frozen=True)
class TrialObject:
    """The object of a trial scene. size: box half extents (x, y, z); cylinder (radius, half
    height); sphere (radius,); prism (circumradius, half height) of a regular ``sides``-gon, or
    of the convex polygon ``vertices`` ((M, 2) in the object frame [m]; an irregular prism, whose
    circumradius is then ignored)."""

    shape: str
    size: tuple
    mass: float = 0.1
    sides: int = 3
    vertices: tuple | None = None

    def __post_init__(self):
        if self.shape not in OBJECT_SHAPES:
            raise ValueError(f"shape must be one of {OBJECT_SHAPES}, got {self.shape!r}")
        want = {"box": 3, "cylinder": 2, "sphere": 1, "prism": 2}[self.shape]
        if len(self.size) != want or min(self.size) <= 0:
            raise ValueError(
                f"size of a {self.shape} must be {want} positive numbers, got {self.size}"
            )
        if self.vertices is not None:
            v = np.asarray(self.vertices, float)
            if self.shape != "prism" or v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
                raise ValueError("vertices must be (M >= 3, 2) points, and only for a prism")
            e = np.roll(v, -1, 0) - v
            nxt = np.roll(e, -1, 0)
            if not np.all(e[:, 0] * nxt[:, 1] - e[:, 1] * nxt[:, 0] > 0):
                raise ValueError("vertices must be a convex polygon in counter-clockwise order")

    @property
    def half_height(self) -> float:
        return float(self.size[0] if self.shape == "sphere" else self.size[-1])

    def footprint(self, n: int = 64) -> np.ndarray:
        """(M, 2) outline of the object seen from above, in its own frame [m] (counter-clockwise):
        what a top camera's silhouette gives the grasp scorer."""
        if self.shape == "box":
            hx, hy = self.size[0], self.size[1]
            s = np.linspace(0, 1, n // 4, endpoint=False)
            edges = [
                np.c_[-hx + 2 * hx * s, -hy + 0 * s],
                np.c_[hx + 0 * s, -hy + 2 * hy * s],
                np.c_[hx - 2 * hx * s, hy + 0 * s],
                np.c_[-hx + 0 * s, hy - 2 * hy * s],
            ]
            return np.concatenate(edges)
        if self.shape in ("cylinder", "sphere"):
            t = np.linspace(0, 2 * np.pi, n, endpoint=False)
            return self.size[0] * np.c_[np.cos(t), np.sin(t)]
        ring = self.polygon()
        m = len(ring)
        per = max(n // m, 4)
        return np.concatenate(
            [np.linspace(ring[k], ring[(k + 1) % m], per, endpoint=False) for k in range(m)]
        )

    def polygon(self) -> np.ndarray:
        """(M, 2) vertices of a prism's cross-section (counter-clockwise) [m]."""
        if self.vertices is not None:
            return np.asarray(self.vertices, float)
        return _ring(self.size[0], self.sides)


def _ring(r: float, sides: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(sides) / sides
    return r * np.c_[np.cos(a), np.sin(a)]


@dataclasses.dataclass(frozen=True)
class Gripper:
    """Parallel-jaw gripper: max opening, pad size (half extents x along the jaw, y thickness,
    z height), finger squeeze gain [N/m], friction of the pads."""

    max_opening: float = 0.10
    pad_half: tuple = (0.012, 0.004, 0.02)
    finger_kp: float = 300.0
    friction: float = 1.0


def object_geom(obj: TrialObject, mesh_name: str = "obj_mesh") -> tuple[str, str]:
    """The MJCF of ``obj``'s shape: (an ``<asset>`` element, empty for a box or a sphere; the
    geom's type / size / mesh attributes). A cylinder is a 12-sided convex mesh (MJX collides
    meshes, not cylinders, with boxes), a prism its polygon extruded; renders that use this
    show the shape the trials collide."""
    if obj.shape in ("box", "sphere"):
        return "", f'type="{obj.shape}" size="{nums(obj.size)}"'
    ring = _ring(obj.size[0], 12) if obj.shape == "cylinder" else obj.polygon()
    sides = len(ring)
    hh = obj.size[1]
    verts = np.concatenate([np.c_[ring, -hh * np.ones(sides)], np.c_[ring, hh * np.ones(sides)]])
    asset = f'<asset><mesh name="{mesh_name}" vertex="{nums(verts.ravel())}"/></asset>'
    return asset, f'type="mesh" mesh="{mesh_name}"'


def trial_mjcf(
    obj: TrialObject, *, gripper: Gripper = Gripper(), friction: float = 0.8, timestep=0.004
) -> str:
    """MJCF of one trial environment (the object starts at the origin, resting on the floor)."""
    g = gripper
    px, py, pz = g.pad_half
    open_y = 0.5 * g.max_opening + py  # pad centre at full opening
    stroke = 0.5 * g.max_opening  # finger travel [m]
    f_max = stroke + 0.02  # finger target beyond the stroke: squeezing
    asset, geom = object_geom(obj)
    return f"""<mujoco model="grasp_trial">
  <option timestep="{timestep!r}" iterations="6" ls_iterations="8" cone="elliptic">
    <flag eulerdamp="disable"/>
  </option>
  {asset}
  <default><geom solref="0.02 1" solimp="0.9 0.95 0.001"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" friction="{friction!r} 0.01 0.001"/>
    <body name="gripper" pos="0 0 0.3" gravcomp="1">
      <joint name="gx" type="slide" axis="1 0 0" damping="50" armature="0.5"/>
      <joint name="gy" type="slide" axis="0 1 0" damping="50" armature="0.5"/>
      <joint name="gz" type="slide" axis="0 0 1" damping="50" armature="0.5"/>
      <joint name="gyaw" type="hinge" axis="0 0 1" damping="5" armature="0.05"/>
      <geom name="palm" type="box" size="{nums([px, open_y + py, 0.008])}" pos="0 0 {pz + 0.008!r}"
            mass="0.3" contype="0" conaffinity="0"/>
      <body name="finger_l" pos="0 {open_y!r} 0" gravcomp="1">
        <joint name="fl" type="slide" axis="0 -1 0" range="0 {stroke!r}"
               damping="5" armature="0.2"/>
        <geom name="pad_l" type="box" size="{nums(g.pad_half)}" mass="0.02"
              friction="{g.friction!r} 0.01 0.001"/>
      </body>
      <body name="finger_r" pos="0 {-open_y!r} 0" gravcomp="1">
        <joint name="fr" type="slide" axis="0 1 0" range="0 {stroke!r}"
               damping="5" armature="0.2"/>
        <geom name="pad_r" type="box" size="{nums(g.pad_half)}" mass="0.02"
              friction="{g.friction!r} 0.01 0.001"/>
      </body>
    </body>
    <body name="object" pos="0 0 {obj.half_height!r}">
      <freejoint name="object_free"/>
      <geom name="object" {geom} mass="{obj.mass!r}" friction="{friction!r} 0.01 0.001"/>
    </body>
  </worldbody>
  <actuator>
    <position name="ax" joint="gx" kp="2000"/>
    <position name="ay" joint="gy" kp="2000"/>
    <position name="az" joint="gz" kp="2000"/>
    <position name="ayaw" joint="gyaw" kp="200"/>
    <position name="afl" joint="fl" kp="{g.finger_kp!r}" ctrlrange="0 {f_max!r}"/>
    <position name="afr" joint="fr" kp="{g.finger_kp!r}" ctrlrange="0 {f_max!r}"/>
  </actuator>
</mujoco>
"""


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Durations of the trial phases [s], heights [m] and the shake."""

    approach_height: float = 0.10  # paper D: reach 100 mm above
    descend: float = 0.4
    close: float = 0.4
    lift: float = 0.5
    lift_height: float = 0.10
    shake: float = 0.6
    shake_amplitude: float = 0.02  # [m] lateral, and 10x that in yaw [rad]
    shake_hz: float = 2.0
    hold: float = 0.4
    success_height: float = 0.05  # object centre must rise at least this much

    @property
    def total(self) -> float:
        return self.descend + self.close + self.lift + self.shake + self.hold


def _targets(t, grasp, obj_half_height, gripper: Gripper, proto: Protocol):
    """Actuator targets (6,) at time t for a grasp (x, y, yaw, opening) [m, m, rad, m]."""
    x, y, yaw, opening = grasp[0], grasp[1], grasp[2], grasp[3]
    px, py, pz = gripper.pad_half
    z_grasp = jnp.maximum(obj_half_height, pz + 0.002) - 0.3  # pads at the mid-height
    z_top = z_grasp + proto.approach_height
    t1 = proto.descend
    t2 = t1 + proto.close
    t3 = t2 + proto.lift
    t4 = t3 + proto.shake
    ramp = lambda a, b: jnp.clip((t - a) / (b - a), 0.0, 1.0)  # noqa: E731
    z = z_top + (z_grasp - z_top) * ramp(0.0, t1) + proto.lift_height * ramp(t2, t3)
    shaking = (t >= t3) & (t < t4)
    wave = jnp.where(shaking, jnp.sin(2 * jnp.pi * proto.shake_hz * (t - t3)), 0.0)
    open_q = jnp.clip(0.5 * (gripper.max_opening - opening) - 0.005, 0.0, None)  # 5 mm clearance
    squeeze_q = 0.5 * gripper.max_opening + 0.02  # beyond contact: the error is the squeeze
    f = open_q + (squeeze_q - open_q) * ramp(t1, t2)
    return jnp.stack(
        [
            x + proto.shake_amplitude * wave,
            y,
            z,
            yaw + 10 * proto.shake_amplitude * wave,
            f,
            f,
        ]
    )


class GraspTrials:
    """Batched trials of one object type.

    Args:
      obj: the object; gripper, protocol: see the dataclasses; friction: object / floor.

    ``run(object_pose, grasp)`` takes (B, 3) object poses (x, y, yaw) and (B, 4) grasps
    (x, y, yaw, opening) in the world frame and returns a dict of (B,) arrays: success, final
    object height, lift [m], and the object's distance from the gripper axis [m].
    """

    def __init__(
        self,
        obj: TrialObject,
        *,
        gripper: Gripper = Gripper(),
        protocol: Protocol = Protocol(),
        friction: float = 0.8,
        timestep: float = 0.004,
    ):
        self.obj, self.gripper, self.protocol = obj, gripper, protocol
        self.mj_model = mujoco.MjModel.from_xml_string(
            trial_mjcf(obj, gripper=gripper, friction=friction, timestep=timestep)
        )
        self.model = mjx.put_model(self.mj_model)
        self.n_steps = int(np.ceil(protocol.total / timestep))
        self._run = jax.jit(self._rollout)

    def _init(self, object_pose, grasp):
        d = mjx.make_data(self.model)
        qpos = d.qpos
        x, y, yaw = object_pose[0], object_pose[1], object_pose[2]
        # gripper joints start at the approach pose, above the object
        t0 = _targets(0.0, grasp, self.obj.half_height, self.gripper, self.protocol)
        qpos = qpos.at[0:4].set(t0[:4]).at[4:6].set(t0[4:6])
        qpos = qpos.at[6:9].set(jnp.stack([x, y, self.obj.half_height + 1e-4]))
        qpos = qpos.at[9:13].set(jnp.stack([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        return d.replace(qpos=qpos, ctrl=t0)

    def _rollout(self, object_pose, grasp):
        dt = self.mj_model.opt.timestep

        def one(pose, g):
            d = self._init(pose, g)

            def step(d, i):
                ctrl = _targets(i * dt, g, self.obj.half_height, self.gripper, self.protocol)
                d = mjx.step(self.model, d.replace(ctrl=ctrl))
                return d, None

            d, _ = jax.lax.scan(step, d, jnp.arange(self.n_steps))
            obj_pos = d.qpos[6:9]
            grip_xy = d.qpos[0:2]
            z0 = self.obj.half_height
            lift = obj_pos[2] - z0
            off_axis = jnp.linalg.norm(obj_pos[:2] - grip_xy)
            ok = (lift > self.protocol.success_height) & (off_axis < 0.5 * self.gripper.max_opening)
            finite = jnp.all(jnp.isfinite(d.qpos))
            return {
                "success": ok & finite,
                "lift_m": jnp.where(finite, lift, jnp.nan),
                "off_axis_m": jnp.where(finite, off_axis, jnp.nan),
                "finite": finite,
            }

        return jax.vmap(one)(object_pose, grasp)

    def film(self, object_pose, grasp, camera, every: int = 10) -> list[np.ndarray]:
        """One trial (``object_pose`` (3,), ``grasp`` (4,) as in ``run``) stepped by MuJoCo's C
        engine with the same targets, ``camera`` (``media.OverviewCamera`` of ``mj_model``)
        rendering every ``every``-th step. Returns the frames."""
        pose, g = np.asarray(object_pose, np.float64), np.asarray(grasp, np.float64)
        if pose.shape != (3,) or g.shape != (4,):
            raise ValueError(
                f"object_pose must be (3,) and grasp (4,), got {pose.shape}, {g.shape}"
            )
        m = self.mj_model
        d = mujoco.MjData(m)
        t0 = np.asarray(_targets(0.0, g, self.obj.half_height, self.gripper, self.protocol))
        d.qpos[0:6] = t0[:6]
        d.qpos[6:9] = [pose[0], pose[1], self.obj.half_height + 1e-4]
        d.qpos[9:13] = [np.cos(pose[2] / 2), 0.0, 0.0, np.sin(pose[2] / 2)]
        d.ctrl[:] = t0
        mujoco.mj_forward(m, d)
        frames = [camera.render(d)]
        for i in range(self.n_steps):
            d.ctrl[:] = np.asarray(
                _targets(i * m.opt.timestep, g, self.obj.half_height, self.gripper, self.protocol)
            )
            mujoco.mj_step(m, d)
            if (i + 1) % every == 0:
                frames.append(camera.render(d))
        return frames

    def run(self, object_pose, grasp) -> dict:
        pose = jnp.asarray(object_pose, jnp.float32)
        g = jnp.asarray(grasp, jnp.float32)
        if pose.ndim != 2 or pose.shape[1] != 3:
            raise ValueError(f"object_pose must be (B, 3) (x, y, yaw), got {pose.shape}")
        if g.shape != (pose.shape[0], 4):
            raise ValueError(f"grasp must be (B, 4) (x, y, yaw, opening), got {g.shape}")
        return self._run(pose, g)


@jax.jit
def world_grasp(object_pose, center_obj, angle_obj, width):
    """A grasp found on the object's footprint (its own frame) -> world (x, y, yaw, opening):
    the jaws close along the grasp line, i.e. the gripper's y axis is the line's direction."""
    x, y, yaw = object_pose[..., 0], object_pose[..., 1], object_pose[..., 2]
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    cx = x + c * center_obj[..., 0] - s * center_obj[..., 1]
    cy = y + s * center_obj[..., 0] + c * center_obj[..., 1]
    g_yaw = yaw + angle_obj - 0.5 * jnp.pi  # gripper y along the grasp line
    return jnp.stack([cx, cy, g_yaw, width], axis=-1)
