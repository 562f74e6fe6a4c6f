"""A cluttered tray for paper A's pick-and-place cell: the arm's eye-in-hand camera, up to ten
object classes dropped into a tray (touching, overlapping, leaning), a parallel-jaw gripper and
a bin, simulated by MuJoCo.

The object classes and their parts: ``jaxgrasp.sim.clutter_objects`` (re-exported here).

The gripper is paper B/D's parallel jaw of ``grasp_trials`` (paper A's three-finger hand has no
public model): free-floating, position-controlled along world x, y, z and yaw, two sliding
fingers. The arm (``jg.robots``) carries the camera: its views are reached by ``jg.ik``, and
every gripper waypoint is checked for reachability by ``jg.ik`` on the arm's TCP, but the arm's
links do not collide (the physics moves the gripper alone, as ``grasp_trials`` does).

Units: metres, radians, seconds, kilograms; world frame = the robot's base frame.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

import jaxgrasp as jg
from jaxgrasp.kinematics.chain import DHChain
from jaxgrasp.sim import scene as scene_lib
from jaxgrasp.sim.clutter_objects import CLASS_NAMES, CLASSES, ObjectClass
from jaxgrasp.sim.grasp_trials import Gripper
from jaxgrasp.sim.mjcf import format_numbers as nums


@dataclasses.dataclass(frozen=True)
class CellConfig:
    """Geometry of the cell [m]: tray centre and inner half extents, wall height, the bin's
    centre and half extents, the gripper's parking pose (out of the camera's view), physics
    timestep [s], friction of objects and pads."""

    tray_center: tuple = (0.38, 0.0)
    tray_half: tuple = (0.12, 0.14)
    tray_wall: float = 0.03
    bin_center: tuple = (0.15, 0.38)
    bin_half: tuple = (0.09, 0.09)
    bin_wall: float = 0.06
    park: tuple = (0.15, 0.38, 0.45)
    timestep: float = 0.002
    friction: float = 0.9
    camera_dfov_deg: float = 78.0  # paper A's C920
    camera_flange_offset: float = 0.05
    # torsional friction of the finger pads [m] (> 0: MuJoCo condim 4 with elliptic cones, e.g.
    # MuJoCo's default 0.005): a soft pad's contact patch resists spinning about the contact
    # normal. 0: rigid pads with point contacts (condim 3, pyramidal cones), the default; the
    # elliptic cones change how pushed objects slide too (docs/action-learning.md)
    pad_torsional_friction_m: float = 0.0
    # objects' colours in their materials (scene.material_xml's ``paintable``), so that
    # ``detection_data.recolour_objects`` can repaint them; the look is the same either way
    paintable: bool = False


def _object_body(idx: int, cls: ObjectClass, paintable: bool = False) -> tuple[list[str], str]:
    name = f"obj{idx}"
    assets = scene_lib.material_xml(name, "matte", cls.rgba, idx, paintable)
    geoms = []
    for k, p in enumerate(cls.parts):
        geoms.append(
            f'<geom name="{name}_g{k}" type="{p.shape}" size="{nums(p.size)}" pos="{nums(p.pos)}" '
            f'quat="{nums(p.quat)}" material="{name}_mat" '
            f'mass="{cls.mass / len(cls.parts)!r}"/>'
        )
    body = (
        f'<body name="{name}" pos="0 0 -1"><freejoint name="{name}_free"/>'
        + "".join(geoms)
        + "</body>"
    )
    return assets, body


def cell_mjcf(
    chain: DHChain,
    classes: list[str],
    cfg: CellConfig = CellConfig(),
    gripper: Gripper = Gripper(),  # noqa: B008
) -> str:
    """MJCF of the cell with one free body per entry of ``classes`` (bodies obj0, obj1, ...)."""
    unknown = [c for c in classes if c not in CLASSES]
    if unknown:
        raise ValueError(f"unknown object classes {unknown}; valid: {list(CLASS_NAMES)}")
    cam = jg.perception.PinholeCamera.from_dfov(640, 480, cfg.camera_dfov_deg)
    T_fc = np.eye(4)
    T_fc[2, 3] = cfg.camera_flange_offset
    tx, ty = cfg.tray_half
    table = scene_lib.Table(
        center=tuple(cfg.tray_center),
        half_extents=(0.4, 0.6),
        height=0.0,
        tray=(tx, ty, cfg.tray_wall),
    )
    tors = cfg.pad_torsional_friction_m
    if not (np.isfinite(tors) and tors >= 0):
        raise ValueError(f"pad_torsional_friction_m must be finite and >= 0, got {tors}")
    xml = scene_lib.build_scene(
        chain, [], camera=cam, T_flange_cam=T_fc, table=table, timestep=cfg.timestep
    )
    if tors > 0:
        # torsional friction needs elliptic friction cones: with MuJoCo's default pyramidal
        # ones, condim-4 contacts let a ring held by its rim slide out of the jaws (0 of 12
        # isolated rim grasps held; 12 of 12 with elliptic cones, or with condim 3)
        xml = xml.replace(
            f'<option timestep="{cfg.timestep!r}"/>',
            f'<option timestep="{cfg.timestep!r}" cone="elliptic"/>',
            1,
        )
        if 'cone="elliptic"' not in xml:
            raise RuntimeError("the scene's <option> tag changed: elliptic cones not set")
    # the arm is a kinematic camera carrier here: its links never collide
    xml = xml.replace(
        '<default class="robot"><geom ',
        '<default class="robot"><geom contype="0" conaffinity="0" ',
        1,
    )
    assets, bodies = [], []
    for i, c in enumerate(classes):
        a, b = _object_body(i, CLASSES[c], cfg.paintable)
        assets += a
        bodies.append(b)
    bx, by = cfg.bin_center
    hx, hy = cfg.bin_half
    w, h = 0.005, cfg.bin_wall
    assets.append('<material name="bin_mat" rgba="0.1 0.1 0.1 1"/>')
    for k, (dx, dy, sx, sy) in enumerate(
        [(hx, 0, w, hy), (-hx, 0, w, hy), (0, hy, hx, w), (0, -hy, hx, w)]
    ):
        bodies.append(
            f'<geom name="bin_wall{k}" type="box" size="{nums([sx, sy, h / 2])}" '
            f'pos="{nums([bx + dx, by + dy, h / 2])}" material="bin_mat"/>'
        )
    contact = (
        f'condim="4" friction="{gripper.friction!r} {tors!r} 0.001"'
        if tors > 0
        else (f'friction="{gripper.friction!r} 0.01 0.001"')
    )
    body, actuators = gripper_mjcf(gripper, contact)
    bodies.append(body)
    xml = xml.replace("  </asset>\n", "    " + "\n    ".join(assets) + "\n  </asset>\n", 1)
    xml = xml.replace("  </worldbody>\n", "    " + "\n    ".join(bodies) + "\n  </worldbody>\n", 1)
    xml = xml.replace(
        '<default><default class="robot">',
        # no torsional / rolling friction of their own (MuJoCo takes the larger of two geoms'):
        # the pads' coefficient is the one a grasp has; condim-3 contacts ignore both
        f'<default><geom friction="{cfg.friction!r} 0 0"/><default class="robot">',
        1,
    )
    return xml.replace("</mujoco>", actuators + "</mujoco>")


def gripper_mjcf(gripper: Gripper, pad_contact: str) -> tuple[str, str]:
    """The free-floating parallel jaw: (the ``<body name="gripper">`` element, its
    ``<actuator>`` block). Slide joints gx, gy, gz and hinge gyaw (world axes) with position
    actuators ax, ay, az, ayaw; fingers fl, fr slide towards each other (0 = open), their
    position actuators afl, afr squeeze beyond the contact (gain ``gripper.finger_kp``). The
    pads' centre is the body's origin; ``pad_contact`` is the pads' contact attributes."""
    g = gripper
    px, py, pz = g.pad_half
    open_y = 0.5 * g.max_opening + py
    stroke = 0.5 * g.max_opening
    fj = 'damping="5" armature="0.2"'
    pad = f'mass="0.02" {pad_contact} rgba="0.5 0.5 0.55 1"'
    body = f"""<body name="gripper" pos="0 0 0" gravcomp="1">
      <joint name="gx" type="slide" axis="1 0 0" damping="60" armature="0.5"/>
      <joint name="gy" type="slide" axis="0 1 0" damping="60" armature="0.5"/>
      <joint name="gz" type="slide" axis="0 0 1" damping="60" armature="0.5"/>
      <joint name="gyaw" type="hinge" axis="0 0 1" damping="5" armature="0.05"/>
      <geom name="palm" type="box" size="{nums([px, open_y + py, 0.008])}" pos="0 0 {pz + 0.008!r}"
            mass="0.3" rgba="0.3 0.3 0.32 1"/>
      <body name="finger_l" pos="0 {open_y!r} 0" gravcomp="1">
        <joint name="fl" type="slide" axis="0 -1 0" range="0 {stroke!r}" {fj}/>
        <geom name="pad_l" type="box" size="{nums(g.pad_half)}" {pad}/>
      </body>
      <body name="finger_r" pos="0 {-open_y!r} 0" gravcomp="1">
        <joint name="fr" type="slide" axis="0 1 0" range="0 {stroke!r}" {fj}/>
        <geom name="pad_r" type="box" size="{nums(g.pad_half)}" {pad}/>
      </body>
    </body>"""
    f_max = stroke + 0.02
    actuators = f"""  <actuator>
    <position name="ax" joint="gx" kp="3000"/>
    <position name="ay" joint="gy" kp="3000"/>
    <position name="az" joint="gz" kp="3000"/>
    <position name="ayaw" joint="gyaw" kp="200"/>
    <position name="afl" joint="fl" kp="{g.finger_kp!r}" ctrlrange="0 {f_max!r}"/>
    <position name="afr" joint="fr" kp="{g.finger_kp!r}" ctrlrange="0 {f_max!r}"/>
  </actuator>
"""
    return body, actuators


