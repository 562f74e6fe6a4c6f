"""Detection datasets rendered from paper A's cluttered tray, with domain randomisation, written
as PNG images and COCO JSON (boxes and instance masks from the renderer's segmentation).

The action-learning cell paints each class its own hue, which a colour threshold can read; a
learned detector trained on such images could learn the hue and ignore the shape. Here each
object's colour is drawn independently of its class, so the class must come from the shape.
Per image (all from one seed, so a dataset is reproducible):

* objects: a random subset of the ten classes dropped into the tray (``ClutterCell.reset``);
* colours: hue, saturation and value per object from ``Randomisation``'s ranges, the tray's
  grey level too;
* lighting: the key light's direction (tilt from vertical, azimuth) and intensity, a colour tint;
* camera: a look-down pose above the tray with jitter of position, height and yaw;
* sensor: Gaussian noise and blur.

``SHIFTED`` draws colours, lighting and tray shades outside ``TRAINING``'s ranges: the test of
generalisation the issue asks for.
"""

from __future__ import annotations

import colorsys
import dataclasses
import functools
from pathlib import Path

import cv2
import mujoco
import numpy as np
from tqdm import tqdm

from jaxgrasp.sim import scene as scene_lib
from jaxgrasp.sim.clutter import CellConfig, ClutterCell
from jaxgrasp.sim.clutter_objects import CLASS_NAMES


@dataclasses.dataclass(frozen=True)
class Randomisation:
    """Ranges (lo, hi) drawn uniformly per image or per object. Hues [deg] may wrap (lo > hi:
    the band through 360); intensities multiply the scene's light; noise in 8-bit levels; blur
    sigma [px]; jitters [m] and [rad]."""

    hue_deg: tuple = (0.0, 300.0)
    saturation: tuple = (0.25, 1.0)
    value: tuple = (0.35, 1.0)
    tray_grey: tuple = (0.08, 0.45)
    light_scale: tuple = (0.6, 1.1)
    light_tilt_deg: tuple = (0.0, 35.0)
    light_tint: float = 0.1  # each light channel scaled by 1 +- this
    noise_std: tuple = (0.0, 4.0)
    blur_sigma_px: tuple = (0.0, 0.8)
    camera_xy_m: float = 0.02
    camera_height_m: tuple = (0.36, 0.44)
    camera_yaw_rad: float = np.pi
    objects: tuple = (3, 8)  # objects per image (inclusive)


TRAINING = Randomisation()
SHIFTED = Randomisation(
    hue_deg=(300.0, 360.0),
    saturation=(0.1, 0.3),
    value=(0.2, 0.45),
    tray_grey=(0.55, 0.85),
    light_scale=(1.15, 1.5),
    light_tilt_deg=(35.0, 55.0),
    light_tint=0.25,
    noise_std=(4.0, 8.0),
    blur_sigma_px=(0.8, 1.5),
)


