"""Rendered training and test sets for salient-object segmentation in a region of interest
(paper C, Sec. 3.1.2): the C270-like eye-in-hand camera of the PRBT looking down on a few
objects, each object in turn the salient one of a square crop around it (what the tracker's box
gives the segmenter), with its ground-truth mask from MuJoCo's segmentation.

Two kinds of scene:

* ``"generic"``: coloured matte and plain objects on the wooden table or a plain mat (the
  analogue of a generic salient-object set such as DUTS-TR);
* ``"metallic"``: metallic and brushed parts, and grey matte ones of low contrast, on
  metallic (specular, reflective) or plain grey mats (paper C's own set: metal on metal,
  reflections, shadows, low contrast).

Per rendered frame the objects' sizes, poses and colours, the mat, the key light and the
camera's height and yaw are drawn from the frame's own seed, so a set is the same for the same
seed whatever its size. Units: metres, radians; images RGB uint8.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from jaxgrasp.sim import scene

KINDS = ("generic", "metallic")
_SHAPES = ("box", "cylinder", "sphere", "hexprism", "triprism")
_MAT_HALF_M = 0.3  # the mats under the objects: 0.6 m square, 4 mm thick
_MAT_HALF_THICK_M = 0.002
_AWAY = (5.0, 5.0, -5.0)  # where unused objects and mats wait, out of every view
# the base colour of the textured materials (brushed: the tool marks' colour; ``mat_rgba``
# then tints it per frame)
_METAL = (0.85, 0.85, 0.87, 1.0)


@dataclasses.dataclass(frozen=True)
class SalientSet:
    """Crops around objects and their masks, with the frames they came from.

    images: (N, S, S, 3) uint8 crops resized to the network's side S; masks: (N, S, S) bool,
    the salient object's mask resized likewise (area > 50%); frame: (N,) index into
    ``frames`` of each crop's frame; roi: (N, 4) int (x, y, side, side) [px] of the crop in its
    frame; geom: (N,) the object's geom id in ``segmentation``; material: (N,) the object's
    material name; frames: (F, H, W, 3) uint8 full frames; segmentation: (F, H, W) int16 geom
    ids (-1 where none)."""

    images: np.ndarray
    masks: np.ndarray
    frame: np.ndarray
    roi: np.ndarray
    geom: np.ndarray
    material: np.ndarray
    frames: np.ndarray
    segmentation: np.ndarray

    def full_mask(self, i: int) -> np.ndarray:
        """(H, W) bool: crop i's object in its whole frame, at the camera's resolution."""
        return self.segmentation[self.frame[i]] == self.geom[i]


def _pool(kind: str) -> list[tuple[str, str, str]]:
    """(name, shape, material) of every object of a kind's scene."""
    mats = ("metallic", "brushed", "matte") if kind == "metallic" else ("matte", "plain")
    return [(f"{s}_{m}", s, m) for m in mats for s in _SHAPES]


def salient_scene(kind: str) -> list[scene.SceneObject]:
    """The SceneObjects of a kind's scene, all parked out of view: the object pool (each shape
    in each material of the kind) and the mats; ``render_set`` places them per frame."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    objs = []
    for name, shape, material in _pool(kind):
        if shape in ("hexprism", "triprism"):  # meshes: their size is fixed at build time
            size, sides, sh = (
                ((0.028, 0.012), 6, "prism")
                if shape == "hexprism"
                else ((0.035, 0.015), 3, "prism")
            )
        else:
            size, sides, sh = (
                {"box": (0.03, 0.02, 0.015), "cylinder": (0.02, 0.02), "sphere": (0.02,)}[shape],
                3,
                shape,
            )
        objs.append(
            scene.SceneObject(
                name,
                sh,
                size,
                _AWAY,
                material=material,
                sides=sides,
                rgba=_METAL,
                paintable=material == "matte",
            )
        )
    # the mats are untextured: MuJoCo's cube-mapped textures smear over a box this large
    mats = ("metallic", "plain") if kind == "metallic" else ("plain",)
    for m in mats:
        objs.append(
            scene.SceneObject(
                f"mat_{m}",
                "box",
                (_MAT_HALF_M, _MAT_HALF_M, _MAT_HALF_THICK_M),
                _AWAY,
                material=m,
                rgba=_METAL,
            )
        )
    return objs


def _grey(rng, lo: float, hi: float, tint: float = 0.04) -> np.ndarray:
    g = rng.uniform(lo, hi)
    return np.r_[np.clip(g + rng.uniform(-tint, tint, 3), 0, 1), 1.0]


def _colour(rng) -> np.ndarray:
    import colorsys

    return np.r_[
        colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(0.4, 1.0), rng.uniform(0.35, 0.95)), 1.0
    ]


def _camera_q(chain, T_base_cam: np.ndarray, T_flange_cam) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (N, n_joints) that put the camera at each pose (N, 4, 4), and whether IK
    reached it (N,): one batched ``jg.ik`` solve, the misses solved again from other seeds."""
    import jax

    import jaxgrasp as jg

    T_f = T_base_cam @ np.linalg.inv(np.asarray(T_flange_cam, np.float64))
    flange = chain.flange()
    q = np.zeros((len(T_f), flange.n_joints))
    reached = np.zeros(len(T_f), bool)
    todo = np.arange(len(T_f))
    for k in range(3):
        r = jg.ik(
            flange, jax.numpy.asarray(T_f[todo], flange.dtype), key=jax.random.key(k), num_seeds=32
        )
        ok = np.asarray(r.success)
        q[todo[ok]] = np.asarray(r.q)[ok]
        reached[todo[ok]] = True
        todo = todo[~ok]
        if not len(todo):
            break
    return q, reached


