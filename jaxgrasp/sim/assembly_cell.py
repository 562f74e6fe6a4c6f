"""Paper D's collaborative-assembly cell in MuJoCo: the Comau e.DO beside a table holding paper
D's five parts and tools (``PARTS``: ``table_scenes.PAPER_D``'s bearing cap, sheave, belt,
screwdriver, ratchet, the sheave's hub taller) among distractors the detector never saw (Allen
key, wrench, pliers), a fixed camera above the table, four calibration marks on it and a
handover location beside it.

What is simulated, and how:

- The parts are free bodies of MuJoCo primitives with masses and friction (``PART_MASS_KG``),
  resting on the table top (z = 0 in the robot's base frame); the catalogue and the parts'
  grasps are ``jaxgrasp.sim.assembly_parts`` (re-exported here).
- The gripper is the parallel jaw of the other cells (``clutter.gripper_mjcf``): free-floating,
  position-controlled along world x, y, z and yaw. It follows the e.DO's TCP: its targets are
  ``jg.fk`` of the arm's commanded joints (the pads' centre at the TCP, the jaw closing along
  the TCP's y axis), so an IK error is a grasp error. The arm's links are drawn at the
  commanded joints (the camera sees them) but do not collide; the arm's dynamics and the
  gripper's tilt (at most the IK's orientation error) are not simulated.
- The camera is fixed above the table (``AssemblyConfig.camera_*``), 1280 x 720 as paper D's;
  its image sees the table plane through a homography (``calibration``).

Units: metres, radians, seconds, kilograms; world frame = the e.DO's base frame.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import mujoco
import numpy as np

import jaxgrasp as jg
from jaxgrasp.perception.camera import PinholeCamera
from jaxgrasp.sim import clutter
from jaxgrasp.sim.assembly_parts import (  # noqa: F401 (the cell's catalogue, re-exported)
    BELT_RADIUS_M,
    DISTRACTORS,
    GRASP_Z_M,
    OBJECTS,
    PART_MASS_KG,
    PART_NAMES,
    PARTS,
    grasp_of,
    label_centres,
)
from jaxgrasp.sim.grasp_trials import Gripper
from jaxgrasp.sim.mjcf import format_numbers as nums
from jaxgrasp.sim.mjcf import to_mjcf
from jaxgrasp.sim.table_scenes import LabelledObject

CARRY_S = 3.0  # lift pose -> handover pose [s]
REACH_ABOVE_M = 0.1  # paper D: the "reaching" pose 100 mm above the grasp
LIFTED_M = 0.05  # a part more than this above where it lay is lifted
PHASES = ("reach", "descend", "close", "lift", "carry", "hold")  # of grasp_and_hand_over


@dataclasses.dataclass(frozen=True)
class AssemblyConfig:
    """The cell's geometry [m, rad] and physics.

    Attributes:
      place_r: (lo, hi) distance of an object's centre from the robot's base axis.
      place_angle: half width [rad] of the sector (about +x) objects are placed in.
      grasp_r: (lo, hi) distance from the base axis a part's grasp point must have in a random
        layout: vertical grasps at table height and the reaching pose above them are inside the
        e.DO's joint limits from 0.32 to 0.46 m.
      camera_pos: the camera's position; it looks down, turned by ``camera_tilt`` about the
        world x axis (a tilted view: the image is a homography of the table, not a scale).
      camera_size: (width, height) [px]; camera_dfov_deg: its diagonal field of view.
      marks: the four calibration marks' (x, y) on the table (no three collinear).
      handover: the TCP position where a part is handed to the worker.
      standby_q: the arm's joints between requests (out of the camera's view).
      timestep: physics step [s]; friction: of the table and the parts.
    """

    place_r: tuple = (0.25, 0.41)
    place_angle: float = 0.75
    grasp_r: tuple = (0.33, 0.45)
    camera_pos: tuple = (0.33, -0.11, 0.95)
    camera_tilt: float = 0.12
    camera_size: tuple = (1280, 720)
    camera_dfov_deg: float = 60.0
    marks: tuple = ((0.16, -0.28), (0.16, 0.28), (0.52, 0.3), (0.5, -0.26))
    handover: tuple = (0.0, 0.38, 0.2)
    standby_q: tuple = (1.4, -0.3, 1.2, 0.0, 0.8, 0.0)
    timestep: float = 0.002
    friction: float = 0.8


def _object_xml(i: int, obj: LabelledObject, friction: float) -> str:
    mass = PART_MASS_KG[obj.name] / len(obj.parts)
    geoms = "".join(
        f'<geom name="obj{i}_p{k}" type="{p.shape}" size="{nums(p.size)}" pos="{nums(p.pos)}" '
        f'quat="{nums(p.quat)}" material="obj{i}_mat" mass="{mass!r}" '
        f'friction="{friction!r} 0.005 0.0001"/>'
        for k, p in enumerate(obj.parts)
    )
    return f'<body name="obj{i}" pos="0 0 -1"><freejoint name="obj{i}_free"/>{geoms}</body>'


def camera_fovy_deg(cfg: AssemblyConfig) -> float:
    """The vertical field of view [deg] of the cell's camera."""
    w, h = cfg.camera_size
    t = np.tan(np.radians(cfg.camera_dfov_deg) / 2)
    return float(2 * np.degrees(np.arctan(t * h / np.hypot(w, h))))


