"""Tabletop scenes with an eye-in-hand camera, rendered offscreen (RGB, depth, segmentation).

A scene is a robot from ``to_mjcf`` (camera on its flange, OpenCV axes) standing at the world
origin, a table in front of it, an optional tray, and objects on the table: boxes, cylinders,
spheres and regular prisms, matte (random-dot texture, so stereo has something to match),
metallic (specular and reflective, little texture: the hard case of paper C), brushed (machined
metal: tool marks under a specular finish) or plain colour.
Lights cast shadows. Renders use MuJoCo's offscreen renderer (``MUJOCO_GL=egl`` without a
display; on Debian: apt-get install libegl1 libegl-mesa0).

Units: metres and radians; the camera's intrinsics come from a ``PinholeCamera`` (principal
point at the image centre, square pixels), which is what MuJoCo's pinhole model renders.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np

import jaxgrasp as jg
from jaxgrasp.kinematics.chain import DHChain
from jaxgrasp.sim.mjcf import format_numbers as nums
from jaxgrasp.sim.mjcf import to_mjcf

SHAPES = ("box", "cylinder", "sphere", "prism")
MATERIALS = ("matte", "metallic", "brushed", "plain")


@dataclasses.dataclass(frozen=True)
class SceneObject:
    """An object resting on (or above) the table.

    Attributes:
      name: geom / body name (unique in the scene).
      shape: one of SHAPES.
      size: box: half extents (x, y, z); cylinder: (radius, half height); sphere: (radius,);
        prism: (circumradius, half height) of a regular ``sides``-gon prism [m].
      pos: centre in the world frame [m].
      yaw: rotation about the world z axis [rad].
      material: one of MATERIALS.
      rgba: base colour.
      sides: number of sides of a prism (>= 3).
      free: give the object a free joint (it can fall, be pushed and grasped).
      mass: [kg], for free objects.
      paintable: its colour in its material's rgba (``material_xml``), so that
        ``model.mat_rgba`` repaints it.
    """

    name: str
    shape: str
    size: tuple
    pos: tuple
    yaw: float = 0.0
    material: str = "matte"
    rgba: tuple = (0.7, 0.3, 0.2, 1.0)
    sides: int = 3
    free: bool = False
    mass: float = 0.1
    paintable: bool = False

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {SHAPES}, got {self.shape!r}")
        if self.material not in MATERIALS:
            raise ValueError(f"material must be one of {MATERIALS}, got {self.material!r}")
        want = {"box": 3, "cylinder": 2, "sphere": 1, "prism": 2}[self.shape]
        size = tuple(float(s) for s in self.size)
        if len(size) != want or not all(np.isfinite(size)) or min(size) <= 0:
            raise ValueError(
                f"size of a {self.shape} must be {want} positive numbers, got {self.size}"
            )
        if len(self.pos) != 3 or not np.all(np.isfinite(self.pos)):
            raise ValueError(f"pos must be 3 finite numbers, got {self.pos}")
        if self.shape == "prism" and self.sides < 3:
            raise ValueError(f"sides must be >= 3 for a prism, got {self.sides}")

    @property
    def half_height(self) -> float:
        """Half of the object's vertical extent [m]."""
        return self.size[0] if self.shape == "sphere" else self.size[-1]


@dataclasses.dataclass(frozen=True)
class Table:
    """A table top: centre (x, y) [m], half extents (x, y) [m], top height [m] in the robot's
    base frame (negative: below the base; the robot then stands on a pedestal)."""

    center: tuple = (0.45, 0.0)
    half_extents: tuple = (0.35, 0.45)
    height: float = 0.0
    tray: tuple | None = None  # (half x, half y, wall height) of a tray centred on the table