def uniform(rng: np.random.Generator, lo_hi) -> float:
    """A draw from [lo, hi) (lo where the range is empty)."""
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def sensor_noise(rng: np.random.Generator, rgb: np.ndarray, r: Randomisation) -> np.ndarray:
    """A rendered (H, W, 3) uint8 image as a camera gives it: Gaussian blur and noise drawn
    from ``r``'s ranges."""
    out = rgb.astype(np.float32)
    sigma = uniform(rng, r.blur_sigma_px)
    if sigma > 0.05:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    out += rng.normal(0.0, uniform(rng, r.noise_std), out.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def annotation(category: str, mask: np.ndarray) -> dict:
    """An annotation dict (category, bbox [x, y, w, h] px, area, mask) of a visible mask."""
    ys, xs = np.nonzero(mask)
    x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
    return dict(category=category, bbox=[int(x0), int(y0), int(x1 - x0), int(y1 - y0)],
                area=int(mask.sum()), mask=mask)  # fmt: skip


def recolour_objects(cell: ClutterCell, rng: np.random.Generator, r: Randomisation = TRAINING):
    """Paint each active object of ``cell`` a colour drawn from ``r``'s hue, saturation and
    value ranges, independently of its class (its material's RGB; alpha kept). The cell must
    be built with ``CellConfig(paintable=True)``: otherwise its textures keep the class colour,
    which the material's would only tint."""
    if not cell.cfg.paintable:
        raise ValueError("cell must be built with CellConfig(paintable=True) to be repainted")
    m = cell.model
    for i in cell.active:
        m.mat_rgba[m.material(f"obj{i}_mat").id, :3] = random_colour(rng, r)


def random_colour(rng: np.random.Generator, r: Randomisation = TRAINING) -> tuple:
    """An RGB colour in [0, 1] from ``r``'s hue [deg], saturation and value ranges."""
    lo, hi = r.hue_deg
    band = (lo, hi) if lo < hi else (lo, hi + 360.0)  # lo > hi: the band through 360
    h = uniform(rng, band) % 360.0
    sat, val = uniform(rng, r.saturation), uniform(rng, r.value)
    return colorsys.hsv_to_rgb(h / 360.0, sat, val)


class TrayRenderer:
    """Renders randomised tray images with their instance annotations.

    Args:
      min_visible_px: objects with fewer visible pixels are not annotated (hidden ones).
    """

    class_names = CLASS_NAMES

    def __init__(self, min_visible_px: int = 40):
        self.cell = ClutterCell(cfg=CellConfig(paintable=True))
        m = self.cell.model
        self.min_visible_px = int(min_visible_px)
        self._geom_object = np.full(m.ngeom + 1, -1, np.int64)  # geom id -> object index
        for g in range(m.ngeom):
            name = m.body(m.geom_bodyid[g]).name
            if name.startswith("obj"):
                self._geom_object[g] = int(name[3:])
        self._key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_LIGHT, "key")
        self._diffuse0 = m.light_diffuse.copy()  # the scene's lights, scaled per image
        self._tray_mat = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "tray_mat")

    def _randomise_look(self, rng: np.random.Generator, r: Randomisation) -> None:
        m = self.cell.model
        recolour_objects(self.cell, rng, r)
        m.mat_rgba[self._tray_mat, :3] = uniform(rng, r.tray_grey)
        diffuse = self._diffuse0
        scale = uniform(rng, r.light_scale)
        tint = 1.0 + rng.uniform(-r.light_tint, r.light_tint, 3)
        m.light_diffuse[:] = diffuse * scale * tint
        tilt = np.deg2rad(uniform(rng, r.light_tilt_deg))
        az = rng.uniform(-np.pi, np.pi)
        d = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        m.light_dir[self._key] = d
        m.light_pos[self._key] = np.array([*self.cell.cfg.tray_center, 0.0]) - 1.6 * d

    def sample(self, rng: np.random.Generator, r: Randomisation = TRAINING) -> tuple:
        """One image: (rgb (480, 640, 3) uint8, [annotation dicts without ids]) where each
        annotation has category (class name), bbox [x, y, w, h] px, area and a (H, W) bool
        mask of the object's visible pixels."""
        lo, hi = r.objects
        self.cell.reset(rng, int(rng.integers(lo, hi + 1)))
        self._randomise_look(rng, r)
        cx, cy = self.cell.cfg.tray_center
        xy = np.array([cx, cy]) + rng.uniform(-r.camera_xy_m, r.camera_xy_m, 2)
        T = scene_lib.look_down_pose(
            xy, uniform(rng, r.camera_height_m), rng.uniform(-r.camera_yaw_rad, r.camera_yaw_rad)
        )
        q = scene_lib.q_for_camera_pose(self.cell.chain, T, self.cell.T_flange_cam)
        frame = self.cell.render(q)
        rgb = sensor_noise(rng, frame.rgb, r)
        owner = self._geom_object[frame.segmentation]  # -1 where no object (seg -1 -> last)
        anns = []
        for i in self.cell.active:
            mask = owner == i
            if int(mask.sum()) >= self.min_visible_px:
                anns.append(annotation(CLASS_NAMES[i], mask))
        return rgb, anns

    def close(self) -> None:
        self.cell.close()


def _make_table(catalogue: str, **kw):
    from jaxgrasp.sim import table_scenes

    return table_scenes.TableRenderer(getattr(table_scenes, catalogue), **kw)


def _table(catalogue: str, **kw):
    # a picklable factory (worker processes are handed it)
    return functools.partial(_make_table, catalogue, **kw)


# scene name -> renderer factory: paper A's tray (eye-in-hand camera), paper B's table (four
# objects, camera 0.5-0.6 m above), paper D's assembly parts and tools (camera 0.8-0.9 m above)
SCENES = {
    "tray": TrayRenderer,
    "table-b": _table("PAPER_B", workspace_half_m=0.15, camera_height_m=(0.5, 0.6)),
    "parts-d": _table("PAPER_D", workspace_half_m=0.28, camera_height_m=(0.8, 0.9)),
}
_CATALOGUES = {"table-b": "PAPER_B", "parts-d": "PAPER_D"}
_REGISTERED: dict[str, tuple[str, ...]] = {}  # class names of the scenes added by register_scene


