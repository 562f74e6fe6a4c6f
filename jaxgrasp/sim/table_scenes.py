"""Tabletop scenes seen by a fixed overhead camera, for the detection datasets of paper B (four
objects on the FANUC's table, Cognex camera above the workspace) and paper D (five assembly
parts and tools beside the e.DO, an RGB camera over the table).

Objects lie on the table at random, non-overlapping positions and yaws (no physics: they are
placed, not dropped). Each object is a compound of MuJoCo primitives (``clutter_objects.Part``);
each part carries the label it is annotated with, so that a tool's handle and shank can be
separate classes as paper D labels them. A fixed camera looks straight down at the table centre.

Sizes [m]. Paper B's four objects are those of the lfd-grasp cell (configs/lfd_grasp.yaml);
paper D's parts are our primitive versions of its bearing cap, sheave, belt, screwdriver and
ratchet (the paper gives no dimensions).
"""

from __future__ import annotations

import colorsys
import dataclasses
from typing import NamedTuple

import mujoco
import numpy as np

from jaxgrasp.perception.camera import PinholeCamera
from jaxgrasp.sim import detection_data as dd
from jaxgrasp.sim.clutter_objects import Part
from jaxgrasp.sim.mjcf import format_numbers as nums

_H = np.pi / 2


@dataclasses.dataclass(frozen=True)
class LabelledObject:
    """An object of a table scene: its parts (object frame, z up, origin at the footprint's
    centre), the class each part is annotated as, its half height and footprint radius [m]."""

    name: str
    parts: tuple
    labels: tuple
    half_height: float
    radius: float  # of the circle that holds its footprint (placement keeps these apart)

    def __post_init__(self):
        if len(self.parts) != len(self.labels):
            raise ValueError(f"{self.name}: one label per part, got {len(self.labels)}")


def _ring(radius: float, tube: float, n: int = 16) -> tuple:
    half = radius * np.sin(np.pi / n)
    return tuple(Part("capsule", (tube, half), (radius * np.cos(a), radius * np.sin(a), 0.0),
                      yaw=float(a + _H), pitch=_H)
                 for a in (2 * np.pi * k / n for k in range(n)))  # fmt: skip


def _single(name, part, half_height, radius):
    return LabelledObject(name, (part,), (name,), half_height, radius)


PAPER_B = (
    _single("cylinder", Part("cylinder", (0.025, 0.04)), 0.04, 0.026),
    _single("rectangle", Part("box", (0.05, 0.02, 0.015)), 0.015, 0.054),
    _single("round", Part("cylinder", (0.035, 0.012)), 0.012, 0.036),
    _single("square", Part("box", (0.03, 0.03, 0.015)), 0.015, 0.043),
)

_BELT = _ring(0.055, 0.004)
_SHEAVE = (*_ring(0.04, 0.007, 14), Part("cylinder", (0.028, 0.006), (0, 0, -0.001)),
           Part("cylinder", (0.012, 0.01)))  # fmt: skip
PAPER_D = (
    LabelledObject(
        "bearing_cap",
        (
            Part("cylinder", (0.04, 0.008), (0, 0, -0.008)),
            Part("cylinder", (0.022, 0.008), (0, 0, 0.008)),
        ),
        ("bearing_cap",) * 2,
        0.016,
        0.041,
    ),  # fmt: skip
    LabelledObject("sheave", _SHEAVE, ("sheave",) * len(_SHEAVE), 0.01, 0.048),
    LabelledObject("belt", _BELT, ("belt",) * len(_BELT), 0.004, 0.06),
    LabelledObject(
        "screwdriver",
        (
            Part("capsule", (0.014, 0.04), (-0.05, 0, 0), pitch=_H),
            Part("capsule", (0.004, 0.06), (0.05, 0, -0.01), pitch=_H),
        ),
        ("screwdriver_handle", "screwdriver_shank"),
        0.014,
        0.115,
    ),  # fmt: skip
    LabelledObject(
        "ratchet",
        (
            Part("box", (0.05, 0.011, 0.007), (-0.045, 0, 0)),
            Part("box", (0.035, 0.008, 0.005), (0.04, 0, -0.002)),
            Part("cylinder", (0.02, 0.008), (0.085, 0, 0)),
        ),
        ("ratchet_handle", "ratchet_shank", "ratchet_shank"),
        0.008,
        0.11,
    ),  # fmt: skip
)


