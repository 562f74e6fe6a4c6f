"""Reproduction of paper C's monocular depth (MARGOT, Sec. 3.4, Fig. 18, Table 6), in simulation.

Simulated setting: the PRBT 6 arm with a 640 x 480 C270-like camera (DFoV 55 deg) on its flange,
rendered by MuJoCo; objects on a table; for each object, distance (camera to the object's top)
and baseline, the arm takes the left view, then moves the camera by the baseline along its x
axis through ``jg.ik`` and takes the right view. Disparity: SGBM + right matcher + WLS filter
(paper C), with our sub-pixel refinement; depth: paper C's calibration, fitted on captures of the
flat table at the calibration distances (one curve per baseline, saved as JSON and reused), and
the uncalibrated pinhole law Z = f b / d next to it. The object's depth is the median over its
segmentation mask (eroded by 3 px; the paper's mask comes from U2-Net, ours from the renderer's
segmentation), and so is the ground truth (the rendered depth over the same mask).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common


@dataclasses.dataclass(frozen=True)
class ObjectConfig:
    name: str
    shape: str
    size: list[float]
    material: str = "matte"
    rgba: list[float] = dataclasses.field(default_factory=lambda: [0.7, 0.3, 0.2, 1.0])


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    width: int = 640
    height: int = 480
    dfov_deg: float = 55.0  # Logitech C270 (paper C)
    flange_offset_m: float = 0.05  # camera 5 cm along the flange z axis, looking along it


@dataclasses.dataclass(frozen=True)
class TableConfig:
    center: list[float] = dataclasses.field(default_factory=lambda: [0.42, 0.0])
    half_extents: list[float] = dataclasses.field(default_factory=lambda: [0.45, 0.6])
    height: float = -0.4  # table top below the robot base: the arm reaches 0.8 m above it


@dataclasses.dataclass(frozen=True)
class MatcherConfig:
    block_size: int = 5
    wls: bool = True
    subpixel: bool = True
    disparities_per_cm: int = 32  # paper C's rule (64 / 96 / 128 at 2 / 3 / 4 cm)


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "prbt6"
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    table: TableConfig = dataclasses.field(default_factory=TableConfig)
    matcher: MatcherConfig = dataclasses.field(default_factory=MatcherConfig)
    baselines_m: list[float] = dataclasses.field(default_factory=lambda: [0.02, 0.03, 0.04])
    distances_m: list[float] = dataclasses.field(default_factory=lambda: [0.3, 0.4, 0.5, 0.6, 0.7])
    calibration_distances_m: list[float] = dataclasses.field(
        default_factory=lambda: [0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7]
    )
    objects: list[ObjectConfig] = dataclasses.field(default_factory=list)
    # reuse the calibration_<b>cm.json files of an earlier run (same camera and matcher) instead
    # of capturing the flat targets again; null: calibrate in this run
    calibration_dir: str | None = None
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "margot-depth":
            raise ValueError(
                f"experiment must be 'margot-depth' for this reproduction, got {self.experiment!r}"
            )
        if not self.objects:
            raise ValueError("objects must list at least one object")
        if not self.baselines_m or min(self.baselines_m) <= 0:
            raise ValueError(f"baselines_m must be positive, got {self.baselines_m}")
        for key in ("distances_m", "calibration_distances_m"):
            v = getattr(self, key)
            if not v or min(v) <= 0.1:
                raise ValueError(f"{key} must list distances > 0.1 m, got {v}")
        if len(self.calibration_distances_m) < 4:
            raise ValueError("calibration_distances_m needs at least 4 distances (3 parameters)")


PAPER = {
    "max_mm": 13.0,
    "mean_mm": 6.0,
    "median_mm": 6.0,
}  # "< 1 cm, worst 1.3, mean, median < 0.6"
PAPER_TIMES_MS = {
    "preprocessing": 1.0,
    "geometric analysis": 5.0,
    "grasp determination": 30.0,
    "depth": 5.0,
}


# PRBT 6 with a two-finger gripper (paper C): opening, pad length [m], steel-on-steel friction
GRIPPER = {"mu": 0.5, "gripper_width": 0.09, "pad_length": 0.02, "top_k": 5}


def num_disparities(cfg: Config, baseline_m: float, focal_px: float) -> int:
    """Paper C's 32 per cm (a multiple of 16), capped at what the nearest distance needs (+10%):
    at 10 cm the rule would ask for 320 of 640 columns."""
    rule = int(16 * np.ceil(cfg.matcher.disparities_per_cm * baseline_m * 100 / 16))
    z_min = min(min(cfg.distances_m), min(cfg.calibration_distances_m))
    need = int(16 * np.ceil(1.1 * focal_px * baseline_m / z_min / 16))
    return max(16, min(rule, need))


class Rig:
    """A scene, its renderer and the pair-taking routine for one config."""

    def __init__(self, cfg: Config, objects):
        import mujoco

        import jaxgrasp as jg
        from jaxgrasp.sim import scene

        self.scene = scene
        self.chain = jg.robots.load(cfg.robot)
        self.cam = jg.perception.PinholeCamera.from_dfov(
            cfg.camera.width, cfg.camera.height, cfg.camera.dfov_deg
        )
        self.T_fc = np.eye(4)
        self.T_fc[2, 3] = cfg.camera.flange_offset_m
        self.table = scene.Table(
            tuple(cfg.table.center), tuple(cfg.table.half_extents), cfg.table.height
        )
        xml = scene.build_scene(
            self.chain, objects, camera=self.cam, T_flange_cam=self.T_fc, table=self.table
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.renderer = scene.EyeInHandCamera(self.model, self.cam)

    def pair_q(self, xy, height_m: float, baseline_m: float):
        """Joint angles (q_left, q_right) of the views of ``pair``."""
        T_center = self.scene.look_down_pose(xy, self.table.height + height_m)
        return self.scene.stereo_pair_q(self.chain, self.T_fc, T_center, baseline_m)

    def pair(self, xy, height_m: float, baseline_m: float):
        """Left and right frames of a camera ``height_m`` above the table top at xy."""
        q_l, q_r = self.pair_q(xy, height_m, baseline_m)
        return self.renderer.render(q_l), self.renderer.render(q_r)


def layout(cfg: Config):
    """SceneObjects on a grid of 3 columns, 0.16 m apart, centred on the table."""
    from jaxgrasp.sim.scene import SceneObject

    objs = []
    n = len(cfg.objects)
    for i, o in enumerate(cfg.objects):
        rows, col = divmod(i, 3)
        n_rows = (n + 2) // 3
        xy = (
            cfg.table.center[0] + 0.16 * (rows - (n_rows - 1) / 2),
            cfg.table.center[1] + 0.16 * (col - 1),
        )
        hh = o.size[0] if o.shape == "sphere" else o.size[-1]
        objs.append(
            SceneObject(
                o.name,
                o.shape,
                tuple(o.size),
                (xy[0], xy[1], cfg.table.height + hh),
                material=o.material,
                rgba=tuple(o.rgba),
            )
        )
    return objs


def _disparity(cfg: Config, frame_l, frame_r, n_disp: int):
    import jaxgrasp as jg

    return jg.perception.stereo_disparity(
        frame_l.rgb,
        frame_r.rgb,
        num_disparities=n_disp,
        block_size=cfg.matcher.block_size,
        wls=cfg.matcher.wls,
        subpixel=cfg.matcher.subpixel,
    )


def calibrate(cfg: Config, baseline_m: float, out: Path, progress=None):
    """Paper C's calibration for one baseline: captures of the flat table (no objects) at the
    calibration distances, median disparity and median rendered depth over the central half of
    the image, curve fit; saved to out/calibration_<b>cm.json (or loaded from
    ``cfg.calibration_dir``: saved and reused). Returns (calibration, captures, numDisparities)."""
    import jaxgrasp as jg

    name = f"calibration_{100 * baseline_m:g}cm.json"
    if cfg.calibration_dir is not None:
        cal = jg.perception.DepthCalibration.load(Path(cfg.calibration_dir) / name)
        if abs(cal.baseline_m - baseline_m) > 1e-9:
            raise ValueError(f"{name} in calibration_dir is for baseline {cal.baseline_m} m")
        cal.save(out / name)
        if progress is not None:
            progress.update(len(cfg.calibration_distances_m))
        return cal, (np.array([]), np.array([])), cal.num_disparities
    rig = Rig(cfg, [])
    try:
        n_disp = num_disparities(cfg, baseline_m, rig.cam.fx)
        h, w = cfg.camera.height, cfg.camera.width
        centre = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4))
        d_med, z_med = [], []
        for z in cfg.calibration_distances_m:
            f_l, f_r = rig.pair(tuple(cfg.table.center), z, baseline_m)
            disp = _disparity(cfg, f_l, f_r, n_disp)
            d_med.append(float(np.nanmedian(disp[centre])))
            z_med.append(float(np.median(f_l.depth[centre])))
            if progress is not None:
                progress.update(1)
        cal = jg.perception.DepthCalibration.fit(
            d_med, z_med, num_disparities=n_disp, baseline_m=baseline_m
        )
        cal.save(out / name)
        return cal, (np.array(d_med), np.array(z_med)), n_disp
    finally:
        rig.renderer.close()


def media(cfg: Config, out: str | Path) -> list[str]:
    """The arm above the first object at the first distance (left image of the pair), beside
    what its camera sees (``media.arm_and_camera_view``)."""
    from jaxgrasp.sim import media as media_lib

    rig = Rig(cfg, layout(cfg))
    o = layout(cfg)[0]
    T_center = rig.scene.look_down_pose(
        o.pos[:2], rig.table.height + 2 * o.half_height + cfg.distances_m[0]
    )
    q_l, _ = rig.scene.stereo_pair_q(rig.chain, rig.T_fc, T_center, cfg.baselines_m[0])
    try:
        return media_lib.arm_and_camera_view(
            rig.renderer, q_l, (*o.pos[:2], rig.table.height + 0.2), out, distance=1.0
        )
    finally:
        rig.renderer.close()


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    import cv2
    from tqdm.auto import tqdm

    import jaxgrasp as jg

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    n_total = len(cfg.baselines_m) * (
        len(cfg.calibration_distances_m) + len(cfg.objects) * len(cfg.distances_m)
    )
    bar = tqdm(total=n_total, desc="margot-depth captures", disable=not progress)
    objs = layout(cfg)
    rig = Rig(cfg, objs)
    records, calibrations, times = [], {}, {k: [] for k in PAPER_TIMES_MS}
    kernel = np.ones((7, 7), np.uint8)  # erode the mask by 3 px: no depth edges in the median
    try:
        for b in cfg.baselines_m:
            cal, captures, n_disp = calibrate(cfg, b, out, bar)
            calibrations[b] = (cal, captures)
            for o in objs:
                gid = rig.renderer.geom_id(o.name)
                top = 2 * o.half_height
                for z in cfg.distances_m:
                    try:
                        f_l, f_r = rig.pair(o.pos[:2], top + z, b)
                    except ValueError as err:
                        raise ValueError(f"{o.name} at {z} m, baseline {b} m: {err}") from err
                    mask = cv2.erode((f_l.segmentation == gid).astype(np.uint8), kernel) > 0
                    if mask.sum() < 20:
                        raise RuntimeError(f"object {o.name} is not in view at {z} m")
                    t0 = time.perf_counter()
                    jg.perception.clahe(f_l.rgb)
                    times["preprocessing"].append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    full_mask = (f_l.segmentation == gid).astype(np.uint8) * 255
                    contour = jg.perception.largest_contour(full_mask)
                    jg.perception.shape_moments(contour)
                    times["geometric analysis"].append(time.perf_counter() - t0)
                    # grasp determination: every antipodal pair of the contour (jg.grasp), in
                    # metres at the object's true depth (the order of Table 6's modules)
                    pts, pmask = jg.grasp.pad_contours([contour])
                    scale = float(np.median(f_l.depth[mask])) / rig.cam.fx
                    grasp = lambda pts=pts, pmask=pmask, scale=scale: (  # noqa: E731
                        jg.grasp.antipodal_grasps(
                            pts, mask=pmask, scale=scale, **GRIPPER
                        ).score.block_until_ready()
                    )
                    if not times["grasp determination"]:
                        grasp()  # compile once (same shapes every capture)
                    t0 = time.perf_counter()
                    grasp()
                    times["grasp determination"].append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    disp = _disparity(cfg, f_l, f_r, n_disp)
                    d_obj = float(np.nanmedian(disp[mask]))
                    z_cal = float(cal.depth(d_obj))
                    times["depth"].append(time.perf_counter() - t0)
                    z_pin = float(
                        jg.perception.depth_from_disparity(
                            np.array(d_obj), focal_px=rig.cam.fx, baseline_m=b
                        )
                    )
                    z_true = float(np.median(f_l.depth[mask]))
                    records.append(
                        {
                            "object": o.name,
                            "material": o.material,
                            "baseline_m": b,
                            "distance_m": z,
                            "true_depth_m": z_true,
                            "calibrated_depth_m": z_cal,
                            "pinhole_depth_m": z_pin,
                            "valid_fraction": float(np.mean(np.isfinite(disp[mask]))),
                            "error_mm": 1e3 * abs(z_cal - z_true),
                            "pinhole_error_mm": 1e3 * abs(z_pin - z_true),
                        }
                    )
                    bar.update(1)
    finally:
        rig.renderer.close()
        bar.close()
    rows = _rows(cfg, records, times)
    figures = _figures(out, cfg, calibrations, records)
    scene = common.scene_media(media, cfg, out)
    setting = (
        f"simulated: MuJoCo renders of a {cfg.camera.width}x{cfg.camera.height} pinhole camera "
        f"(DFoV {cfg.camera.dfov_deg} deg) on the {cfg.robot} flange, camera looking straight "
        "down, baselines moved by jg.ik; objects on a random-dot textured table; SGBM + WLS"
        f"{' + sub-pixel refinement' if cfg.matcher.subpixel else ''}; per-object median over "
        "the renderer's segmentation mask; depth from paper C's calibration fitted on flat-table "
        "captures (saved as calibration_<b>cm.json)"
    )
    result = common.results_document(
        "margot-depth",
        cfg,
        rows,
        setting=setting,
        extra={
            "records": records,
            "calibrations": {f"{b:g}": dataclasses.asdict(c) for b, (c, _) in calibrations.items()},
            "figures": figures,
            "media": scene,
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(
        out, result, title="Paper C, Sec. 3.4 / Fig. 18 / Table 6: monocular depth"
    )
    return result


def _rows(cfg: Config, records: list[dict], times: dict) -> list[dict]:
    rows = []
    for b in cfg.baselines_m:
        rec = [r for r in records if r["baseline_m"] == b]
        err = np.array([r["error_mm"] for r in rec])
        pin = np.array([r["pinhole_error_mm"] for r in rec])
        tag = f"baseline {100 * b:g} cm, all objects"
        rows += [
            common.row(f"{tag}: depth error, mean", "mm", PAPER["mean_mm"], float(err.mean())),
            common.row(
                f"{tag}: depth error, median", "mm", PAPER["median_mm"], float(np.median(err))
            ),
            common.row(f"{tag}: depth error, max", "mm", PAPER["max_mm"], float(err.max())),
            common.row(f"{tag}: pinhole law (no calibration), mean", "mm", None, float(pin.mean())),
        ]
        for name in dict.fromkeys(r["object"] for r in rec):
            e = np.array([r["error_mm"] for r in rec if r["object"] == name])
            v = np.array([r["valid_fraction"] for r in rec if r["object"] == name])
            otag = f"baseline {100 * b:g} cm, {name}"
            rows += [
                common.row(f"{otag}: depth error, mean", "mm", None, float(e.mean())),
                common.row(f"{otag}: depth error, median", "mm", None, float(np.median(e))),
                common.row(f"{otag}: depth error, max", "mm", None, float(e.max())),
                common.row(f"{otag}: valid disparity share of mask", "fraction", None, v.mean()),
            ]
    for k, paper in PAPER_TIMES_MS.items():
        rows.append(
            common.row(f"module time: {k} (median)", "ms", paper, 1e3 * float(np.median(times[k])))
        )
    return rows


def _figures(out: Path, cfg: Config, calibrations: dict, records: list[dict]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for b, (cal, (d, z)) in calibrations.items():
        (line,) = ax.plot(d / cal.num_disparities, 100 * z, "o", label=f"b = {100 * b:g} cm")
        if d.size == 0:  # a reused calibration: the curve over the distances it was fitted for
            fb = cal.a * cal.num_disparities
            d = np.array(
                [fb / max(cfg.calibration_distances_m), fb / min(cfg.calibration_distances_m)]
            )
        dd = np.linspace(d.min() * 0.9, d.max() * 1.1, 100)
        ax.plot(dd / cal.num_disparities, 100 * cal.depth(dd), "-", color=line.get_color())
    ax.set_xlabel("normalised disparity d / numDisparities")
    ax.set_ylabel("depth [cm]")
    ax.set_title("Calibration curves (cf. paper C Fig. 18)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    names.append(common.save_png(fig, out, "fig18_calibration.png"))
    fig, ax = plt.subplots(figsize=(6, 4))
    for b in cfg.baselines_m:
        rec = [r for r in records if r["baseline_m"] == b]
        zs = sorted({r["distance_m"] for r in rec})
        med = [np.median([r["error_mm"] for r in rec if r["distance_m"] == z]) for z in zs]
        ax.plot(100 * np.array(zs), med, "o-", label=f"b = {100 * b:g} cm")
    ax.set_xlabel("distance camera -> object top [cm]")
    ax.set_ylabel("median depth error over objects [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    names.append(common.save_png(fig, out, "depth_error.png"))
    return names