class SalientRenderer:
    """Renders a kind's frames: ``render_set(seeds, side)`` gives a ``SalientSet``.

    Args:
      kind: one of KINDS.
      chain, camera, T_flange_cam, table: the robot, the eye-in-hand intrinsics, the camera's
        pose in the flange frame and the table, as ``scene.build_scene`` takes them.
      heights_m: (lo, hi) of the camera above the table top [m].
    """

    def __init__(
        self,
        kind: str,
        chain,
        camera,
        T_flange_cam,
        table: scene.Table,
        heights_m: tuple = (0.25, 0.45),
    ):
        import mujoco

        objs = salient_scene(kind)
        xml = scene.build_scene(chain, objs, camera=camera, T_flange_cam=T_flange_cam, table=table)
        self.kind, self.chain, self.T_fc, self.table = kind, chain, T_flange_cam, table
        self.camera, self.heights_m = camera, heights_m
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.renderer = scene.EyeInHandCamera(self.model, camera)
        self._objects = [
            (o.name, o.shape, o.material, o.size) for o in objs if not o.name.startswith("mat_")
        ]
        self._mats = [o.name for o in objs if o.name.startswith("mat_")]
        self._key_pos = self.model.light_pos[0].copy()

    def _ids(self, name: str) -> tuple[int, int, int]:
        g = self.renderer.geom_id(name)
        return g, int(self.model.geom_bodyid[g]), int(self.model.geom_matid[g])

    def _place(
        self, rng: np.random.Generator, centre_xy: np.ndarray, height_m: float, yaw: float
    ) -> list[int]:
        """Draws one frame's arrangement in the model; returns the geom ids placed."""
        m = self.model
        for name, *_ in self._objects:
            m.body_pos[self._ids(name)[1]] = _AWAY
        for name in self._mats:
            m.body_pos[self._ids(name)[1]] = _AWAY
        top = self.table.height
        use_mat = self.kind == "metallic" or rng.random() < 0.5
        if use_mat:
            g, b, mat = self._ids(str(rng.choice(self._mats)))
            m.body_pos[b] = [*centre_xy, top + _MAT_HALF_THICK_M]
            m.body_quat[b] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
            # a specular mat renders far brighter than its colour: dark to mid greys
            m.mat_rgba[mat] = (
                _grey(rng, 0.12, 0.6)
                if self.kind == "metallic"
                else (_colour(rng) if rng.random() < 0.7 else _grey(rng, 0.2, 0.9))
            )
            top += 2 * _MAT_HALF_THICK_M
        # the view's half extents on the table, and the objects inside its central 70%
        half_w = 0.7 * height_m * self.camera.width / (2 * self.camera.fx)
        half_h = 0.7 * height_m * self.camera.height / (2 * self.camera.fy)
        c, s = np.cos(yaw), np.sin(yaw)
        n = int(rng.integers(2, 5))
        picks = rng.choice(len(self._objects), n, replace=False)
        placed, xy_done = [], []
        for k in picks:
            name, shape, material, size = self._objects[k]
            g, b, mat = self._ids(name)
            for _ in range(30):  # rejection sampling: objects at least 8 cm apart
                u = rng.uniform([-half_w, -half_h], [half_w, half_h])
                # the image's x and y axes on the table (scene.look_down_pose)
                xy = centre_xy + u[0] * np.array([s, -c]) + u[1] * np.array([-c, -s])
                if all(np.hypot(*(xy - p)) > 0.08 for p in xy_done):
                    break
            else:
                continue
            if shape == "box":
                size = rng.uniform([0.015, 0.01, 0.008], [0.04, 0.03, 0.025])
            elif shape == "cylinder":
                size = rng.uniform([0.01, 0.008], [0.035, 0.03])
            elif shape == "sphere":
                size = rng.uniform([0.012], [0.03])
            if shape in ("box", "cylinder", "sphere"):
                m.geom_size[g, : len(size)] = size
                m.geom_rbound[g] = float(np.linalg.norm(size)) * 1.5
            hh = size[0] if shape == "sphere" else size[-1]
            a = rng.uniform(-np.pi, np.pi)
            m.body_pos[b] = [xy[0], xy[1], top + hh]
            m.body_quat[b] = [np.cos(a / 2), 0, 0, np.sin(a / 2)]
            if material == "matte" and self.kind == "metallic":
                m.mat_rgba[mat] = _grey(rng, 0.3, 0.8)  # low contrast: grey on grey
            elif material == "matte" or material == "plain":
                m.mat_rgba[mat] = _colour(rng)
            else:
                m.mat_rgba[mat] = _grey(rng, 0.45, 0.9)
            placed.append(g)
            xy_done.append(xy)
        # the key light moves about the scene (reflections and shadows differ frame to frame)
        m.light_pos[0] = self._key_pos + rng.uniform([-0.6, -0.8, -0.3], [0.3, 0.8, 0.3])
        d = np.r_[centre_xy, top] - m.light_pos[0]
        m.light_dir[0] = d / np.linalg.norm(d)
        m.light_diffuse[0] = rng.uniform(0.5, 1.0) * np.ones(3)
        return placed

    def render_set(
        self,
        seeds,
        side: int,
        *,
        roi_scale: tuple = (1.2, 1.6),
        roi_shift: float = 0.1,
        min_pixels: int = 150,
        progress=None,
    ) -> SalientSet:
        """One frame per seed (none where IK finds no joint angles for its camera pose); every
        object wholly in view with at least ``min_pixels`` pixels gives a crop: a square
        ``roi_scale`` (lo, hi) times its box's longer side, its centre moved by up to
        ``roi_shift`` of the side (a tracker's box is not exact).

        Args:
          seeds: the frames' seeds (ints).
          side: the crops' side S [px].
          progress: a tqdm bar to update per frame, or None.
        """
        from jaxgrasp.perception.segment import square_roi

        seeds = [int(s) for s in seeds]
        if not seeds or side < 16:
            raise ValueError(f"seeds must be non-empty and side >= 16, got {len(seeds)}, {side}")
        cx, cy = self.table.center
        rngs = [np.random.default_rng([s, 4_711]) for s in seeds]
        centres = [np.array([cx, cy]) + r.uniform(-0.08, 0.08, 2) for r in rngs]
        heights = [r.uniform(*self.heights_m) for r in rngs]
        yaws = [r.uniform(-np.pi, np.pi) for r in rngs]
        poses = np.stack(
            [
                scene.look_down_pose(c, self.table.height + h, y)
                for c, h, y in zip(centres, heights, yaws, strict=True)
            ]
        )
        qs, reached = _camera_q(self.chain, poses, self.T_fc)
        images, masks, frame_ix, rois, geoms, materials, frames, segs = ([] for _ in range(8))
        H, W = self.camera.height, self.camera.width
        names = {self.renderer.geom_id(n): mat for n, _, mat, _ in self._objects}
        for f, (rng, c, h, y, q) in enumerate(zip(rngs, centres, heights, yaws, qs, strict=True)):
            if not reached[f]:  # no joint angles put the camera there: no frame for this seed
                if progress is not None:
                    progress.update(1)
                continue
            placed = self._place(rng, c, h, y)
            fr = self.renderer.render(q)
            frames.append(fr.rgb)
            segs.append(fr.segmentation.astype(np.int16))
            for g in placed:
                mk = fr.segmentation == g
                if mk.sum() < min_pixels:
                    continue
                ys, xs = np.nonzero(mk)
                if xs.min() == 0 or ys.min() == 0 or xs.max() == W - 1 or ys.max() == H - 1:
                    continue  # cut by the image border: no whole object to segment
                box = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
                x, yy, s = square_roi(
                    box,
                    (W, H),
                    scale=rng.uniform(*roi_scale),
                    shift=rng.uniform(-roi_shift, roi_shift, 2),
                )
                crop = fr.rgb[yy : yy + s, x : x + s]
                images.append(cv2.resize(crop, (side, side), interpolation=cv2.INTER_AREA))
                m_crop = mk[yy : yy + s, x : x + s].astype(np.float32)
                masks.append(cv2.resize(m_crop, (side, side), interpolation=cv2.INTER_AREA) > 0.5)
                frame_ix.append(len(frames) - 1)  # into the frames kept
                rois.append((x, yy, s, s))
                geoms.append(g)
                materials.append(names[g])
            if progress is not None:
                progress.update(1)
        if not images:
            raise RuntimeError("no object was wholly in view in any frame")
        return SalientSet(
            np.stack(images),
            np.stack(masks),
            np.asarray(frame_ix),
            np.asarray(rois, np.int32),
            np.asarray(geoms),
            np.asarray(materials),
            np.stack(frames),
            np.stack(segs),
        )

    def close(self) -> None:
        self.renderer.close()