def class_names(objects) -> tuple[str, ...]:
    """The annotation classes of a catalogue, in first-seen order."""
    return tuple(dict.fromkeys(label for o in objects for label in o.labels))


def _part_xml(name: str, material: str, p: Part) -> str:
    return (f'<geom name="{name}" type="{p.shape}" size="{nums(p.size)}" pos="{nums(p.pos)}" '
            f'quat="{nums(p.quat)}" material="{material}"/>')  # fmt: skip


def table_mjcf(objects, width: int, height: int, fovy_deg: float) -> str:
    """MJCF of a table top (plane), the objects (each on a free joint, parked below the table
    until placed) and an overhead camera ``top`` of the given resolution and vertical FoV."""
    assets = ['<material name="table_mat" rgba=".5 .5 .5 1" specular="0.1"/>']
    bodies = [
        '<light name="key" pos="0 0 1.6" dir="0 0 -1" castshadow="true" diffuse=".7 .7 .7"/>',
        '<light name="fill" pos="0.5 0.5 1.5" dir="-0.3 -0.3 -1" castshadow="false" '
        'diffuse=".25 .25 .25"/>',
        '<geom name="table" type="plane" size="1 1 0.01" material="table_mat"/>',
        f'<camera name="top" pos="0 0 0.7" fovy="{float(fovy_deg)!r}" '
        f'resolution="{width} {height}"/>',
    ]
    for i, o in enumerate(objects):
        assets.append(f'<material name="obj{i}_mat" rgba=".7 .3 .2 1" specular="0.3"/>')
        geoms = "".join(_part_xml(f"obj{i}_p{k}", f"obj{i}_mat", p) for k, p in enumerate(o.parts))
        bodies.append(f'<body name="obj{i}" pos="0 0 -1"><freejoint/>{geoms}</body>')
    return (
        '<mujoco model="table_scene">\n'
        f'  <visual><global offwidth="{width}" offheight="{height}"/>'
        '<quality shadowsize="2048"/><headlight ambient=".3 .3 .3" diffuse=".2 .2 .2"/></visual>\n'
        "  <asset>\n    " + "\n    ".join(assets) + "\n  </asset>\n"
        "  <worldbody>\n    " + "\n    ".join(bodies) + "\n  </worldbody>\n</mujoco>\n"
    )


@dataclasses.dataclass(frozen=True)
class TopCamera:
    """The overhead camera of one image: position (3,) [m, table frame: z up, origin at the
    table centre], yaw about the vertical [rad] and its pinhole model. It looks straight down:
    image x along the camera's x (the table's x at yaw 0), image y along its -y."""

    position_m: np.ndarray
    yaw_rad: float
    pinhole: PinholeCamera

    def table_point(self, uv, z_m) -> np.ndarray:
        """(..., 2) pixels -> (..., 3) points [m] of the horizontal plane at height ``z_m``
        (scalar or (...)) that they see."""
        uv = np.asarray(uv, np.float64)
        if uv.shape[-1:] != (2,) or not np.all(np.isfinite(uv)):
            raise ValueError(f"uv must be finite pixels of shape (..., 2), got shape {uv.shape}")
        depth = self.position_m[2] - np.broadcast_to(np.asarray(z_m, np.float64), uv.shape[:-1])
        if np.any(depth <= 0):
            raise ValueError("z_m must lie below the camera")
        p = self.pinhole.backproject(uv, depth)  # optical frame: x right, y down, z forward
        x_cam, y_cam = p[..., 0], -p[..., 1]  # the MuJoCo camera frame: y up, looking along -z
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        x = self.position_m[0] + c * x_cam - s * y_cam
        y = self.position_m[1] + s * x_cam + c * y_cam
        return np.stack([x, y, self.position_m[2] - depth], axis=-1)

    def pixel(self, p_m) -> np.ndarray:
        """The inverse of ``table_point``: (..., 3) points [m] -> (..., 2) pixels (u, v)."""
        p = np.asarray(p_m, np.float64)
        d = p[..., :2] - self.position_m[:2]
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        x_cam, y_cam = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
        depth = self.position_m[2] - p[..., 2]
        u = self.pinhole.cx + self.pinhole.fx * x_cam / depth
        v = self.pinhole.cy - self.pinhole.fy * y_cam / depth
        return np.stack([u, v], axis=-1)


