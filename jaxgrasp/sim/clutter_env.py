"""Paper A's cluttered tray as a brax environment, for the reinforcement-learning baseline
(paper A's Table 1 contrasts action learning with RL): the same scenes as the action-learning
reproduction, the same parallel jaw, on the MJX pipeline so that brax's PPO trains on it.

Registered as ``"jaxgrasp_clutter_grasp"``: ``brax.envs.get_environment("jaxgrasp_clutter_grasp",
scenes=scene_table(...))`` after ``import jaxgrasp.sim.clutter_env``.

What differs from the CPU cell (``jaxgrasp.sim.clutter``), and why:

- MJX (mujoco-mjx 3.17) has no cylinder-box collision: cylinders (the attractor and the bottle)
  collide as CYLINDER_SPOKES boxes through their axis, whose hull is the regular octagonal prism
  of the cylinder's length and cross-section area; the cylinder keeps its mass and inertia and
  collides with nothing. Boxes, not a convex mesh: MJX's box-box test costs ~1/10 of its
  box-mesh one, which dominated the step with 16-sided mesh prisms (docs/rl-baseline.md).
- The task ends at the lift: the arm (a kinematic camera carrier in the CPU cell), its base and
  the bin are left out, and so is the camera: the policy observes the state (privileged, as the
  grasp-trial environment does), not images. Floor and table stop colliding (the objects rest on
  the tray bottom; the four classes not in a scene fall freely far from the tray).
- ``CellPhysics``: timestep 4 ms with 5 physics steps per action (20 ms), pyramidal cones, 6
  solver iterations, 24 candidate pairs per collision group and 128 contacts: MJX's cost grows
  with each; the CPU cell steps at 2 ms with elliptic cones and no caps.
- The finger pads are point contacts (condim 3): the CPU cell's pads have torsional friction
  (condim 4), which needs elliptic cones. It keeps a flat part from spinning out of the jaws in
  the carry; the RL task ends at the lift, before the carry.

Scenes: ``scene_table(seeds)`` drops the objects exactly as the action-learning run does for the
same episode seeds (``ClutterCell.reset`` in MuJoCo on the CPU) and records the settled poses;
``reset`` starts an episode from one of them (``reset_to`` from a given one).

Action (5,) in [-1, 1]: the gripper's position targets x, y (within +-``reach`` m of the target's
start), height of the pads' centre (``Z_RANGE``), yaw (+-pi/2) and the finger closure (-1 open ..
1 squeeze). Observation (38,): the gripper's 6 joint positions; the target's position, its
offset from the pads' centre, its lift, cos 2 yaw, sin 2 yaw and up-axis tilt; its class
(one-hot, 10); its 4 nearest neighbours' positions relative to it (paper A's k = 5 neighbourhood,
12). Reward: closeness of the pads' centre to the target (exp of minus the distance over 5 cm)
+ 10 x the target's lift (clipped at 0.1 m) + 1 while it is lifted more than 5 cm. Success
(``lifted``): the target more than 5 cm above its start. Units: metres, radians, seconds.
"""

from __future__ import annotations

import dataclasses

import brax.envs
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf as brax_mjcf

import jaxgrasp as jg
from jaxgrasp.sim import clutter
from jaxgrasp.sim import grasp_env as _grasp_env  # noqa: F401  (brax/JAX compatibility shim)
from jaxgrasp.sim.grasp_trials import Gripper

N_CLASSES = len(clutter.CLASS_NAMES)
N_NEIGHBOURS = 4  # paper A's kNN, k = 5: the target and 4 neighbours
OBS_SIZE = 6 + 3 + 3 + 1 + 3 + N_CLASSES + 3 * N_NEIGHBOURS
Z_RANGE = (0.015, 0.215)  # height of the pads' centre above the tray bottom [m]
LIFT_SUCCESS_M = 0.05
CYLINDER_SPOKES = 4  # boxes per cylinder: an octagonal prism's hull
CYLINDER_MESH_SIDES = 16  # CellPhysics(cylinders="mesh"): a 16-sided convex mesh prism
CYLINDER_COLLISIONS = ("spokes", "mesh")
WALL_SEGMENTS = 4
MAX_SPEED_M_S = 0.3  # of the gripper's x, y, z targets
MAX_YAW_RATE = 3.0  # rad/s


