"""Top views of one object on the table for the learned grasp networks (paper B's GraspNet and
a GG-CNN-style dense network): an orthographic camera looks straight down at a point of the
table, so a pixel is a fixed patch of the table and a crop centred on a pixel is a grasp
candidate centred there.

Image convention (every view, every crop): row 0 is the far edge (+y), column 0 the left (-x);
pixel (i, j) of an S x S view centred at (cx, cy) sees the table point
``(cx + (j + 0.5 - S / 2) * res, cy + (S / 2 - i - 0.5) * res)`` [m]. An angle in a view is
measured from +x towards +y, as in the world; ``np.rot90(view)`` turns the scene by +90 deg.

The objects are ``grasp_trials.TrialObject`` shapes built by the same MJCF as the trials (a
cylinder is the trials' 12-sided prism), so the network sees what the physics collides. Each
view draws the object's and table's colours and the key light's direction and strength.
"""

from __future__ import annotations

import colorsys
from collections.abc import Sequence

import mujoco
import numpy as np

from jaxgrasp.sim.grasp_trials import TrialObject, object_geom
from jaxgrasp.sim.mjcf import format_numbers as nums

_AWAY = np.array([5.0, 5.0, -1.0])  # where the objects not in view wait (under the table)


def views_mjcf(objects: Sequence[TrialObject], side_px: int, metres_per_px: float) -> str:
    """MJCF of the table, ``objects`` (one mocap body each, out of view) and the top camera."""
    assets, bodies = [], []
    for k, obj in enumerate(objects):
        asset, geom = object_geom(obj, mesh_name=f"mesh{k}")
        assets.append(asset.replace("<asset>", "").replace("</asset>", ""))
        bodies.append(
            f'<body name="object{k}" mocap="true" pos="{nums(_AWAY)}">'
            f'<geom name="object{k}" {geom} contype="0" conaffinity="0"/></body>'
        )
    extent = side_px * metres_per_px
    return f"""<mujoco model="grasp_views">
  <visual><global offwidth="{side_px}" offheight="{side_px}"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3"/>
  </visual>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light name="key" directional="true" pos="0 0 1" dir="0.2 0.1 -1" diffuse="0.6 0.6 0.6"
           castshadow="false"/>
    <geom name="table" type="plane" size="1 1 0.01" rgba="0.5 0.45 0.4 1"/>
    {"".join(bodies)}
    <camera name="top" pos="0 0 0.5" projection="orthographic" fovy="{extent!r}"/>
  </worldbody>
</mujoco>
"""