class TableView(NamedTuple):
    """One rendered image: rgb (H, W, 3) uint8, its annotation dicts (COCO, with masks) and
    the camera that took it."""

    rgb: np.ndarray
    annotations: list
    camera: TopCamera


class TableRenderer:
    """Renders randomised overhead images of a table scene with their instance annotations
    (the interface of ``detection_data.TrayRenderer``: ``sample(rng, r)``, ``class_names``).

    Args:
      objects: the catalogue (``PAPER_B``, ``PAPER_D`` or your own LabelledObjects).
      workspace_half_m: objects are placed inside this square around the table centre.
      camera_height_m: (lo, hi) camera height above the table [m].
      width, height, dfov_deg: the camera image and diagonal field of view.
      min_visible_px: labels with fewer visible pixels are not annotated.
    """

    def __init__(self, objects, *, workspace_half_m: float = 0.2, camera_height_m=(0.6, 0.7),
                 width: int = 640, height: int = 480, dfov_deg: float = 60.0,
                 min_visible_px: int = 40):  # fmt: skip
        self.objects = tuple(objects)
        if not self.objects or not all(isinstance(o, LabelledObject) for o in self.objects):
            raise ValueError("objects must be a non-empty sequence of LabelledObject")
        self.class_names = class_names(self.objects)
        self.workspace_half_m, self.camera_height_m = float(workspace_half_m), camera_height_m
        diag = np.hypot(width, height)
        fovy = 2 * np.degrees(np.arctan(np.tan(np.radians(dfov_deg) / 2) * height / diag))
        self.model = mujoco.MjModel.from_xml_string(table_mjcf(self.objects, width, height, fovy))
        self.data = mujoco.MjData(self.model)
        self.min_visible_px = int(min_visible_px)
        m = self.model
        self._renderer = mujoco.Renderer(m, height, width)
        self._cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "top")
        self._key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_LIGHT, "key")
        self._table_mat = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "table_mat")
        self._diffuse0 = m.light_diffuse.copy()
        # geom id -> (object index, label index); -1 for the table
        self._geom_label = np.full((m.ngeom + 1, 2), -1, np.int64)
        for i, o in enumerate(self.objects):
            for k, label in enumerate(o.labels):
                g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"obj{i}_p{k}")
                self._geom_label[g] = (i, self.class_names.index(label))

    def _place(self, rng: np.random.Generator, n: int, fixed: dict | None = None) -> list[int]:
        """Place the objects of ``fixed`` (index -> (x, y, yaw) [m, rad]) there and n others
        at random, apart from each other and from the fixed ones; returns the indices placed."""
        fixed = fixed or {}
        rest = [i for i in range(len(self.objects)) if i not in fixed]
        n = min(n, len(rest))
        chosen = sorted(rng.choice(rest, n, replace=False).tolist())
        poses = {i: (np.asarray(p[:2], float), float(p[2])) for i, p in fixed.items()}
        centres = [(xy, self.objects[i].radius) for i, (xy, _) in poses.items()]
        w = self.workspace_half_m
        for i in chosen:
            r = self.objects[i].radius
            for _ in range(200):  # rejection sampling; an object that finds no room stays out
                xy = rng.uniform(-w + r, w - r, 2)
                if all(np.hypot(*(xy - c)) > r + rc + 0.005 for c, rc in centres):
                    break
            else:
                continue
            centres.append((xy, r))
            poses[i] = (xy, None)
        for i in sorted(poses):  # yaws after positions, in index order
            if poses[i][1] is None:
                poses[i] = (poses[i][0], rng.uniform(-np.pi, np.pi))
        self.data.qpos[:] = 0.0
        for i in range(len(self.objects)):
            adr = self.model.jnt_qposadr[self.model.body_jntadr[self.model.body(f"obj{i}").id]]
            if i in poses:
                xy, yaw = poses[i]
                pos = [*xy, self.objects[i].half_height]
                quat = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            else:
                pos, quat = [0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0]
            self.data.qpos[adr : adr + 7] = [*pos, *quat]
        mujoco.mj_forward(self.model, self.data)
        return sorted(poses)

    def sample(self, rng: np.random.Generator, r) -> tuple:
        """One image: (rgb (H, W, 3) uint8, [annotation dicts]) as ``TrayRenderer.sample``; one
        annotation per (object, label) with enough visible pixels."""
        N = len(self.objects)  # r.objects, capped at the catalogue's size
        lo, hi = r.objects
        placed = self._place(rng, int(rng.integers(min(lo, N), min(hi, N) + 1)))
        view = self._shoot(rng, r, placed)
        return view.rgb, view.annotations

    def view(self, rng: np.random.Generator, r, poses: dict, others: int = 0) -> TableView:
        """One image of the named objects at ``poses`` (name -> (x, y, yaw) [m, rad] on the
        table) and ``others`` more at random, under randomisation ``r``: a ``TableView`` with
        the camera it was taken with (what a calibrated cell knows)."""
        names = [o.name for o in self.objects]
        fixed = {}
        for name, pose in poses.items():
            if name not in names:
                raise ValueError(f"poses: unknown object {name!r}; the catalogue has {names}")
            p = np.asarray(pose, float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"poses[{name!r}] must be a finite (x, y, yaw), got {pose!r}")
            fixed[names.index(name)] = p
        if int(others) < 0:
            raise ValueError(f"others must be >= 0, got {others}")
        return self._shoot(rng, r, self._place(rng, int(others), fixed))

    def _shoot(self, rng: np.random.Generator, r, placed: list[int]) -> TableView:
        """Colours, lights and camera drawn from ``r``; the image, its annotations, the camera."""
        m = self.model
        lo_h, hi_h = r.hue_deg
        band = (lo_h, hi_h) if lo_h < hi_h else (lo_h, hi_h + 360.0)  # lo > hi: through 360
        for i in range(len(self.objects)):
            h = dd.uniform(rng, band) % 360.0
            rgb = colorsys.hsv_to_rgb(h / 360.0, dd.uniform(rng, r.saturation),
                                      dd.uniform(rng, r.value))  # fmt: skip
            m.mat_rgba[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, f"obj{i}_mat"), :3] = rgb
        m.mat_rgba[self._table_mat, :3] = dd.uniform(rng, r.tray_grey)
        m.light_diffuse[:] = (self._diffuse0 * dd.uniform(rng, r.light_scale)
                              * (1.0 + rng.uniform(-r.light_tint, r.light_tint, 3)))  # fmt: skip
        tilt, az = np.radians(dd.uniform(rng, r.light_tilt_deg)), rng.uniform(-np.pi, np.pi)
        d = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        m.light_dir[self._key], m.light_pos[self._key] = d, -1.6 * d
        # the camera: straight down at the table centre, jittered, any yaw
        xy = rng.uniform(-r.camera_xy_m, r.camera_xy_m, 2)
        yaw = rng.uniform(-r.camera_yaw_rad, r.camera_yaw_rad)
        m.cam_pos[self._cam] = [*xy, dd.uniform(rng, self.camera_height_m)]
        # a MuJoCo camera looks along its -z: the identity looks down; yaw about the axis
        m.cam_quat[self._cam] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        mujoco.mj_forward(m, self.data)
        ren = self._renderer
        ren.update_scene(self.data, camera=self._cam)
        rgb = dd.sensor_noise(rng, ren.render(), r)
        ren.enable_segmentation_rendering()
        ren.update_scene(self.data, camera=self._cam)
        seg = ren.render()[..., 0]
        ren.disable_segmentation_rendering()
        owner = self._geom_label[np.where(seg >= 0, seg, m.ngeom)]  # (H, W, 2)
        anns = []
        for i in placed:
            for c in dict.fromkeys(self.class_names.index(lab) for lab in self.objects[i].labels):
                mask = (owner[..., 0] == i) & (owner[..., 1] == c)
                if int(mask.sum()) >= self.min_visible_px:
                    anns.append(dd.annotation(self.class_names[c], mask))
        H, W = rgb.shape[:2]
        f = (H / 2) / np.tan(np.radians(m.cam_fovy[self._cam]) / 2)
        pinhole = PinholeCamera(W, H, float(f), float(f), (W - 1) / 2, (H - 1) / 2)
        camera = TopCamera(m.cam_pos[self._cam].copy(), float(yaw), pinhole)
        return TableView(rgb, anns, camera)

    def close(self) -> None:
        self._renderer.close()