@dataclasses.dataclass(frozen=True)
class CellPhysics:
    """The MJX cell's solver settings; MJX's cost grows with each of them.

    Attributes:
      timestep: physics step [s].
      n_frames: physics steps per action (an action lasts ``timestep * n_frames`` s).
      iterations, ls_iterations: Newton solver and line-search iterations (at most).
      max_geom_pairs: candidate pairs kept per collision group (the nearest by bounding
        spheres; MJX computes every candidate pair of a group otherwise).
      max_contacts: contacts kept (the deepest; per contact dimension, all condim 3 here).
      cylinders: how cylinders collide: "spokes" (boxes, the default) or "mesh" (a convex mesh
        prism of CYLINDER_MESH_SIDES sides, ~4x costlier a step on the CPU; for comparison).
    """

    timestep: float = 0.004
    n_frames: int = 5
    iterations: int = 6
    ls_iterations: int = 8
    max_geom_pairs: int = 48
    max_contacts: int = 128
    cylinders: str = "spokes"

    def __post_init__(self):
        if self.cylinders not in CYLINDER_COLLISIONS:
            raise ValueError(f"cylinders must be one of {CYLINDER_COLLISIONS}, got "
                             f"{self.cylinders!r}")  # fmt: skip
        if not self.timestep > 0:
            raise ValueError(f"timestep must be > 0 s, got {self.timestep}")
        for name in ("n_frames", "iterations", "ls_iterations", "max_geom_pairs",
                     "max_contacts"):  # fmt: skip
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