def cell_mjcf(cfg: AssemblyConfig = AssemblyConfig(), gripper: Gripper = Gripper()) -> str:  # noqa: B008
    """MJCF of the cell: the e.DO (kinematic, non-colliding), the table, every object of
    ``OBJECTS`` once (bodies obj0.. in that order), the gripper, the
    camera ``cell_camera``, the calibration marks and the handover site."""
    arm = to_mjcf(jg.robots.load("edo"), model_name="assembly_cell")
    # the arm only shows where it is: its links never collide
    arm = arm.replace('<default class="robot"><geom ',
                      '<default class="robot"><geom contype="0" conaffinity="0" ', 1)  # fmt: skip
    w, h = cfg.camera_size
    c, s = np.cos(cfg.camera_tilt / 2), np.sin(cfg.camera_tilt / 2)
    # a MuJoCo camera looks along its -z: the identity looks straight down, image x along
    # world x; turned a quarter about z so that image x runs along the table's long side (y)
    q_yaw = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    q_tilt = np.array([c, s, 0.0, 0.0])
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, q_tilt, q_yaw)
    assets = ['<material name="table_mat" rgba=".55 .55 .55 1" specular="0.1"/>',
              '<material name="mark_mat" rgba=".05 .05 .05 1"/>']  # fmt: skip
    bodies = [
        '<light name="key" pos="0.3 0 1.6" dir="0 0 -1" castshadow="true" diffuse=".7 .7 .7"/>',
        '<light name="fill" pos="0.8 0.5 1.5" dir="-0.3 -0.3 -1" castshadow="false" '
        'diffuse=".25 .25 .25"/>',
        f'<geom name="table" type="plane" size="1.2 1.2 0.01" material="table_mat" '
        f'friction="{cfg.friction!r} 0.005 0.0001"/>',
        f'<camera name="cell_camera" pos="{nums(cfg.camera_pos)}" quat="{nums(q)}" '
        f'fovy="{camera_fovy_deg(cfg)!r}" resolution="{w} {h}"/>',
        f'<site name="handover" pos="{nums(cfg.handover)}" size="0.01" rgba="0 0.6 1 0.5"/>',
    ]
    for k, (x, y) in enumerate(cfg.marks):
        # a flat disc drawn on the table (no collision): what a calibration clicks on
        bodies.append(f'<geom name="mark{k}" type="cylinder" size="0.008 0.0002" '
                      f'pos="{nums([x, y, 0.0002])}" material="mark_mat" contype="0" '
                      f'conaffinity="0"/>')  # fmt: skip
    for i, obj in enumerate(OBJECTS):
        assets.append(f'<material name="obj{i}_mat" rgba=".7 .3 .2 1" specular="0.3"/>')
        bodies.append(_object_xml(i, obj, cfg.friction))
    # the pads' contacts as stiff as the step allows (time constant 2 steps): with MuJoCo's
    # default 20 ms the squeeze sank the pads ~2 mm into the belt's light rim and it slid out
    # of the jaw in the carry
    pad = f'friction="{gripper.friction!r} 0.01 0.001" solref="{2 * cfg.timestep!r} 1"'
    body, actuators = clutter.gripper_mjcf(gripper, pad)
    bodies.append(body)
    xml = arm.replace(
        "<worldbody>",
        f'<option timestep="{cfg.timestep!r}" cone="elliptic"/>\n'
        f'  <visual><global offwidth="{w}" offheight="{h}"/><quality shadowsize="2048"/>'
        '<headlight ambient=".3 .3 .3" diffuse=".2 .2 .2"/></visual>\n'
        "  <asset>\n    " + "\n    ".join(assets) + "\n  </asset>\n  <worldbody>",
        1,
    )
    xml = xml.replace("  </worldbody>\n", "    " + "\n    ".join(bodies) + "\n  </worldbody>\n", 1)
    return xml.replace("</mujoco>", actuators + "</mujoco>")


