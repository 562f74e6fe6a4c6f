"""Renders the scripted demonstrations of ``demo_scripts`` as paper B's overhead camera films
them (thesis Sec. 5.2): the FANUC cell's table with paper B's four objects, the demonstrator's
hand and forearm, and the two stickers paper B puts on the hand and on the manipulated object.

The hand is a kinematic model (no physics: the script says where everything is): a palm box,
two capsule fingers that slide apart to the script's opening, a forearm capsule trailing back
towards the demonstrator, in the demonstrator's skin colour and size. Each video draws its own
lighting (key light direction and strength), table shade, object colours, sensor noise, sleeve
colour and, in some, an occluder (the demonstrator's other arm resting across the view).

Frames are rendered at ``render_px`` and reduced with area averaging to ``side_px`` (what the
recognition network sees). Units: metres, radians; images RGB uint8.
"""

from __future__ import annotations

import colorsys
import dataclasses

import cv2
import mujoco
import numpy as np
from tqdm.auto import tqdm

from jaxgrasp.perception.camera import PinholeCamera
from jaxgrasp.perception.segment import colour_marker
from jaxgrasp.sim import demo_scripts as ds
from jaxgrasp.sim.mjcf import format_numbers as nums
from jaxgrasp.sim.table_scenes import TopCamera

# matte and darker than they look: the cell's lights would wash out a bright sticker
HAND_STICKER_RGB = (0.05, 0.55, 0.12)
OBJECT_STICKER_RGB = (0.6, 0.04, 0.52)
HAND_STICKER_HUE_DEG, OBJECT_STICKER_HUE_DEG = (
    360.0 * colorsys.rgb_to_hsv(*c)[0] for c in (HAND_STICKER_RGB, OBJECT_STICKER_RGB)
)
_AWAY = (3.0, 3.0, -3.0)


def _object_geoms(i: int, o: ds.DemoObject) -> str:
    if o.footprint == "box":
        g = f'type="box" size="{nums((*o.half_xy, o.half_height))}"'
    else:
        g = f'type="cylinder" size="{nums((o.half_xy[0], o.half_height))}"'
    sticker = (
        f'<geom name="obj{i}_sticker" type="cylinder" size="0.009 0.0005" '
        f'pos="0 0 {o.half_height + 0.0005!r}" material="obj{i}_sticker_mat"/>'
    )
    return f'<geom name="obj{i}" {g} material="obj{i}_mat"/>{sticker}'


def demo_mjcf(objects, render_px: int, fovy_deg: float, camera_height_m: float) -> str:
    """MJCF of the cell: table, objects and hand as mocap bodies (the fingers on slide joints
    along the hand's x), the occluder arm, lights and the overhead camera ``top``."""
    assets = [
        '<material name="table_mat" rgba=".5 .5 .5 1" specular="0.1"/>',
        '<material name="skin" rgba=".8 .6 .5 1" specular="0.2"/>',
        '<material name="sleeve" rgba=".2 .2 .6 1" specular="0.05"/>',
        f'<material name="hand_sticker_mat" rgba="{nums(HAND_STICKER_RGB)} 1" specular="0" '
        'shininess="0"/>',
    ]
    bodies = [
        '<light name="key" pos="0 0 1.8" dir="0 0 -1" castshadow="true" diffuse=".7 .7 .7"/>',
        '<light name="fill" pos="0.6 0.6 1.5" dir="-0.3 -0.3 -1" castshadow="false" '
        'diffuse=".25 .25 .25"/>',
        '<geom name="table" type="plane" size="1 1 0.01" material="table_mat"/>',
        f'<camera name="top" pos="0 0 {camera_height_m!r}" fovy="{float(fovy_deg)!r}" '
        f'resolution="{render_px} {render_px}"/>',
    ]
    for i, o in enumerate(objects):
        assets.append(f'<material name="obj{i}_mat" rgba=".7 .3 .2 1" specular="0.3"/>')
        assets.append(
            f'<material name="obj{i}_sticker_mat" rgba="{nums(OBJECT_STICKER_RGB)} 0" '
            'specular="0" shininess="0"/>'
        )
        bodies.append(
            f'<body name="obj{i}" mocap="true" pos="{nums(_AWAY)}">{_object_geoms(i, o)}</body>'
        )
    # hand frame: origin at the TCP, x the closing axis, y forward (away from the person), z up
    finger = '<geom type="capsule" fromto="0 -0.04 0.03 0 0 0" size="0.008" material="skin"/>'
    bodies.append(
        '<body name="hand" mocap="true" pos="0 0 0.5">'
        '<geom name="palm" type="box" size="0.04 0.035 0.013" pos="0 -0.07 0.035" material="skin"/>'
        '<geom name="forearm" type="capsule" fromto="0 -0.115 0.035 0 -0.43 0.2" size="0.032" '
        'material="sleeve"/>'
        '<geom name="hand_sticker" type="cylinder" size="0.01 0.0005" pos="0 -0.06 0.0485" '
        'material="hand_sticker_mat"/>'
        f'<body name="finger_l"><joint name="finger_l" type="slide" axis="1 0 0"/>{finger}</body>'
        f'<body name="finger_r"><joint name="finger_r" type="slide" axis="1 0 0"/>{finger}</body>'
        "</body>"
    )
    bodies.append(
        f'<body name="occluder" mocap="true" pos="{nums(_AWAY)}">'
        '<geom type="capsule" fromto="-0.25 0 0 0.25 0 0" size="0.035" '
        'material="sleeve"/></body>'
    )
    return (
        '<mujoco model="demo_cell">\n'
        f'  <visual><global offwidth="{render_px}" offheight="{render_px}"/>'
        '<quality shadowsize="256"/><headlight ambient=".3 .3 .3" diffuse=".2 .2 .2"/></visual>\n'
        "  <asset>\n    " + "\n    ".join(assets) + "\n  </asset>\n"
        "  <worldbody>\n    " + "\n    ".join(bodies) + "\n  </worldbody>\n</mujoco>\n"
    )