class GraspViews:
    """Renders ``side_px`` x ``side_px`` RGB top views at ``metres_per_px`` [m / px].

    ``view(k, object_pose, centre, rng)``: object ``k`` at ``object_pose`` (x, y, yaw) [m, rad]
    on the table, the camera over ``centre`` (x, y) [m]; ``views`` does it for a batch.
    """

    def __init__(
        self, objects: Sequence[TrialObject], *, side_px: int = 128, metres_per_px: float = 2e-3
    ):
        if not objects:
            raise ValueError("objects must hold at least one TrialObject")
        if int(side_px) < 8 or not metres_per_px > 0:
            raise ValueError(
                f"side_px must be >= 8 and metres_per_px > 0, got {side_px}, {metres_per_px}"
            )
        self.objects = tuple(objects)
        self.side_px, self.metres_per_px = int(side_px), float(metres_per_px)
        self.model = mujoco.MjModel.from_xml_string(
            views_mjcf(self.objects, self.side_px, self.metres_per_px)
        )
        self.data = mujoco.MjData(self.model)
        self._renderer = mujoco.Renderer(self.model, self.side_px, self.side_px)
        self._table = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._geoms = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"object{k}")
            for k in range(len(self.objects))
        ]
        self._light = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_LIGHT, "key")

    def _look(self, rng: np.random.Generator, k: int) -> None:
        m = self.model
        # a grey-brown table and an object of any hue, well apart in brightness or hue
        m.geom_rgba[self._table, :3] = colorsys.hsv_to_rgb(
            rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.35), rng.uniform(0.3, 0.6)
        )
        m.geom_rgba[self._geoms[k], :3] = colorsys.hsv_to_rgb(
            rng.uniform(0, 1), rng.uniform(0.4, 0.9), rng.uniform(0.6, 1.0)
        )
        d = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), -1.0])
        m.light_dir[self._light] = d / np.linalg.norm(d)
        m.light_diffuse[self._light] = rng.uniform(0.4, 0.8)

    def view(self, k: int, object_pose, centre, rng: np.random.Generator) -> np.ndarray:
        """(S, S, 3) uint8: object ``k`` at ``object_pose`` (3,), camera over ``centre`` (2,)."""
        if not 0 <= int(k) < len(self.objects):
            raise ValueError(f"k must be in [0, {len(self.objects)}), got {k}")
        pose = np.asarray(object_pose, np.float64)
        c = np.asarray(centre, np.float64)
        if pose.shape != (3,) or c.shape != (2,) or not np.all(np.isfinite(np.r_[pose, c])):
            raise ValueError(
                f"object_pose must be finite (3,) and centre (2,), got {pose.shape}, {c.shape}"
            )
        self._look(rng, k)
        self.data.mocap_pos[:] = _AWAY
        # the camera stays at the origin; the object moves by -centre (the table is uniform)
        obj = self.objects[k]
        self.data.mocap_pos[k] = [pose[0] - c[0], pose[1] - c[1], obj.half_height + 1e-4]
        self.data.mocap_quat[k] = [np.cos(pose[2] / 2), 0.0, 0.0, np.sin(pose[2] / 2)]
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render().copy()

    def views(self, k: int, object_poses, centres, rng: np.random.Generator) -> np.ndarray:
        """(n, S, S, 3) uint8 views: ``object_poses`` (n, 3), ``centres`` (n, 2)."""
        poses = np.asarray(object_poses, np.float64).reshape(-1, 3)
        cs = np.asarray(centres, np.float64).reshape(-1, 2)
        if len(poses) != len(cs):
            raise ValueError(
                f"object_poses and centres must have the same length, got {len(poses)}, {len(cs)}"
            )
        out = np.zeros((len(poses), self.side_px, self.side_px, 3), np.uint8)
        for n in range(len(poses)):  # the renderer draws one scene at a time
            out[n] = self.view(k, poses[n], cs[n], rng)
        return out

    def close(self) -> None:
        self._renderer.close()


def pixel_of(points_xy, centre, side_px: int, metres_per_px: float) -> np.ndarray:
    """(..., 2) table points [m] -> (..., 2) (column j, row i) in the view centred at
    ``centre``, as continuous pixel coordinates (pixel centres at integers)."""
    p = np.asarray(points_xy, np.float64) - np.asarray(centre, np.float64)
    j = p[..., 0] / metres_per_px + side_px / 2 - 0.5
    i = side_px / 2 - 0.5 - p[..., 1] / metres_per_px
    return np.stack([j, i], axis=-1)


def point_of(pixels_ji, centre, side_px: int, metres_per_px: float) -> np.ndarray:
    """The inverse of ``pixel_of``: (..., 2) (column, row) -> table points (..., 2) [m]."""
    q = np.asarray(pixels_ji, np.float64)
    x = (q[..., 0] + 0.5 - side_px / 2) * metres_per_px
    y = (side_px / 2 - 0.5 - q[..., 1]) * metres_per_px
    return np.stack([x, y], axis=-1) + np.asarray(centre, np.float64)


def crops(views: np.ndarray, offsets_px, side_px: int) -> np.ndarray:
    """Square crops of ``side_px`` from (n, S, S, 3) ``views``, the c-th centred ``offsets_px``
    (n, C, 2) (columns, rows; integers) from the view's centre: (n, C, side_px, side_px, 3)."""
    v = np.asarray(views)
    off = np.asarray(offsets_px)
    if off.ndim != 3 or off.shape[0] != len(v) or off.shape[2] != 2:
        raise ValueError(f"offsets_px must be (n, C, 2), got {off.shape}")
    S = v.shape[1]
    lo = S // 2 - side_px // 2 + off  # top-left corner (column, row)
    if lo.min() < 0 or (lo + side_px).max() > S:
        raise ValueError(
            f"crops of {side_px} px at offsets up to {np.abs(off).max()} px do not "
            f"fit views of {S} px"
        )
    n_idx = np.arange(len(v))[:, None, None, None]
    rows = lo[..., 1, None, None] + np.arange(side_px)[None, None, :, None]
    cols = lo[..., 0, None, None] + np.arange(side_px)[None, None, None, :]
    return v[n_idx, rows, cols]