def part_centres_xy(cell: AssemblyCell, name: str) -> dict[str, np.ndarray]:
    """The (x, y) [m] of each label's parts of object ``name`` where it lies (the mean of their
    centres): what the detector's boxes' centres estimate."""
    R, pos = cell.object_frame(name)
    return label_centres(OBJECTS[cell.names.index(name)], pos, R)


def true_grasp(cell: AssemblyCell, name: str):
    """The grasp of part ``name`` where it really lies (no perception): ``grasp_of`` its
    labels' centres."""
    if name not in PART_NAMES:
        raise ValueError(f"name must be one of paper D's parts {list(PART_NAMES)}, got {name!r}")
    return grasp_of(name, part_centres_xy(cell, name))


class Handover(NamedTuple):
    """What one grasp-and-handover did: the rise [m] at the end of the lift of the part's point
    that was at the TCP when the jaw closed, whether it was lifted (> LIFTED_M) and, at the
    handover pose, still held (touching both pads), the jaw's opening there [m] and that
    point's distance from the TCP there [m] (a part held can slide or turn in the jaw)."""

    lift_m: float
    lifted: bool
    handed_over: bool
    opening_m: float
    distance_to_tcp_m: float


class AssemblyCell:
    """The simulated cell: one MuJoCo model holding every object of ``OBJECTS``; ``place``
    lays a layout on the table (the other objects wait far behind the robot), ``step_to``
    moves the arm (and the gripper with its TCP).

    Args:
      cfg: the cell's geometry and physics; gripper: the parallel jaw.
    """

    def __init__(self, cfg: AssemblyConfig = AssemblyConfig(), gripper: Gripper = Gripper()):  # noqa: B008
        self.cfg, self.gripper = cfg, gripper
        self.chain = jg.robots.load("edo")
        self.model = mujoco.MjModel.from_xml_string(cell_mjcf(cfg, gripper))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.names = tuple(o.name for o in OBJECTS)
        self._obj_qadr = np.array(
            [m.jnt_qposadr[m.body_jntadr[m.body(f"obj{i}").id]] for i in range(len(OBJECTS))]
        )
        self._arm_qadr = np.array([m.jnt_qposadr[m.joint(f"joint{i + 1}").id] for i in range(6)])
        self._arm_dadr = np.array([m.jnt_dofadr[m.joint(f"joint{i + 1}").id] for i in range(6)])
        self._g_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("gx", "gy", "gz", "gyaw")])
        self._finger_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("fl", "fr")])
        self._act = {n: m.actuator(n).id for n in ("ax", "ay", "az", "ayaw", "afl", "afr")}
        self.q_arm = np.asarray(cfg.standby_q, np.float64)
        self.finger = 0.0  # each finger's commanded travel from open [m]
        self.placed: dict[str, tuple] = {}
        self._camera = None

    # --- layouts --------------------------------------------------------------------------
    def place(self, poses: dict[str, tuple]) -> None:
        """Lay the named objects at ``poses`` (name -> (x, y, yaw) [m, m, rad] on the table),
        park the rest out of view, put the arm at standby with the jaw open, and let them settle
        for 0.2 s."""
        unknown = [n for n in poses if n not in self.names]
        if unknown:
            raise ValueError(f"poses: unknown objects {unknown}; the cell has {list(self.names)}")
        mujoco.mj_resetData(self.model, self.data)
        for i, obj in enumerate(OBJECTS):
            adr = self._obj_qadr[i]
            if obj.name in poses:
                p = np.asarray(poses[obj.name], np.float64)
                if p.shape != (3,) or not np.all(np.isfinite(p)):
                    raise ValueError(f"poses[{obj.name!r}] must be a finite (x, y, yaw)")
                x, y, yaw = p
                quat = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
                self.data.qpos[adr : adr + 7] = [x, y, obj.half_height + 1e-4, *quat]
            else:  # on the table far behind the robot, out of view (below a plane it would
                # be pushed out violently)
                self.data.qpos[adr : adr + 7] = [-2.0 - 0.3 * i, 0.0, obj.half_height, 1, 0, 0, 0]
        self.placed = {n: tuple(map(float, poses[n])) for n in poses}
        self.finger = 0.0
        q = np.asarray(self.cfg.standby_q, np.float64)
        self._set_arm(q, self._gripper_targets(q), snap=True)
        self.settle(0.2)

    def random_layout(self, rng: np.random.Generator, parts: int, distractors: int) -> dict:
        """Non-overlapping random poses for ``parts`` of PARTS in the placement sector, each
        part's grasp point within ``grasp_r`` of the base axis, then ``distractors`` of
        DISTRACTORS anywhere on the table where the camera sees all of them (the sector alone
        has room for few of them beside the parts). Rejection sampling: an object that finds
        no room after 200 draws is left out."""
        if not (0 <= int(parts) <= len(PART_NAMES) and 0 <= int(distractors) <= len(DISTRACTORS)):
            raise ValueError(f"parts must be 0..{len(PART_NAMES)} and distractors 0.."
                             f"{len(DISTRACTORS)}, got {parts} and {distractors}")  # fmt: skip
        names = list(rng.choice(PART_NAMES, parts, replace=False))
        names += list(rng.choice([o.name for o in DISTRACTORS], distractors, replace=False))
        radius = {o.name: o.radius for o in OBJECTS}
        lo, hi = self.cfg.place_r
        g_lo, g_hi = self.cfg.grasp_r
        poses, centres = {}, []
        ring = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        ring = np.c_[np.cos(ring), np.sin(ring), np.zeros_like(ring)]
        size = np.asarray(self.cfg.camera_size, np.float64)
        for n in names:
            for _ in range(200):
                if n in PART_NAMES:
                    r = rng.uniform(lo, hi)
                    a = rng.uniform(-self.cfg.place_angle, self.cfg.place_angle)
                    xy = np.array([r * np.cos(a), r * np.sin(a)])
                else:  # its bounding circle inside the image
                    xy = rng.uniform((0.0, -0.7), (0.7, 0.7))
                    uv = self.project([*xy, 0.0] + radius[n] * ring)
                    if not np.all((uv >= 0) & (uv < size)):
                        continue
                yaw = float(rng.uniform(-np.pi, np.pi))
                if n in PART_NAMES:
                    c, s_ = np.cos(yaw), np.sin(yaw)
                    R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
                    g = grasp_of(n, label_centres(OBJECTS[self.names.index(n)], [*xy, 0.0], R))
                    if not g_lo <= np.hypot(*g.position_m[:2]) <= g_hi:
                        continue
                if all(np.hypot(*(xy - c)) > radius[n] + rc + 0.01 for c, rc in centres):
                    centres.append((xy, radius[n]))
                    poses[n] = (float(xy[0]), float(xy[1]), yaw)
                    break
        return poses

    def object_pose(self, name: str) -> np.ndarray:
        """(7,) position [m] and wxyz quaternion of object ``name``."""
        i = self.names.index(name)
        return self.data.qpos[self._obj_qadr[i] : self._obj_qadr[i] + 7].copy()

    # --- motion ---------------------------------------------------------------------------
    def tcp_pose(self, q_arm) -> np.ndarray:
        """(4, 4) base->TCP pose of the e.DO at joints ``q_arm`` (jg.fk, float64)."""
        return np.asarray(jg.fk(self.chain, np.asarray(q_arm, np.float64)), np.float64)

    def _gripper_targets(self, q_arm) -> np.ndarray:
        """(..., 4) (x, y, z, yaw) of the gripper body for the TCP at joints ``q_arm`` (..., 6):
        the pads' centre at the TCP, the fingers' axis (the body's y) along the TCP's y axis,
        projected on the table."""
        T = self.tcp_pose(q_arm)
        y_tcp = T[..., :3, 1]
        yaw = np.arctan2(-y_tcp[..., 0], y_tcp[..., 1])
        return np.concatenate([T[..., :3, 3], yaw[..., None]], axis=-1)

    def _check_q(self, q_arm) -> np.ndarray:
        q = np.asarray(q_arm, np.float64)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_arm must be finite (6,) joint angles [rad], got {q!r}")
        return q

    def _set_arm(self, q_arm, g: np.ndarray, snap: bool = False) -> None:
        """The arm at ``q_arm``, the gripper's targets at ``g`` (``_gripper_targets``)."""
        self.q_arm = q_arm
        g = g.copy()
        if snap:  # the gripper jumps there too (between requests, nothing held)
            self.data.qpos[self._g_qadr] = g
            self.data.qvel[:] = 0.0
        # the yaw unwrapped to the gripper's current angle: its hinge has no limit
        yaw_now = self.data.qpos[self._g_qadr[3]]
        g[3] = yaw_now + (g[3] - yaw_now + np.pi) % (2 * np.pi) - np.pi
        self.data.qpos[self._arm_qadr] = self.q_arm
        self.data.qvel[self._arm_dadr] = 0.0
        for k, name in enumerate(("ax", "ay", "az", "ayaw")):
            self.data.ctrl[self._act[name]] = g[k]
        self.data.ctrl[self._act["afl"]] = self.data.ctrl[self._act["afr"]] = self.finger

    def step_to(self, q_arm, duration: float, finger: float | None = None, frames=None) -> None:
        """Move the arm's joints along a straight line in joint space from where they are to
        ``q_arm`` over ``duration`` seconds (a smooth start and stop: the path parameter
        3 s^2 - 2 s^3 of the time fraction s, as a robot's controller ramps a move), the
        gripper following the TCP; ``finger`` ramps each finger's travel target [m] (0 =
        open; beyond the contact it squeezes) over the same time. ``frames(t)``, if given, is
        called after each physics step with the time since the start."""
        q0, q1 = self.q_arm.copy(), self._check_q(q_arm)
        if not (np.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be a finite number of seconds >= 0, got {duration}")
        f0 = self.finger
        f1 = f0 if finger is None else float(finger)
        n = max(1, round(duration / self.model.opt.timestep))
        tau = np.arange(1, n + 1) / n
        path_s = 3 * tau**2 - 2 * tau**3
        Q = q0 + path_s[:, None] * (q1 - q0)  # (n, 6)
        G = self._gripper_targets(Q)  # one batched FK for the whole move
        for k in range(n):
            self.finger = f0 + path_s[k] * (f1 - f0)
            self._set_arm(Q[k], G[k])
            mujoco.mj_step(self.model, self.data)
            self.data.qpos[self._arm_qadr] = self.q_arm  # kinematic: undo gravity's pull
            self.data.qvel[self._arm_dadr] = 0.0
            if frames is not None:
                frames((k + 1) * self.model.opt.timestep)

    def grasp_and_hand_over(self, part: str, q_reach, q_grasp, q_lift, q_handover,
                            frames=None, watch=None) -> Handover:  # fmt: skip
        """Paper D's sequence from standby, each waypoint an arm configuration (6,): to the
        reaching pose 100 mm above (1.5 s), down to the grasp (1 s; ``frames(t)`` called at
        every physics step of the descent), close (0.6 s), lift (0.8 s), carry to the handover
        pose (CARRY_S) and hold (0.5 s). ``watch(phase, t)``, if given, is called at every
        physics step of every phase (``PHASES``; t since the phase's start), e.g. to record."""
        if part not in self.placed:
            raise ValueError(f"part {part!r} is not on the table (placed: {sorted(self.placed)})")
        for q in (q_reach, q_grasp, q_lift, q_handover):
            self._check_q(q)  # before any motion

        def each_step(phase, also=None):
            if watch is None:
                return also
            return lambda t: (also is not None and also(t), watch(phase, t))

        self.step_to(q_reach, 1.5, frames=each_step("reach"))
        self.step_to(q_grasp, 1.0, frames=each_step("descend", frames))
        self.step_to(q_grasp, 0.6, finger=0.5 * self.gripper.max_opening + 0.02,
                     frames=each_step("close"))  # fmt: skip
        # the part's material point at the TCP when the jaw has closed: what the lift raises
        # (the part's centre need not rise with it: a ring taken by its rim hangs from it)
        p_grasp = self.tcp_pose(self.q_arm)[:3, 3]
        p_local = self._to_object(part, p_grasp)
        self.step_to(q_lift, 0.8, frames=each_step("lift"))
        lift = float(self._from_object(part, p_local)[2] - p_grasp[2])
        self.step_to(q_handover, CARRY_S, frames=each_step("carry"))
        self.step_to(self.q_arm, 0.5, frames=each_step("hold"))
        dist = float(np.linalg.norm(self._from_object(part, p_local)
                                    - self.tcp_pose(self.q_arm)[:3, 3]))  # fmt: skip
        held = self.pads_touch(part)
        return Handover(lift, lift > LIFTED_M, bool(held and lift > LIFTED_M), self.opening(),
                        dist)  # fmt: skip

    def pads_touch(self, name: str) -> bool:
        """Whether object ``name`` is in contact with both finger pads (held by the jaw)."""
        m, d = self.model, self.data
        body = m.body(f"obj{self.names.index(name)}").id
        pads = {m.geom("pad_l").id: False, m.geom("pad_r").id: False}
        for c in d.contact[: d.ncon]:
            for g_pad, g_obj in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if g_pad in pads and m.geom_bodyid[g_obj] == body and c.dist < 1e-3:
                    pads[g_pad] = True
        return all(pads.values())

    def object_frame(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), position (3,)) of object ``name``."""
        pose = self.object_pose(name)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, pose[3:])
        return R.reshape(3, 3), pose[:3]

    def _to_object(self, name: str, p_world) -> np.ndarray:
        R, c = self.object_frame(name)
        return R.T @ (np.asarray(p_world) - c)

    def _from_object(self, name: str, p_local) -> np.ndarray:
        R, c = self.object_frame(name)
        return c + R @ p_local

    def settle(self, seconds: float) -> None:
        """Let the physics run with the arm and the jaw where they are."""
        self.step_to(self.q_arm, seconds)

    def opening(self) -> float:
        """The jaw's opening between the pads' faces [m]."""
        return float(self.gripper.max_opening - self.data.qpos[self._finger_qadr].sum())

    # --- the camera -----------------------------------------------------------------------
    @property
    def pinhole(self) -> PinholeCamera:
        """The camera's intrinsics (square pixels, principal point at the image centre)."""
        w, h = self.cfg.camera_size
        f = (h / 2) / np.tan(np.radians(camera_fovy_deg(self.cfg)) / 2)
        return PinholeCamera(w, h, float(f), float(f), (w - 1) / 2, (h - 1) / 2)

    def T_world_cam(self) -> np.ndarray:
        """(4, 4) pose of the camera in the world, OpenCV axes (x right, y down, z forward)."""
        cam = self.model.camera("cell_camera")
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)  # cameras are placed here, not by kinematics
        R = self.data.cam_xmat[cam.id].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, self.data.cam_xpos[cam.id]
        return T

    def project(self, p_world) -> np.ndarray:
        """(..., 3) world points [m] -> (..., 2) pixels (u, v) of the cell's camera."""
        T = np.linalg.inv(self.T_world_cam())
        p = np.asarray(p_world, np.float64) @ T[:3, :3].T + T[:3, 3]
        k = self.pinhole
        return np.stack([k.cx + k.fx * p[..., 0] / p[..., 2],
                         k.cy + k.fy * p[..., 1] / p[..., 2]], axis=-1)  # fmt: skip

    # --- calibration (paper D: a homography from four marked table points) -----------------
    def mark_pixels(self) -> np.ndarray:
        """(4, 2) pixels of the calibration marks' centres: the centroids of their pixels in a
        segmentation render (what a user clicking on them finds, to a fraction of a pixel)."""
        seg = self.render(segmentation=True)
        out = []
        for k in range(len(self.cfg.marks)):
            vv, uu = np.nonzero(seg == self.model.geom(f"mark{k}").id)
            if len(uu) < 4:
                raise RuntimeError(f"calibration mark {k} is not in the camera's view")
            out.append([uu.mean(), vv.mean()])
        return np.asarray(out)

    def calibrate(self, noise_px: float = 0.0, rng: np.random.Generator | None = None):
        """The image -> table homography (3, 3) fitted on the four marks (pixels from
        ``mark_pixels``, plus Gaussian noise of ``noise_px`` [px] where given)."""
        from jaxgrasp.perception.camera import homography

        uv = self.mark_pixels()
        if noise_px > 0:
            uv = uv + (rng or np.random.default_rng(0)).normal(0.0, noise_px, uv.shape)
        return homography(uv, np.asarray(self.cfg.marks, np.float64))

    def table_error(self, H, spacing_m: float = 0.01) -> dict:
        """How far the homography ``H`` maps the camera's pixels of table points from the
        points (the camera's exact projection, ``project``), over a grid covering the marks'
        hull: {"mean_m", "max_m", "n"}."""
        from jaxgrasp.perception.camera import apply_homography

        marks = np.asarray(self.cfg.marks, np.float64)
        lo, hi = marks.min(0), marks.max(0)
        gx, gy = (np.arange(lo[i], hi[i] + 1e-9, spacing_m) for i in range(2))
        xy = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
        err = np.linalg.norm(apply_homography(H, self.project(np.c_[xy, np.zeros(len(xy))])) - xy,
                             axis=1)  # fmt: skip
        return {"mean_m": float(err.mean()), "max_m": float(err.max()), "n": int(len(xy))}

    def render(self, segmentation: bool = False) -> np.ndarray:
        """The camera's image, (H, W, 3) uint8, or with ``segmentation`` the (H, W) geom ids
        (-1: background)."""
        if self._camera is None:
            w, h = self.cfg.camera_size
            self._camera = mujoco.Renderer(self.model, h, w)
        r = self._camera
        if segmentation:
            r.enable_segmentation_rendering()
        mujoco.mj_forward(self.model, self.data)
        r.update_scene(self.data, camera="cell_camera")
        img = r.render()
        if segmentation:
            r.disable_segmentation_rendering()
            return img[..., 0].copy()
        return img

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