@dataclasses.dataclass(frozen=True)
class Segment:
    """A straight move of the gripper's position targets to ``target`` = (x, y, z, yaw,
    finger) [m, m, m, rad, m] over ``duration`` [s]; finger is each finger's travel from open
    (0) towards closed; beyond the contact it sets the squeeze."""

    target: tuple
    duration: float


@dataclasses.dataclass
class Execution:
    """What the robot senses during a trajectory (no ground truth): the finger opening [m] and
    the gripper's height [m, base frame] at the end of each segment (proprioception: the finger
    and lift joints' encoders), and the gripper's final joint positions."""

    opening_m: np.ndarray  # (n_segments,)
    gripper_q: np.ndarray  # (6,)
    z_m: np.ndarray  # (n_segments,) a descent blocked by something ends above its target


class ClutterCell:
    """The simulated cell: one MuJoCo model holding every object class once; an episode
    drops a subset into the tray, the rest waits out of view.

    Args:
      chain: the arm carrying the camera (default paper A's MELFA RV-3SD).
      cfg: the cell's geometry; gripper: the parallel jaw.
    """

    def __init__(
        self,
        chain: DHChain | None = None,
        cfg: CellConfig = CellConfig(),
        gripper: Gripper = Gripper(),  # noqa: B008
    ):
        self.chain = chain if chain is not None else jg.robots.load("melfa_rv3sd")
        self.cfg, self.gripper = cfg, gripper
        self.classes = list(CLASS_NAMES)
        self.model = mujoco.MjModel.from_xml_string(
            cell_mjcf(self.chain, self.classes, cfg, gripper)
        )
        self.camera_model = jg.perception.PinholeCamera.from_dfov(640, 480, cfg.camera_dfov_deg)
        self.T_flange_cam = np.eye(4)
        self.T_flange_cam[2, 3] = cfg.camera_flange_offset
        self._camera = None  # the renderer's GL context is made on first use
        self.data = mujoco.MjData(self.model)
        self.n_arm = self.chain.n_joints
        self._obj_qadr = np.array(
            [
                self.model.jnt_qposadr[self.model.body_jntadr[self._body(f"obj{i}")]]
                for i in range(len(self.classes))
            ]
        )
        self._g_qadr = self.model.jnt_qposadr[
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "gx")
        ]
        self._g_dadr = self.model.jnt_dofadr[
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "gx")
        ]
        self._finger_actuators = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ("afl", "afr")]
        )
        self.active: list[int] = []  # object indices in the tray this episode
        # called with the MjData after every physics step of ``execute`` (e.g. to film an
        # episode: ``media.OverviewCamera``); it must only read the state
        self.recorder: Callable[[mujoco.MjData], None] | None = None
        self._park_gripper()

    # --- state -------------------------------------------------------------------------------
    def _body(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def object_pose(self, i: int) -> np.ndarray:
        """(7,) position [m] and quaternion (w, x, y, z) of object i (ground truth)."""
        a = self._obj_qadr[i]
        return self.data.qpos[a : a + 7].copy()

    def resting_on(self, i: int) -> list[str]:
        """Ground truth: the classes of the objects resting on object i (a contact between
        them whose normal is within 45 deg of vertical, above object i's origin), sorted."""
        if not 0 <= int(i) < len(self.classes):
            raise ValueError(f"i must be an object index in [0, {len(self.classes)}), got {i}")
        m, d = self.model, self.data
        body = self._body(f"obj{i}")
        z_i = d.xpos[body][2]
        on_top = set()
        for k in range(d.ncon):
            con = d.contact[k]
            if abs(con.frame[2]) <= 0.7 or con.pos[2] <= z_i:
                continue  # a side contact, or one below the object's origin
            b1, b2 = m.geom_bodyid[con.geom1], m.geom_bodyid[con.geom2]
            for a, b in ((b1, b2), (b2, b1)):
                if a == body and b not in (body, 0) and m.body(b).name.startswith("obj"):
                    on_top.add(self.classes[int(m.body(b).name[3:])])
        return sorted(on_top)

    def class_index(self, name: str) -> int:
        return self.classes.index(name)

    def in_bin(self, i: int) -> bool:
        """Whether object i lies inside the bin (ground truth)."""
        p = self.object_pose(i)[:3]
        (bx, by), (hx, hy) = self.cfg.bin_center, self.cfg.bin_half
        return bool(abs(p[0] - bx) < hx and abs(p[1] - by) < hy and p[2] < self.cfg.bin_wall)

    def in_tray(self, i: int) -> bool:
        p = self.object_pose(i)[:3]
        (cx, cy), (hx, hy) = self.cfg.tray_center, self.cfg.tray_half
        return bool(abs(p[0] - cx) < hx + 0.01 and abs(p[1] - cy) < hy + 0.01 and p[2] < 0.2)

    def _set_gripper(self, target) -> None:
        x, y, z, yaw, f = target
        a, d = self._g_qadr, self._g_dadr
        self.data.qpos[a : a + 6] = [x, y, z, yaw, f, f]
        self.data.qvel[d : d + 6] = 0.0
        self.data.ctrl[:6] = [x, y, z, yaw, f, f]

    def _park_gripper(self) -> None:
        px, py, pz = self.cfg.park
        self._set_gripper((px, py, pz, 0.0, 0.0))
        mujoco.mj_forward(self.model, self.data)

    # --- episodes ----------------------------------------------------------------------------
    def reset(
        self,
        rng: np.random.Generator,
        n_objects: int = 6,
        *,
        target: str | None = None,
        cluster_radius: float = 0.07,
        settle_s: float = 1.5,
    ) -> int:
        """Drop ``n_objects`` classes (the target first: ``target`` or a random class) into the
        tray and let them settle. The others land within ``cluster_radius`` of the target with
        probability 0.7 (clutter around it: touching, overlapping, leaning), else anywhere in the
        tray. Returns the target's object index."""
        if not 1 <= n_objects <= len(self.classes):
            raise ValueError(f"n_objects must be in 1..{len(self.classes)}, got {n_objects}")
        if target is not None and target not in CLASSES:
            raise ValueError(f"target must be one of {list(CLASS_NAMES)}, got {target!r}")
        mujoco.mj_resetData(self.model, self.data)
        others = [c for c in self.classes if c != target]
        first = target if target is not None else others.pop(rng.integers(len(others)))
        chosen = [first] + list(rng.choice(others, n_objects - 1, replace=False))
        self.active = [self.class_index(c) for c in chosen]
        # everything waits out of view behind the robot
        for i in range(len(self.classes)):
            a = self._obj_qadr[i]
            self.data.qpos[a : a + 7] = [
                -1.5 - 0.3 * (i % 5),
                -0.6 + 0.4 * (i // 5),
                0.1,
                1,
                0,
                0,
                0,
            ]
        (cx, cy), (hx, hy) = self.cfg.tray_center, self.cfg.tray_half
        margin = 0.05
        t_xy = np.array([cx, cy]) + rng.uniform(-1, 1, 2) * (np.array([hx, hy]) - margin - 0.02)
        for k, i in enumerate(self.active):
            cls = CLASSES[self.classes[i]]
            if k == 0:
                xy = t_xy
            elif rng.random() < 0.7:
                r, a = rng.uniform(0.035, cluster_radius), rng.uniform(0, 2 * np.pi)
                xy = t_xy + r * np.array([np.cos(a), np.sin(a)])
            else:
                xy = np.array([cx, cy]) + rng.uniform(-1, 1, 2) * (np.array([hx, hy]) - margin)
            lo = [cx - hx + margin, cy - hy + margin]
            xy = np.clip(xy, lo, [cx + hx - margin, cy + hy - margin])
            yaw = rng.uniform(-np.pi, np.pi)
            tilt = rng.normal(0, 0.15)  # a little roll, so that some objects lean when they land
            quat = np.array(
                [
                    np.cos(yaw / 2) * np.cos(tilt / 2),
                    np.cos(yaw / 2) * np.sin(tilt / 2),
                    0.0,
                    np.sin(yaw / 2) * np.cos(tilt / 2),
                ]
            )
            # staggered drops: later objects land on earlier ones (overlap, leaning)
            z = cls.half_height + 0.004 + 0.03 * k
            a = self._obj_qadr[i]
            self.data.qpos[a : a + 7] = [xy[0], xy[1], z, *quat]
        self._park_gripper()
        self.step(settle_s)
        return self.active[0]

    def place(self, poses: dict[str, tuple], *, settle_s: float = 0.5) -> None:
        """Put the named classes at (x, y, yaw) [m, m, rad] resting on the tray bottom (the
        others out of view), the first one the target, and let them settle: constructed
        layouts for tests and demonstrations."""
        unknown = [c for c in poses if c not in CLASSES]
        if unknown or not poses:
            raise ValueError(f"poses must name classes of {list(CLASS_NAMES)}, got {list(poses)}")
        mujoco.mj_resetData(self.model, self.data)
        for i in range(len(self.classes)):
            a = self._obj_qadr[i]
            self.data.qpos[a : a + 7] = [
                -1.5 - 0.3 * (i % 5),
                -0.6 + 0.4 * (i // 5),
                0.1,
                1,
                0,
                0,
                0,
            ]
        self.active = [self.class_index(c) for c in poses]
        for c, (x, y, yaw) in poses.items():
            a = self._obj_qadr[self.class_index(c)]
            z = CLASSES[c].half_height + 0.001
            self.data.qpos[a : a + 7] = [x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        self._park_gripper()
        self.step(settle_s)

    def set_object_pose(self, i: int, pos, quat_wxyz) -> None:
        """Put object i at ``pos`` (3,) [m] with orientation ``quat_wxyz`` (4,), velocities
        untouched (``step`` lets it settle): for constructed layouts, such as one object laid
        across another."""
        if not 0 <= i < len(self.classes):
            raise ValueError(f"i must be an object index in [0, {len(self.classes)}), got {i}")
        pose = np.r_[np.asarray(pos, float), np.asarray(quat_wxyz, float)]
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pos (3,) and quat_wxyz (4,) must be finite, got {pos}, {quat_wxyz}")
        a = self._obj_qadr[i]
        self.data.qpos[a : a + 7] = pose

    def step(self, seconds: float) -> None:
        """Advance the physics with the current controls."""
        n = int(round(seconds / self.model.opt.timestep))
        mujoco.mj_step(self.model, self.data, nstep=max(n, 1))

    def opening(self) -> float:
        """Finger opening [m] (from the finger joints: what the gripper's encoders read)."""
        a = self._g_qadr
        return float(self.gripper.max_opening - self.data.qpos[a + 4] - self.data.qpos[a + 5])

    def execute(
        self, start: tuple, segments: list[Segment], *, squeeze_gain: float = 1.0
    ) -> Execution:
        """Put the gripper at ``start`` (x, y, z, yaw, finger), free of contact above the tray,
        run the segments under position control (targets interpolated linearly) and park it.
        ``squeeze_gain`` scales the fingers' position gain (``Gripper.finger_kp``) for this
        trajectory alone: the squeeze force on a held object is gain x finger_kp x the fingers'
        position error. Returns the finger opening and the gripper's height at the end of each
        segment."""
        if not (np.isfinite(squeeze_gain) and squeeze_gain > 0):
            raise ValueError(f"squeeze_gain must be finite and > 0, got {squeeze_gain}")
        kp = self.gripper.finger_kp * float(squeeze_gain)
        fingers = self._finger_actuators
        self.model.actuator_gainprm[fingers, 0] = kp  # position servo: force = kp (ctrl - q)
        self.model.actuator_biasprm[fingers, 1] = -kp
        try:
            return self._execute(start, segments)
        finally:
            self.model.actuator_gainprm[fingers, 0] = self.gripper.finger_kp
            self.model.actuator_biasprm[fingers, 1] = -self.gripper.finger_kp

    def _execute(self, start: tuple, segments: list[Segment]) -> Execution:
        self._set_gripper(start)
        mujoco.mj_forward(self.model, self.data)
        dt = self.model.opt.timestep
        prev = np.asarray(start, float)
        openings, heights = [], []
        for seg in segments:
            tgt = np.asarray(seg.target, float)
            n = max(int(round(seg.duration / dt)), 1)
            for k in range(1, n + 1):
                c = prev + (tgt - prev) * (k / n)
                self.data.ctrl[:6] = [c[0], c[1], c[2], c[3], c[4], c[4]]
                mujoco.mj_step(self.model, self.data)
                if self.recorder is not None:
                    self.recorder(self.data)  # reads the state only
            prev = tgt
            openings.append(self.opening())
            heights.append(float(self.data.qpos[self._g_qadr + 2]))
        a = self._g_qadr
        gq = self.data.qpos[a : a + 6].copy()
        if not np.all(np.isfinite(self.data.qpos)):
            raise FloatingPointError("the simulation diverged (non-finite state)")
        self._park_gripper()
        self.step(0.3)  # whatever was released settles
        return Execution(np.array(openings), gq, np.array(heights))

    # --- the camera --------------------------------------------------------------------------
    def render(self, q_arm: np.ndarray, *, rgb_only: bool = False) -> scene_lib.Frame:
        """The eye-in-hand view with the arm at q_arm (the physics state is left as it is)."""
        if self._camera is None:
            self._camera = scene_lib.EyeInHandCamera(self.model, self.camera_model)
        cam = self._camera
        cam.data.qpos[:] = self.data.qpos
        return cam.render(q_arm, rgb_only=rgb_only)

    def view_pair_q(self, xy, height_m: float, baseline_m: float = 0.1, *, key_seed: int = 0):
        """(q_left, q_right) of paper A's stereo-like pair centred above (x, y) at ``height_m``
        above the tray, looking down (image x along the world's -y axis)."""
        T = scene_lib.look_down_pose(xy, height_m)
        return scene_lib.stereo_pair_q(
            self.chain, self.T_flange_cam, T, baseline_m, key_seed=key_seed
        )

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