def _quat_yaw(yaw: float) -> str:
    return nums([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _prism_mesh(obj: SceneObject) -> str:
    r, hh = obj.size
    ang = 2 * np.pi * np.arange(obj.sides) / obj.sides
    ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    verts = np.concatenate(
        [np.c_[ring, -hh * np.ones(obj.sides)], np.c_[ring, hh * np.ones(obj.sides)]]
    )
    return f'<mesh name="{obj.name}_mesh" vertex="{nums(verts.ravel())}"/>'


def _geom(obj: SceneObject) -> str:
    mat = f'material="{obj.name}_mat"'
    if obj.shape == "prism":
        return f'<geom name="{obj.name}" type="mesh" mesh="{obj.name}_mesh" {mat}/>'
    return f'<geom name="{obj.name}" type="{obj.shape}" size="{nums(obj.size)}" {mat}/>'


def material_xml(name: str, material: str, rgba, seed: int, paintable: bool = False) -> list[str]:
    """MJCF asset lines of material ``name``: "matte" (MuJoCo's random-dot texture, so that
    stereo matching finds texture), "metallic" (specular, reflective), "brushed" (grey tool marks
    under a specular finish) or "plain".
    (``seed`` is not read: MuJoCo draws the dots.)

    MuJoCo multiplies a texture's colour by its material's rgba. A matte material keeps its
    colour in the texture; ``paintable`` puts it in the material's rgba over white and grey dots
    instead (the same look), so that setting ``model.mat_rgba`` repaints the object wholly."""
    colour = np.ones(3) if paintable else np.asarray(rgba[:3], float)
    rgb, dark = nums(colour), nums(0.25 * colour)
    if material == "matte":
        # random dots: texture for block matching; cube mapping works for every primitive
        tint = f'rgba="{nums(rgba)}" ' if paintable else ""
        return [
            f'<texture name="{name}_tex" type="cube" builtin="flat" mark="random" '
            f'random="0.35" rgb1="{rgb}" rgb2="{dark}" width="256" height="256"/>',
            f'<material name="{name}_mat" texture="{name}_tex" texuniform="true" texrepeat="4 4" '
            f'{tint}specular="0.1" shininess="0.1"/>',
        ]
    if material == "brushed":
        # machined metal: grey tool marks under a specular, slightly reflective finish (what a
        # real part shows a tracker; plain "metallic" renders featureless)
        return [
            f'<texture name="{name}_tex" type="cube" builtin="flat" mark="random" '
            f'random="0.5" rgb1="{rgb}" rgb2="{nums(0.55 * colour)}" width="128" height="128"/>',
            f'<material name="{name}_mat" texture="{name}_tex" texuniform="true" texrepeat="2 2" '
            'specular="0.5" shininess="0.4" reflectance="0.1"/>',
        ]
    if material == "metallic":
        return [
            f'<material name="{name}_mat" rgba="{nums(rgba)}" specular="1" shininess="0.9" '
            'reflectance="0.3"/>'
        ]
    return [f'<material name="{name}_mat" rgba="{nums(rgba)}" specular="0.2"/>']


def build_scene(
    chain: DHChain,
    objects: list[SceneObject],
    *,
    camera: jg.perception.PinholeCamera | None = None,
    T_flange_cam: np.ndarray | None = None,
    table: Table | None = Table(),
    actuators: bool = False,
    timestep: float = 0.002,
) -> str:
    """MJCF XML of a robot (base at the world origin) with an eye-in-hand camera, a table, an
    optional tray and the objects.

    Args:
      chain: the robot; the camera sits on its flange.
      objects: the SceneObjects (names unique).
      camera: intrinsics of the rendered camera (default: a 640 x 480 C920, DFoV 78 deg).
      T_flange_cam: (4, 4) camera pose in the flange frame, OpenCV axes (default: 5 cm along the
        flange z axis, looking along it).
      table: the table (None: no table, objects stand on the floor at z = 0).

    Returns:
      The XML string (load with ``mujoco.MjModel.from_xml_string``).
    """
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise ValueError(f"objects must have unique names, got {names}")
    cam = camera or _default_camera()
    fovy = float(np.rad2deg(2 * np.arctan((cam.height / 2) / cam.fy)))
    T_fc = np.eye(4) if T_flange_cam is None else np.asarray(T_flange_cam, np.float64)
    if T_flange_cam is None:
        T_fc[2, 3] = 0.05
    robot = to_mjcf(
        chain,
        model_name="scene",
        T_flange_cam=T_fc,
        camera_fovy_deg=fovy,
        camera_resolution=(cam.width, cam.height),
        actuators=actuators,
    )
    assets, bodies = [], []
    assets += [
        '<texture name="grid" type="2d" builtin="checker" rgb1=".55 .55 .55" rgb2=".45 .45 .45" '
        'width="512" height="512" mark="random" random="0.2" markrgb=".2 .2 .2"/>',
        '<material name="floor_mat" texture="grid" texrepeat="8 8"/>',
    ]
    top = 0.0 if table is None else float(table.height)
    floor_z = min(0.0, top) - 0.001
    bodies += [
        # key light from beyond the table, so the arm's shadow falls back towards its base
        '<light name="key" pos="1.4 -0.3 1.6" dir="-0.55 0.15 -1" castshadow="true" '
        'diffuse=".8 .8 .8"/>',
        '<light name="fill" pos="0.4 0.8 1.5" dir="0 -0.4 -1" castshadow="false" '
        'diffuse=".3 .3 .3"/>',
        f'<geom name="floor" type="plane" size="3 3 0.1" material="floor_mat" '
        f'pos="0 0 {floor_z!r}"/>',
    ]
    if top < 0:  # table below the robot's base: the robot stands on a pedestal
        bodies.append(
            f'<geom name="pedestal" type="cylinder" size="{nums([0.08, -top / 2])}" '
            f'pos="{nums([0.0, 0.0, top / 2])}" rgba=".3 .3 .3 1"/>'
        )
    if table is not None:
        cx, cy = table.center
        hx, hy = table.half_extents
        # the top is a plane with a 2-D random-dot texture (cube maps smear on large boxes)
        assets += [
            '<texture name="table_tex" type="2d" builtin="flat" mark="random" random="0.3" '
            'rgb1=".62 .52 .38" rgb2=".2 .16 .1" width="1024" height="1024"/>',
            '<material name="table_mat" texture="table_tex" texrepeat="2 2" specular="0.1"/>',
        ]
        bodies.append(
            f'<geom name="table" type="plane" size="{nums([hx, hy, 0.01])}" '
            f'pos="{nums([cx, cy, top])}" material="table_mat"/>'
        )
        if top > 0:
            bodies.append(
                f'<geom name="table_body" type="box" size="{nums([hx, hy, top / 2 - 0.001])}" '
                f'pos="{nums([cx, cy, top / 2 - 0.001])}" rgba=".4 .3 .2 1"/>'
            )
        if table.tray is not None:
            tx, ty, th = table.tray
            w = 0.005
            assets.append('<material name="tray_mat" rgba="0.15 0.15 0.18 1" specular="0.1"/>')
            # the bottom: a dark plane just above the table top (visual; objects rest on it)
            bodies.append(
                f'<geom name="tray_bottom" type="plane" size="{nums([tx, ty, 0.01])}" '
                f'pos="{nums([cx, cy, top + 0.0005])}" material="tray_mat"/>'
            )
            for k, (dx, dy, sx, sy) in enumerate(
                [(tx, 0, w, ty), (-tx, 0, w, ty), (0, ty, tx, w), (0, -ty, tx, w)]
            ):
                bodies.append(
                    f'<geom name="tray_wall{k}" type="box" size="{nums([sx, sy, th / 2])}" '
                    f'pos="{nums([cx + dx, cy + dy, top + th / 2])}" material="tray_mat"/>'
                )
    for i, o in enumerate(objects):
        assets += material_xml(o.name, o.material, o.rgba, i, o.paintable)
        if o.shape == "prism":
            assets.append(_prism_mesh(o))
        joint = f'<freejoint name="{o.name}_free"/>' if o.free else ""
        inertial = (
            f'<inertial pos="0 0 0" mass="{float(o.mass)!r}" diaginertia="1e-4 1e-4 1e-4"/>'
            if o.free
            else ""
        )
        bodies.append(
            f'<body name="{o.name}_body" pos="{nums(o.pos)}" quat="{_quat_yaw(o.yaw)}">'
            f"{joint}{inertial}{_geom(o)}</body>"
        )
    head = (
        f'  <option timestep="{timestep!r}"/>\n'
        '  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="4096"/>'
        '<headlight ambient=".25 .25 .25" diffuse=".2 .2 .2"/></visual>\n'
        "  <asset>\n    " + "\n    ".join(assets) + "\n  </asset>\n"
    )
    xml = robot.replace("  <worldbody>\n", head + "  <worldbody>\n", 1)
    return xml.replace("  </worldbody>\n", "    " + "\n    ".join(bodies) + "\n  </worldbody>\n", 1)


def _default_camera() -> jg.perception.PinholeCamera:
    return jg.perception.PinholeCamera.from_dfov(640, 480, 78.0)  # paper A's C920


@dataclasses.dataclass
class Frame:
    """One rendered view: rgb (H, W, 3) uint8, depth (H, W) float32 [m] along the optical axis,
    segmentation (H, W) int32 geom id (-1 where no geom); depth and segmentation are None when
    not rendered."""

    rgb: np.ndarray
    depth: np.ndarray | None
    segmentation: np.ndarray | None


def egl_available() -> tuple[bool, str]:
    """Whether an offscreen OpenGL context can be made here, and why not."""
    try:
        ctx = mujoco.GLContext(64, 64)
        ctx.make_current()
        ctx.free()
        return True, ""
    except Exception as e:  # no EGL library, no display, ...
        return False, f"{type(e).__name__}: {e} (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r})"


class EyeInHandCamera:
    """Renders the scene's eye-in-hand camera at joint angles q.

    Args:
      model: a model from ``build_scene``.
      camera: the intrinsics it was built with (for width and height).
    """

    def __init__(self, model: mujoco.MjModel, camera: jg.perception.PinholeCamera | None = None):
        self.model = model
        self.camera = camera or _default_camera()
        self.data = mujoco.MjData(model)
        self._renderer = mujoco.Renderer(model, self.camera.height, self.camera.width)
        self._cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "eye_in_hand")
        if self._cam_id < 0:
            raise ValueError("model has no camera 'eye_in_hand' (build it with build_scene)")
        self.n_joints = sum(
            1
            for j in range(model.njnt)
            if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j).startswith("joint")
        )

    def set_q(self, q: np.ndarray) -> None:
        q = np.asarray(q, np.float64)
        if q.shape != (self.n_joints,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self.n_joints} finite joint angles, got {q}")
        self.data.qpos[: self.n_joints] = q
        mujoco.mj_forward(self.model, self.data)

    def render(self, q: np.ndarray | None = None, *, rgb_only: bool = False) -> Frame:
        """RGB, depth [m] and geom-id segmentation at q (or at the current state); ``rgb_only``
        skips the depth and segmentation passes (what a real camera gives, a third the cost)."""
        if q is not None:
            self.set_q(q)
        r = self._renderer
        r.update_scene(self.data, self._cam_id)
        rgb = r.render().copy()
        if rgb_only:
            return Frame(rgb, None, None)
        r.enable_depth_rendering()
        r.update_scene(self.data, self._cam_id)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(self.data, self._cam_id)
        seg = r.render()
        r.disable_segmentation_rendering()
        geom_ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        return Frame(rgb, depth, geom_ids.astype(np.int32))

    def geom_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if i < 0:
            raise ValueError(f"no geom named {name!r} in the scene")
        return i

    def close(self) -> None:
        """Free the OpenGL context (also done by ``with EyeInHandCamera(...) as cam:``)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> EyeInHandCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def camera_pose(chain: DHChain, q, T_flange_cam: np.ndarray) -> np.ndarray:
    """T_base_cam (4, 4) [m], OpenCV axes: ``jg.fk`` of the flange, then the hand-eye transform
    (paper A eq. 24's camera -> end effector -> base chain, read backwards)."""
    T_bf = np.asarray(jg.fk(chain.flange(), np.asarray(q, np.float64)), np.float64)
    return T_bf @ np.asarray(T_flange_cam, np.float64)


def baseline_move(
    chain: DHChain, q1, T_flange_cam: np.ndarray, baseline_m: float, *, key_seed: int = 0
) -> np.ndarray:
    """Joint angles that move the camera by ``baseline_m`` along its own x axis (the papers'
    stereo-like pair: image 2 is taken by a camera shifted right), found by ``jg.ik`` on the
    flange from q1. Raises if IK does not reach it within 0.1 mm / 1 mrad."""
    import jax

    T_c2 = camera_pose(chain, q1, T_flange_cam)
    T_c2 = T_c2 @ np.array([[1, 0, 0, baseline_m], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    T_f2 = T_c2 @ np.linalg.inv(np.asarray(T_flange_cam, np.float64))
    flange = chain.flange()
    r = jg.ik(
        flange,
        jax.numpy.asarray(T_f2, flange.dtype),
        key=jax.random.key(key_seed),
        q_init=jax.numpy.asarray(q1, flange.dtype),
    )
    if not bool(r.success):
        raise ValueError(
            f"baseline_move: IK did not reach the shifted camera pose (position error "
            f"{float(r.pos_err) * 1e3:.3f} mm); choose another q1 or a smaller baseline"
        )
    return np.asarray(r.q, np.float64)


def look_down_pose(xy, height_m: float, yaw: float = 0.0) -> np.ndarray:
    """T_base_cam of a camera at (x, y, height) looking straight down (optical axis = -z of the
    world), its image x axis at ``yaw`` from the world's -y axis (OpenCV axes)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x_axis = np.array([s, -c, 0.0])
    z_axis = np.array([0.0, 0.0, -1.0])
    y_axis = np.cross(z_axis, x_axis)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x_axis, y_axis, z_axis
    T[:3, 3] = [xy[0], xy[1], height_m]
    return T


def q_for_camera_pose(
    chain: DHChain, T_base_cam: np.ndarray, T_flange_cam: np.ndarray, *, key_seed: int = 0
) -> np.ndarray:
    """Joint angles that put the eye-in-hand camera at T_base_cam, (4, 4) or a batch (N, 4, 4)
    solved in one call (``jg.ik`` on the flange, 32 seeds): (n_joints,) or (N, n_joints).
    Raises ValueError if no seed reaches a pose within the default tolerances."""
    import jax

    T_f = np.asarray(T_base_cam, np.float64) @ np.linalg.inv(np.asarray(T_flange_cam, np.float64))
    flange = chain.flange()
    r = jg.ik(
        flange, jax.numpy.asarray(T_f, flange.dtype), key=jax.random.key(key_seed), num_seeds=32
    )
    if not bool(np.all(r.success)):
        raise ValueError(
            f"T_base_cam is out of reach for this robot (IK position error up to "
            f"{float(np.max(r.pos_err)) * 1e3:.1f} mm)"
        )
    return np.asarray(r.q, np.float64)


def stereo_pair_q(
    chain: DHChain,
    T_flange_cam: np.ndarray,
    T_base_center: np.ndarray,
    baseline_m: float,
    *,
    key_seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """(q_left, q_right) of a stereo-like pair centred on the camera pose T_base_center: the
    left view b/2 to the camera's left, the right view reached from it by moving the camera
    ``baseline_m`` along its x axis (``baseline_move``), so an object under the centre appears
    at +d/2 and -d/2 of the image centre."""
    shift = np.eye(4)
    shift[0, 3] = -0.5 * baseline_m
    q_left = q_for_camera_pose(chain, T_base_center @ shift, T_flange_cam, key_seed=key_seed)
    return q_left, baseline_move(chain, q_left, T_flange_cam, baseline_m, key_seed=key_seed)