def mjx_cell_model(
    cfg: clutter.CellConfig = clutter.CellConfig(),  # noqa: B008
    gripper: Gripper = Gripper(),  # noqa: B008
    physics: CellPhysics = CellPhysics(),  # noqa: B008
) -> mujoco.MjModel:
    """The cell of ``jaxgrasp.sim.clutter`` (all ten classes, bodies obj0..obj9 in
    ``clutter.CLASS_NAMES`` order, the gripper) made MJX-ready, as the module docstring says."""
    # point-contact pads (condim 3) under pyramidal cones: torsional friction needs elliptic
    # cones (see clutter.CellConfig), which cost MJX more; the module docstring says so
    cfg = dataclasses.replace(cfg, pad_torsional_friction_m=0.0)
    xml = clutter.cell_mjcf(jg.robots.load("melfa_rv3sd"), list(clutter.CLASS_NAMES), cfg, gripper)
    spec = mujoco.MjSpec.from_string(xml)
    spec.delete(spec.body("link1"))  # the arm: a kinematic camera carrier, no collisions
    for g in list(spec.worldbody.geoms):
        if g.name == "base" or g.name.startswith("bin_wall"):
            spec.delete(g)
        elif g.name in ("floor", "table"):
            # the tray bottom (an infinite plane too) carries everything, parked classes included
            g.contype, g.conaffinity = 0, 0
        elif g.name.startswith("tray_wall"):
            # short segments: MJX's broad phase ranks pairs by bounding spheres, and a whole
            # wall's sphere would reach every object in the tray and crowd out real contacts
            size, pos = np.array(g.size), np.array(g.pos)
            axis = int(np.argmax(size[:2]))
            n = WALL_SEGMENTS
            half = size.copy()
            half[axis] /= n
            for k in range(n):
                p = pos.copy()
                p[axis] += (2 * k + 1 - n) * half[axis]
                spec.worldbody.add_geom(name=f"{g.name}_{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                        size=half, pos=p, material=g.material)  # fmt: skip
            spec.delete(g)
    for body in spec.bodies:
        for g in list(body.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_CYLINDER and physics.cylinders == "spokes":
                _cylinder_as_spokes(body, g)
            elif g.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
                _cylinder_as_mesh(spec, g)
    spec.option.timestep = physics.timestep
    spec.option.iterations = physics.iterations
    spec.option.ls_iterations = physics.ls_iterations
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    # MJX computes every candidate pair of a geom-type group; keep the nearest
    # max_geom_pairs per group (by bounding spheres) and the deepest max_contacts contacts
    spec.add_numeric(name="max_geom_pairs", data=[physics.max_geom_pairs])
    spec.add_numeric(name="max_contact_points", data=[physics.max_contacts])
    return spec.compile()


def _cylinder_as_spokes(body, g) -> None:
    """Replace cylinder ``g``'s collisions with CYLINDER_SPOKES boxes through its axis, turned
    by pi / CYLINDER_SPOKES each: their ends are the sides of a regular 2 x CYLINDER_SPOKES-gon
    of the cylinder's cross-section area, so the union's convex hull is that prism. The
    cylinder itself stays, with its mass and inertia, as a geom that collides with nothing."""
    r, h = float(g.size[0]), float(g.size[1])
    n = CYLINDER_SPOKES
    t = np.tan(np.pi / (2 * n))
    apothem = r * np.sqrt(np.pi / (2 * n * t))  # the 2n-gon of area pi r^2
    for k in range(n):
        # the spoke's frame: the cylinder's, turned about its axis (local z) by k pi / n
        a = k * np.pi / n
        q_spin = np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, np.asarray(g.quat, float), q_spin)
        body.add_geom(name=f"{g.name}_spoke{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[apothem, apothem * t, h], pos=g.pos, quat=q, mass=0.0,
                      friction=g.friction, condim=g.condim, contype=g.contype,
                      conaffinity=g.conaffinity, group=3, rgba=g.rgba)  # fmt: skip
    g.contype, g.conaffinity = 0, 0


def _cylinder_as_mesh(spec, g) -> None:
    """Turn cylinder ``g`` into a convex mesh prism of CYLINDER_MESH_SIDES sides, its corners on
    the cylinder's circle (mass and inertia from the mesh)."""
    r, h = float(g.size[0]), float(g.size[1])
    a = 2 * np.pi * np.arange(CYLINDER_MESH_SIDES) / CYLINDER_MESH_SIDES
    ring = np.c_[r * np.cos(a), r * np.sin(a)]
    ones = np.ones((CYLINDER_MESH_SIDES, 1))
    verts = np.concatenate([np.c_[ring, -h * ones], np.c_[ring, h * ones]])
    spec.add_mesh(name=f"{g.name}_prism", uservert=verts.ravel().tolist())
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = f"{g.name}_prism"


def scene_table(
    seeds,
    n_objects: tuple[int, int] = (4, 8),
    cfg: clutter.CellConfig = clutter.CellConfig(),  # noqa: B008
) -> dict[str, np.ndarray]:
    """The settled scenes of the given episode seeds, dropped as the action-learning
    reproduction drops them (``rng = default_rng(seed)``, ``n = rng.integers(lo, hi + 1)``,
    ``ClutterCell.reset(rng, n)``).

    Returns a dict of arrays: ``obj_qpos`` (N, 10, 7) every class's position [m] and quaternion
    (w, x, y, z) (classes not in the scene out of view), ``active`` (N, 10) bool, ``target``
    (N,) the target's class index."""
    lo, hi = n_objects
    if not 1 <= lo <= hi <= N_CLASSES:
        raise ValueError(f"n_objects must be (lo, hi) with 1 <= lo <= hi <= 10, got {n_objects}")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one episode seed")
    cell = clutter.ClutterCell(jg.robots.load("melfa_rv3sd"), cfg)
    rows = []
    for s in seeds:
        rng = np.random.default_rng(s)
        cell.reset(rng, int(rng.integers(lo, hi + 1)))
        rows.append(_record(cell))
    return _stack(rows)


def layout_scene(
    poses: dict[str, tuple],
    cfg: clutter.CellConfig = clutter.CellConfig(),  # noqa: B008
) -> dict[str, np.ndarray]:
    """A one-scene table from a constructed layout: ``ClutterCell.place(poses)`` (class ->
    (x, y, yaw) [m, m, rad] on the tray bottom, the first one the target), settled."""
    cell = clutter.ClutterCell(jg.robots.load("melfa_rv3sd"), cfg)
    cell.place(poses)
    return _stack([_record(cell)])


def _record(cell: clutter.ClutterCell) -> tuple:
    pose = np.stack([cell.object_pose(i) for i in range(N_CLASSES)])
    return pose, np.isin(np.arange(N_CLASSES), cell.active), cell.active[0]


def _stack(rows: list[tuple]) -> dict[str, np.ndarray]:
    poses, active, target = zip(*rows, strict=True)
    return {
        "obj_qpos": np.asarray(poses, np.float32),
        "active": np.asarray(active),
        "target": np.asarray(target, np.int32),
    }


class ClutterGraspEnv(PipelineEnv):
    """Grasp the target out of a cluttered tray (one of ``scenes``) and lift it.

    Args:
      scenes: ``scene_table`` output (episodes start from one of its scenes, uniformly).
      reach: half width [m] of the x, y box of gripper targets around the target's start.
      physics: the MJX solver settings (``CellPhysics``; its ``n_frames`` physics steps per
        action).
    """

    def __init__(
        self,
        scenes: dict,
        reach: float = 0.1,
        physics: CellPhysics = CellPhysics(),  # noqa: B008
        **kwargs,
    ):
        if reach <= 0:
            raise ValueError(f"reach must be > 0 m, got {reach}")
        missing = {"obj_qpos", "active", "target"} - set(scenes)
        if missing:
            raise ValueError(f"scenes lacks {sorted(missing)} (use scene_table)")
        self.cfg = clutter.CellConfig()
        self.gripper = Gripper()
        self.physics = physics
        self.mj_model = mjx_cell_model(self.cfg, self.gripper, physics)
        m = self.mj_model
        self._obj_qadr = np.array(
            [m.jnt_qposadr[m.body_jntadr[m.body(f"obj{i}").id]] for i in range(N_CLASSES)]
        )
        # the objects' free joints are read as one block of 7 x 10 qpos entries
        assert np.all(np.diff(self._obj_qadr) == 7), "object free joints must be contiguous"
        self._g_qadr = int(m.jnt_qposadr[m.joint("gx").id])
        self.obj_qpos = jnp.asarray(scenes["obj_qpos"], jnp.float32)
        self.active = jnp.asarray(scenes["active"])
        self.target = jnp.asarray(scenes["target"], jnp.int32)
        if self.obj_qpos.shape[1:] != (N_CLASSES, 7):
            raise ValueError(f"scenes['obj_qpos'] must be (N, 10, 7), got {self.obj_qpos.shape}")
        if not bool(jnp.all(jnp.isfinite(self.obj_qpos))):
            raise ValueError("scenes['obj_qpos'] must be finite")
        if (
            self.active.shape != self.obj_qpos.shape[:2]
            or self.target.shape != self.obj_qpos.shape[:1]
        ):
            raise ValueError(
                f"scenes['active'] must be (N, 10) and scenes['target'] (N,), got "
                f"{self.active.shape} and {self.target.shape}"
            )
        if not bool(jnp.all((self.target >= 0) & (self.target < N_CLASSES))):
            raise ValueError(f"scenes['target'] must be class indices 0..{N_CLASSES - 1}")
        self.n_scenes = int(self.obj_qpos.shape[0])
        self.reach = float(reach)
        self._f_max = 0.5 * self.gripper.max_opening + 0.02
        self._tray_z = 0.0005  # the tray bottom's height
        kwargs.setdefault("backend", "mjx")
        super().__init__(sys=brax_mjcf.load_model(m), n_frames=physics.n_frames, **kwargs)

    @property
    def action_size(self) -> int:
        return 5  # x, y, z, yaw targets and one closure for both fingers

    def _gripper_ctrl(self, a, xy0):
        z_lo, z_hi = Z_RANGE
        z = self._tray_z + z_lo + 0.5 * (a[2] + 1.0) * (z_hi - z_lo)
        f = 0.5 * (a[4] + 1.0) * self._f_max
        return jnp.stack([xy0[0] + self.reach * a[0], xy0[1] + self.reach * a[1], z,
                          0.5 * jnp.pi * a[3], f, f])  # fmt: skip

    def _obj(self, q, i):
        return jax.lax.dynamic_slice(q, (self._obj_qadr[0] + 7 * i,), (7,))

    def _obs(self, q, info):
        obj = self._obj(q, info["target"])
        pos, quat = obj[:3], obj[3:]
        yaw = 2 * jnp.arctan2(quat[3], quat[0])
        tilt = 1 - 2 * (quat[1] ** 2 + quat[2] ** 2)  # z component of the target's up axis
        g = q[self._g_qadr : self._g_qadr + 6]
        pads = g[:3]  # the pads are centred on the gripper body's origin
        others = q[self._obj_qadr[0] : self._obj_qadr[0] + 7 * N_CLASSES].reshape(N_CLASSES, 7)
        rel = others[:, :3] - pos
        far = ~info["active"] | (jnp.arange(N_CLASSES) == info["target"])
        d = jnp.where(far, jnp.inf, jnp.linalg.norm(rel, axis=1))
        _, nn = jax.lax.top_k(-d, N_NEIGHBOURS)
        # a scene with fewer than 5 objects: missing neighbours read as "1 m away, above"
        rel_nn = jnp.where(jnp.isfinite(d[nn])[:, None], rel[nn], jnp.array([0.0, 0.0, 1.0]))
        return jnp.concatenate(
            [
                g,
                pos,
                pos - pads,
                jnp.array([pos[2] - info["z0"]]),
                jnp.stack([jnp.cos(2 * yaw), jnp.sin(2 * yaw), tilt]),
                jax.nn.one_hot(info["target"], N_CLASSES),
                rel_nn.ravel(),
            ]
        )

    def reset_to(self, scene: jax.Array) -> State:
        """An episode from scene number ``scene`` (int, 0 <= scene < n_scenes)."""
        q = jnp.asarray(self.sys.qpos0)
        objs = self.obj_qpos[scene]
        q = q.at[self._obj_qadr[0] : self._obj_qadr[0] + 7 * N_CLASSES].set(objs.ravel())
        t = self.target[scene]
        t_pos = objs[t, :3]
        # start 12 cm above the target, open, yaw 0
        start = jnp.stack([t_pos[0], t_pos[1], t_pos[2] + 0.12, 0.0, 0.0, 0.0])
        q = q.at[self._g_qadr : self._g_qadr + 6].set(start)
        ps = self.pipeline_init(q, jnp.zeros(self.sys.nv), ctrl=start)
        info = {"target": t, "active": self.active[scene], "xy0": t_pos[:2], "z0": t_pos[2],
                "scene": scene}  # fmt: skip
        zero = jnp.zeros((), jnp.float32)  # fixed dtypes: a weak type would recompile step
        metrics = {"lift": zero, "reach_distance": zero, "lifted": zero}
        return State(ps, self._obs(ps.q, info), zero, zero, metrics, info)

    def reset(self, rng: jax.Array) -> State:
        return self.reset_to(jax.random.randint(rng, (), 0, self.n_scenes))

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        a = jnp.clip(action, -1.0, 1.0)
        prev = state.pipeline_state.ctrl
        # the targets move at most MAX_SPEED per action (as a robot's controller would ramp
        # them): a jump of the position target would shake a held object out of the jaw
        step = jnp.array([MAX_SPEED_M_S] * 3 + [MAX_YAW_RATE] + [jnp.inf] * 2) * self.dt
        ctrl = prev + jnp.clip(self._gripper_ctrl(a, info["xy0"]) - prev, -step, step)
        ps = self.pipeline_step(state.pipeline_state, ctrl)
        q = ps.q
        pos = self._obj(q, info["target"])[:3]
        dist = jnp.linalg.norm(pos - q[self._g_qadr : self._g_qadr + 3])
        lift = pos[2] - info["z0"]
        reward = jnp.exp(-dist / 0.05) + 10 * jnp.clip(lift, 0.0, 0.1) + (lift > LIFT_SUCCESS_M)
        reward = reward.astype(jnp.float32)
        bad = ~jnp.all(jnp.isfinite(q))  # a diverged scene ends its episode, paid nothing
        lifted = (lift > LIFT_SUCCESS_M).astype(jnp.float32)
        state.metrics.update(lift=lift, reach_distance=dist, lifted=lifted)
        return state.replace(
            pipeline_state=ps,
            obs=jnp.where(bad, 0.0, self._obs(q, info)),
            reward=jnp.where(bad, 0.0, reward),
            done=jnp.where(bad, 1.0, 0.0).astype(jnp.float32),
        )


brax.envs.register_environment("jaxgrasp_clutter_grasp", ClutterGraspEnv)