def _hue_away(rng: np.random.Generator, margin_deg: float = 40.0) -> float:
    """A hue in [0, 1) at least ``margin_deg`` from both stickers' (a sticker must be the only
    thing of its colour, as it is in paper B's cell)."""
    while True:
        h = rng.uniform(0.0, 360.0)
        if all(
            abs((h - s + 180) % 360 - 180) >= margin_deg
            for s in (HAND_STICKER_HUE_DEG, OBJECT_STICKER_HUE_DEG)
        ):
            return h / 360.0


def _quat_yaw(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@dataclasses.dataclass(frozen=True)
class DemoVideo:
    """A rendered demonstration: frames (T, S, S, 3) uint8 at the network's side; labels (T,)
    int8: the script's primitives, idle wherever the hand is out of view (paper B's definition
    of idle; the hand's sticker, on the palm's centre, decides); hand_px
    (T, 2): the hand sticker's true centre in those frames [px] (NaN where out of view);
    tracks (T, 4): the hand's and the object's sticker as ``perception.colour_marker`` finds
    them in the rendered frames, in the same pixels (NaN where not found); the script it
    shows; the camera (for ``TopCamera.table_point`` at ``render_px``)."""

    frames: np.ndarray
    labels: np.ndarray
    hand_px: np.ndarray
    tracks: np.ndarray
    script: ds.DemoScript
    camera: TopCamera


class DemoRenderer:
    """Renders demonstration scripts (one MuJoCo model for all of them).

    Args:
      objects: the table's objects (``demo_scripts.PAPER_B_OBJECTS``).
      side_px: the side of the returned frames; render_px: the side they are rendered at.
      camera_height_m, view_half_m: the camera looks straight down at the table centre from
        this height and sees a square of this half side on the table.
    """

    def __init__(
        self,
        objects=ds.PAPER_B_OBJECTS,
        *,
        side_px: int = 64,
        render_px: int = 128,
        camera_height_m: float = 0.9,
        view_half_m: float = 0.3,
    ):
        if side_px < 8 or render_px < side_px:
            raise ValueError(f"need 8 <= side_px <= render_px, got {side_px}, {render_px}")
        self.objects, self.side_px, self.render_px = tuple(objects), int(side_px), int(render_px)
        fovy = 2 * np.degrees(np.arctan(view_half_m / camera_height_m))
        self.model = mujoco.MjModel.from_xml_string(
            demo_mjcf(self.objects, self.render_px, fovy, camera_height_m)
        )
        m = self.model
        self.data = mujoco.MjData(m)
        self._renderer = mujoco.Renderer(m, self.render_px, self.render_px)
        self._cam = m.camera("top").id
        self._key = m.light("key").id
        self._diffuse0 = m.light_diffuse.copy()
        self._mocap = {
            n: m.body_mocapid[m.body(n).id]
            for n in ["hand", "occluder", *(f"obj{i}" for i in range(len(self.objects)))]
        }
        self._fingers = [m.jnt_qposadr[m.joint(n).id] for n in ("finger_l", "finger_r")]
        f = (self.render_px / 2) / np.tan(np.radians(fovy) / 2)
        c = (self.render_px - 1) / 2
        self.camera = TopCamera(
            np.array([0.0, 0.0, camera_height_m]),
            0.0,
            PinholeCamera(self.render_px, self.render_px, f, f, c, c),
        )
        self._palm_sticker_local = np.array([0.0, -0.06, 0.0485])

    def _style(self, rng: np.random.Generator, script: ds.DemoScript) -> None:
        """The video's lighting, colours, hand size and occluder."""
        m, d = self.model, ds.DEMONSTRATORS[script.demonstrator]
        for i in range(len(self.objects)):
            rgb = colorsys.hsv_to_rgb(_hue_away(rng), rng.uniform(0.4, 0.9), rng.uniform(0.4, 0.9))
            m.mat_rgba[m.material(f"obj{i}_mat").id, :3] = rgb
            m.mat_rgba[m.material(f"obj{i}_sticker_mat").id, 3] = float(i == script.target)
        m.mat_rgba[m.material("table_mat").id, :3] = rng.uniform(0.35, 0.6) * (
            1 + rng.uniform(-0.08, 0.08, 3)
        )
        m.mat_rgba[m.material("skin").id, :3] = np.clip(
            np.asarray(d.skin_rgb) * rng.uniform(0.92, 1.08), 0, 1
        )
        # clothes change from one session to the next: the sleeve's colour is the video's
        m.mat_rgba[m.material("sleeve").id, :3] = colorsys.hsv_to_rgb(
            _hue_away(rng), rng.uniform(0.1, 0.8), rng.uniform(0.15, 0.9)
        )
        m.light_diffuse[:] = self._diffuse0 * rng.uniform(0.7, 1.25)
        tilt, az = np.radians(rng.uniform(0, 35)), rng.uniform(-np.pi, np.pi)
        direction = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        m.light_dir[self._key], m.light_pos[self._key] = direction, -1.8 * direction
        # the hand's size: scale the hand's geoms about the TCP
        if not hasattr(self, "_hand_geoms"):
            hand_bodies = {m.body(n).id for n in ("hand", "finger_l", "finger_r")}
            self._hand_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in hand_bodies]
            self._geom0 = (m.geom_size.copy(), m.geom_pos.copy())
        size0, pos0 = self._geom0
        for g in self._hand_geoms:
            m.geom_size[g] = size0[g] * d.hand_scale
            m.geom_pos[g] = pos0[g] * d.hand_scale
        self._scale = d.hand_scale
        occ = self._mocap["occluder"]
        if rng.uniform() < 0.3:
            edge = rng.choice([-1.0, 1.0])
            self.data.mocap_pos[occ] = [
                edge * rng.uniform(0.24, 0.3),
                rng.uniform(-0.25, 0.25),
                rng.uniform(0.05, 0.15),
            ]
            self.data.mocap_quat[occ] = _quat_yaw(np.pi / 2 + rng.uniform(-0.5, 0.5))
        else:
            self.data.mocap_pos[occ] = _AWAY
        self._noise = rng.uniform(1.0, 4.0)

    def render(
        self, rng: np.random.Generator, script: ds.DemoScript, full_frames: bool = False
    ) -> DemoVideo | tuple[DemoVideo, np.ndarray]:
        """The video of ``script`` (its style drawn from ``rng``). full_frames: also return
        the (T, render_px, render_px, 3) frames as rendered (for trackers at full size)."""
        self._style(rng, script)
        m, data = self.model, self.data
        for i, (x, y, yaw) in enumerate(script.layout):
            data.mocap_pos[self._mocap[f"obj{i}"]] = [x, y, self.objects[i].half_height]
            data.mocap_quat[self._mocap[f"obj{i}"]] = _quat_yaw(yaw)
        tgt, hand = self._mocap[f"obj{script.target}"], self._mocap["hand"]
        T, S = len(script.labels), self.side_px
        frames = np.empty((T, S, S, 3), np.uint8)
        full = np.empty((T, self.render_px, self.render_px, 3), np.uint8) if full_frames else None
        hand_px = np.full((T, 2), np.nan)
        tracks = np.full((T, 4), np.nan)
        k_px = S / self.render_px
        for t in range(T):
            x, y, z, yaw = script.object_pose[t]
            data.mocap_pos[tgt] = [x, y, z]
            data.mocap_quat[tgt] = _quat_yaw(yaw)
            data.mocap_pos[hand] = script.tcp_m[t]
            data.mocap_quat[hand] = _quat_yaw(script.hand_yaw[t])
            # the fingers' inner surfaces at +-grip/2 (capsule radius 8 mm x the hand's scale)
            off = script.grip_m[t] / 2 + 0.008 * self._scale
            data.qpos[self._fingers[0]], data.qpos[self._fingers[1]] = -off, off
            mujoco.mj_forward(m, data)
            self._renderer.update_scene(data, camera=self._cam)
            img = self._renderer.render().astype(np.float32)
            img += rng.normal(0.0, self._noise, img.shape)
            img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
            if full is not None:
                full[t] = img
            frames[t] = cv2.resize(img, (S, S), interpolation=cv2.INTER_AREA)
            for k, hue in enumerate((HAND_STICKER_HUE_DEG, OBJECT_STICKER_HUE_DEG)):
                found = colour_marker(img, hue, min_saturation=0.6, min_value=0.35)
                if found is not None:
                    tracks[t, 2 * k : 2 * k + 2] = (np.asarray(found) + 0.5) * k_px - 0.5
            c, s = np.cos(script.hand_yaw[t]), np.sin(script.hand_yaw[t])
            lx, ly, lz = self._palm_sticker_local * self._scale
            p = script.tcp_m[t] + np.array([c * lx - s * ly, s * lx + c * ly, lz])
            uv = self.camera.pixel(p)
            if np.all((uv >= 0) & (uv <= self.render_px - 1)):
                hand_px[t] = (uv + 0.5) * k_px - 0.5
        labels = np.where(np.isnan(hand_px[:, 0]), ds.IDLE, script.labels).astype(np.int8)
        video = DemoVideo(frames, labels, hand_px, tracks, script, self.camera)
        return (video, full) if full_frames else video

    def close(self) -> None:
        self._renderer.close()