def register_scene(name: str, factory, class_names) -> None:
    """Add a scene: ``factory()`` makes a renderer (``sample(rng, r)``, ``close()``) of the
    classes ``class_names``. A module-level factory, so that ``write_dataset``'s worker
    processes can be handed it (e.g. ``jaxgrasp.experiments.eye_in_hand_data`` adds
    "eye-in-hand", paper A's localisation scene)."""
    SCENES[name] = factory
    _REGISTERED[name] = tuple(class_names)


def scene_class_names(scene: str) -> tuple[str, ...]:
    """The class names of ``scene`` (a key of ``SCENES``), in category order."""
    if scene == "tray":
        return tuple(CLASS_NAMES)
    if scene in _REGISTERED:
        return _REGISTERED[scene]
    from jaxgrasp.sim import table_scenes

    return table_scenes.class_names(getattr(table_scenes, _CATALOGUES[scene]))


def write_dataset(
    out_dir: str | Path,
    n_images: int,
    *,
    seed: int,
    randomisation: Randomisation = TRAINING,
    scene: str = "tray",
    progress: bool = True,
    workers: int = 1,
) -> Path:
    """Render ``n_images`` of ``scene`` (a key of ``SCENES``) into ``out_dir``/images/*.png and
    ``out_dir``/annotations.json (COCO, masks as RLE); returns the JSON's path.

    Image k is drawn from its own stream, ``np.random.default_rng((seed, k))``, so a dataset is
    the same whatever ``workers`` (processes rendering chunks of images side by side)."""
    from jaxgrasp.perception import coco

    if int(n_images) < 1:
        raise ValueError(f"n_images must be >= 1, got {n_images}")
    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scene not in SCENES:
        raise ValueError(f"scene must be one of {sorted(SCENES)}, got {scene!r}")
    out = Path(out_dir)
    (out / "images").mkdir(parents=True, exist_ok=True)
    n, workers = int(n_images), min(int(workers), int(n_images))
    chunk = max(1, min(_CHUNK, -(-n // workers)))
    jobs = [(str(out), SCENES[scene], randomisation, int(seed), a, min(a + chunk, n))
            for a in range(0, n, chunk)]  # fmt: skip
    bar = tqdm(total=n, desc=f"render {out.name}", disable=not progress)
    rendered = []
    if workers == 1:
        for job in jobs:
            rendered += _render_images(*job)
            bar.update(job[5] - job[4])
    else:
        import concurrent.futures as cf
        import multiprocessing as mp
        import os

        # the workers render on the CPU; JAX there must not claim an accelerator
        env = os.environ.get("JAX_PLATFORMS")
        os.environ["JAX_PLATFORMS"] = "cpu"
        try:
            with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                columns = zip(*jobs, strict=True)  # pool.map takes one iterable per argument
                for job, done in zip(jobs, pool.map(_render_images, *columns), strict=True):
                    rendered += done
                    bar.update(job[5] - job[4])
        finally:
            if env is None:
                os.environ.pop("JAX_PLATFORMS")
            else:
                os.environ["JAX_PLATFORMS"] = env
    bar.close()
    names = scene_class_names(scene)
    cats = [{"id": k + 1, "name": c} for k, c in enumerate(names)]
    cat_id = {c["name"]: c["id"] for c in cats}
    images, annotations = [], []
    for image, anns in rendered:
        images.append(image)
        for a in anns:
            annotations.append(dict(id=len(annotations) + 1, image_id=image["id"],
                                    category_id=cat_id[a["category"]], bbox=a["bbox"],
                                    area=a["area"], iscrowd=0,
                                    segmentation=a["segmentation"]))  # fmt: skip
    data = dict(images=images, annotations=annotations, categories=cats)
    return coco.write_dataset(data, out / "annotations.json")


_CHUNK = 25  # images per job of a worker (one renderer each)


def _render_images(out: str, factory, r: Randomisation, seed: int, start: int, stop: int):
    # images start..stop-1 of the scene ``factory`` renders, as (COCO image dict, annotations
    # with RLE masks); PNGs written
    from jaxgrasp.perception import coco

    renderer = factory()
    done = []
    try:
        for k in range(start, stop):
            rgb, anns = renderer.sample(np.random.default_rng((seed, k)), r)
            name = f"images/{k:05d}.png"
            cv2.imwrite(str(Path(out) / name), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            image = dict(id=k + 1, file_name=name, width=rgb.shape[1], height=rgb.shape[0])
            anns = [{"category": a["category"], "bbox": a["bbox"], "area": a["area"],
                     "segmentation": coco.mask_to_rle(a["mask"])} for a in anns]  # fmt: skip
            done.append((image, anns))
    finally:
        renderer.close()
    return done