@dataclasses.dataclass(frozen=True)
class DemoSet:
    """Rendered demonstrations, concatenated frame by frame. frames (N, S, S, 3) uint8; labels
    (N,) int8 (``DemoVideo.labels``); hand_px (N, 2) [px at S] (NaN out of view); hand_state
    (N, 3): the TCP's height [m], the fingers' opening [m] and whether the object is held
    (0 / 1); tracks (N, 4): the stickers as found (``DemoVideo.tracks``); start (D + 1,):
    demonstration d's frames are start[d]:start[d + 1]; demonstrator (D,), target (D,), moves
    (D, 3), place_pose (D, 3), seed (D,)."""

    frames: np.ndarray
    labels: np.ndarray
    hand_px: np.ndarray
    hand_state: np.ndarray
    tracks: np.ndarray
    start: np.ndarray
    demonstrator: np.ndarray
    target: np.ndarray
    moves: np.ndarray
    place_pose: np.ndarray
    seed: np.ndarray

    def demo(self, d: int) -> slice:
        return slice(int(self.start[d]), int(self.start[d + 1]))


def render_set(
    renderer: DemoRenderer, seeds, demonstrators, *, fps: float = 20.0, progress=True
) -> DemoSet:
    """One demonstration per (seed, demonstrator index) pair, each drawn from its own seed."""
    seeds, who = list(seeds), list(demonstrators)
    if len(seeds) != len(who) or not seeds:
        raise ValueError("seeds and demonstrators must be equally long and not empty")
    bar = (
        progress
        if hasattr(progress, "update")
        else tqdm(total=len(seeds), desc="render demonstrations", disable=not progress)
    )
    videos = []
    for seed, d in zip(seeds, who, strict=True):
        rng = np.random.default_rng([int(seed), int(d)])
        videos.append(
            renderer.render(rng, ds.script_demo(rng, int(d), objects=renderer.objects, fps=fps))
        )
        bar.update(1)
    if not hasattr(progress, "update"):
        bar.close()
    lengths = [len(v.frames) for v in videos]
    return DemoSet(
        frames=np.concatenate([v.frames for v in videos]),
        labels=np.concatenate([v.labels for v in videos]),
        hand_px=np.concatenate([v.hand_px for v in videos]),
        tracks=np.concatenate([v.tracks for v in videos]),
        hand_state=np.concatenate(
            [np.stack([v.script.tcp_m[:, 2], v.script.grip_m, v.script.held], -1) for v in videos]
        ),
        start=np.r_[0, np.cumsum(lengths)].astype(np.int64),
        demonstrator=np.asarray(who, np.int64),
        target=np.array([v.script.target for v in videos], np.int64),
        moves=np.stack([v.script.moves for v in videos]).astype(np.int8),
        place_pose=np.stack([v.script.place_pose for v in videos]),
        seed=np.asarray(seeds, np.int64),
    )
