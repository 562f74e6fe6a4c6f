"""Reproduction of paper A's target localisation (Table 5) with the stereo-like eye-in-hand camera,
in simulation.

Simulated setting: the MELFA RV-3SD with a 640 x 480 C920-like camera (DFoV 78 deg) on its
flange, rendered by MuJoCo, looking down at a tray from 0.3 m. Each trial puts one target
(a beam, a sponge, a bottle seen from above, a prism, ...) at a random position and yaw in the
tray, takes the left image, moves the camera 100 mm along its x axis through ``jg.ik`` and takes
the right image (paper A's stereo-like pair). The pipeline is classical and uses no ground truth:
CLAHE, Otsu on the saturation channel + opening/closing, the largest contour (in place of
paper A's YOLO detector); paper A's block matching (normalised SAD,
left-right check, MME; eqs. 9-12) over the target's mask for depth; the top face is the part of
the mask within 4 mm of the nearest depth; its centroid, back-projected (eqs. 1-6), goes through
the frame chain camera -> flange -> base (eq. 24) with ``jg.fk`` and the hand-eye mount. The
mount is estimated by a simulated hand-eye calibration (``cv2.calibrateHandEye`` on captures of a
grid with pixel noise), so its error is part of the result, as it is on a real cell.
Orientation: the principal axis of the top face (elongated targets only), in the base frame.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.margot_depth import CameraConfig, ObjectConfig


@dataclasses.dataclass(frozen=True)
class TrayConfig:
    center: list[float] = dataclasses.field(default_factory=lambda: [0.38, 0.0])
    half_extents: list[float] = dataclasses.field(default_factory=lambda: [0.12, 0.16])
    wall_height: float = 0.04
    placement_radius_m: float = 0.04  # targets are placed within this distance of the centre


@dataclasses.dataclass(frozen=True)
class HandEyeConfig:
    n_poses: int = 20
    noise_px: float = 0.2  # corner noise of the simulated grid detections (0: use the true mount)


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "melfa_rv3sd"
    camera: CameraConfig = dataclasses.field(
        default_factory=lambda: CameraConfig(dfov_deg=78.0, flange_offset_m=0.05)
    )
    tray: TrayConfig = dataclasses.field(default_factory=TrayConfig)
    hand_eye: HandEyeConfig = dataclasses.field(default_factory=HandEyeConfig)
    camera_height_m: float = 0.3  # above the tray bottom (paper A: 270-300 mm)
    baseline_m: float = 0.1  # paper A's stereo-like shift
    block_size: int = 11
    max_target_height_m: float = 0.12  # bounds the disparity search
    max_mme: float = 0.15
    targets: list[ObjectConfig] = dataclasses.field(default_factory=list)
    elongated: list[str] = dataclasses.field(default_factory=list)  # orientation is scored on these
    n_trials: int = 200
    # "": the classical segmentation (Otsu on saturation). A saved learned detector's folder
    # (``learned_detector.save``, e.g. a detection-eye-in-hand run's detectors/adam): its most
    # confident box of the target's class, outlined by GrabCut, and every trial's target
    # painted a colour drawn independently of its class (the detection renders' TRAINING ranges)
    detector: str = ""
    detector_threshold: float = 0.3
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.detector and not (Path(self.detector) / "detector.json").is_file():
            raise ValueError(f"detector must be '' or a saved detector's folder (with "
                             f"detector.json), got {self.detector!r}")  # fmt: skip
        if not 0.0 < self.detector_threshold < 1.0:
            raise ValueError(f"detector_threshold must be in (0, 1), got {self.detector_threshold}")
        if self.experiment != "eye-in-hand-localization":
            raise ValueError(
                "experiment must be 'eye-in-hand-localization' for this reproduction, got "
                f"{self.experiment!r}"
            )
        if not self.targets:
            raise ValueError("targets must list at least one object")
        if self.n_trials < 1:
            raise ValueError(f"n_trials must be >= 1, got {self.n_trials}")
        names = {t.name for t in self.targets}
        if not set(self.elongated) <= names:
            raise ValueError(f"elongated must name targets, got {self.elongated} for {names}")
        if not 0.1 < self.camera_height_m < 1.0 or not 0 < self.baseline_m < 0.3:
            raise ValueError("camera_height_m must be in (0.1, 1) m and baseline_m in (0, 0.3) m")


PAPER = {"pos_mean_mm": 5.81, "pos_sd_mm": 2.70, "rot_mean_deg": 1.92, "rot_sd_deg": 1.06}
PARK = np.array([-1.0, -1.0, 0.0])  # where targets wait, out of view


def scene_model(cfg: Config, paintable: bool = False):
    """The localisation scene: (chain, camera, T_flange_cam (4, 4), SceneObjects parked out of
    view, compiled MjModel); ``paintable`` puts the targets' colours in their materials."""
    import mujoco

    import jaxgrasp as jg
    from jaxgrasp.sim import scene

    chain = jg.robots.load(cfg.robot)
    cam = jg.perception.PinholeCamera.from_dfov(
        cfg.camera.width, cfg.camera.height, cfg.camera.dfov_deg
    )
    T_fc = np.eye(4)
    T_fc[2, 3] = cfg.camera.flange_offset_m
    objs = [
        scene.SceneObject(
            t.name,
            t.shape,
            tuple(t.size),
            tuple(PARK + [0.3 * i, 0, 0.1]),
            material=t.material,
            rgba=tuple(t.rgba),
            paintable=paintable,
        )
        for i, t in enumerate(cfg.targets)
    ]
    tx, ty = cfg.tray.half_extents
    table = scene.Table(
        center=tuple(cfg.tray.center),
        half_extents=(tx + 0.2, ty + 0.25),
        height=0.0,
        tray=(tx, ty, cfg.tray.wall_height),
    )
    xml = scene.build_scene(chain, objs, camera=cam, T_flange_cam=T_fc, table=table)
    model = mujoco.MjModel.from_xml_string(xml)
    return chain, cam, T_fc, objs, model


def paint_target(model, name: str, rng: np.random.Generator) -> None:
    """Paint object ``name`` (of a paintable ``scene_model``) a colour from the detection
    renders' TRAINING ranges."""
    from jaxgrasp.sim import detection_data as dd

    model.mat_rgba[model.material(f"{name}_mat").id, :3] = dd.random_colour(rng)


def _yaw_of_axis(R_base_cam: np.ndarray, theta_img: float) -> float:
    """World yaw [rad] of an image direction at angle theta (x right, y down) for a camera whose
    optical axis is vertical."""
    v = R_base_cam @ np.array([np.cos(theta_img), np.sin(theta_img), 0.0])
    return float(np.arctan2(v[1], v[0]))


def _angle_mod_pi(a: float) -> float:
    """|a| folded into [0, pi/2]: the axis of a symmetric shape has no direction."""
    a = abs((a + np.pi / 2) % np.pi - np.pi / 2)
    return float(a)


def localise(cfg: Config, left_rgb, right_rgb, cam, chain, q_left, T_flange_cam: np.ndarray,
             detector=None, target: str | None = None):  # fmt: skip
    """The pipeline on one pair: (position of the top-face centre in the base frame [m], yaw of
    the major axis [rad], diagnostics). The target's region comes from the classical
    segmentation, or from ``detector`` (its most confident detection labelled ``target``).
    Raises ValueError when nothing is found."""
    import cv2

    import jaxgrasp as jg
    from jaxgrasp.sim import scene

    P = jg.perception
    if detector is not None:
        found = [d for d in detector.detect(left_rgb) if d.label == target]
        if not found:
            raise ValueError(f"the detector found no {target}")
        region = max(found, key=lambda d: d.confidence).mask.astype(np.uint8) * 255
    else:
        # Otsu on the saturation channel (the targets are coloured, the tray and the shadows
        # grey; on brightness, shadow / tray / target make three levels and Otsu splits the
        # wrong pair), blurred so that surface texture does not split a target into specks.
        sat = cv2.cvtColor(P.clahe(left_rgb), cv2.COLOR_RGB2HSV)[..., 1]
        mask = P.clean_mask(P.otsu_mask(cv2.GaussianBlur(sat, (0, 0), 2.5)), open_px=5,
                            close_px=9)  # fmt: skip
        contour = P.largest_contour(mask)
        region = np.zeros_like(mask)
        cv2.drawContours(region, [contour.reshape(-1, 1, 2)], -1, 255, thickness=-1)
    # search only the disparities of the tray's depth range, on the rows of the target
    ys = np.nonzero(region.any(axis=1))[0]
    z = P.stereo_depth(
        left_rgb,
        right_rgb,
        cam,
        baseline_m=cfg.baseline_m,
        z_near_m=cfg.camera_height_m - cfg.max_target_height_m,
        z_far_m=cfg.camera_height_m + 0.02,
        block_size=cfg.block_size,
        max_mme=cfg.max_mme,
        rows=(ys[0] - 2 * cfg.block_size, ys[-1] + 2 * cfg.block_size + 1),
    )
    face = P.top_face(z, region > 0, cam)  # raises ValueError when there is no depth
    p_cam, top = face.p_cam, face.mask
    p_base = P.camera_to_base(p_cam, chain, q_left, T_flange_cam)  # eq. 24, through jg.fk
    T_base_cam = scene.camera_pose(chain, q_left, T_flange_cam)
    # orientation from the whole silhouette (paper A's ellipse fit): its outline is sharp, the
    # top face's (from depth) is not
    sil = P.shape_moments(region)
    yaw = _yaw_of_axis(T_base_cam[:3, :3], sil.theta)
    return p_base, yaw, {"top_pixels": int(top.sum()), "eccentricity": sil.eccentricity}


def media(cfg: Config, out: str | Path) -> list[str]:
    """The arm above the tray (left image of the pair) with the first target at the tray's
    centre, beside what the eye-in-hand camera sees (``media.arm_and_camera_view``)."""
    from jaxgrasp.sim import media as media_lib
    from jaxgrasp.sim import scene

    chain, cam, T_fc, objs, model = scene_model(cfg)
    cx, cy = cfg.tray.center
    T_center = scene.look_down_pose((cx, cy), cfg.camera_height_m)
    q_left, _ = scene.stereo_pair_q(chain, T_fc, T_center, cfg.baseline_m)
    eye = scene.EyeInHandCamera(model, cam)
    o = objs[0]
    bid = model.geom_bodyid[eye.geom_id(o.name)]
    model.body_pos[bid] = [cx, cy, o.half_height]
    try:
        return media_lib.arm_and_camera_view(
            eye, q_left, (cx, cy, 0.15), out, distance=1.1, azimuth=135.0
        )
    finally:
        eye.close()


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    import jaxgrasp as jg
    from jaxgrasp.sim import hand_eye, scene

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    chain, cam, T_fc, objs, model = scene_model(cfg, paintable=bool(cfg.detector))
    detector = None
    if cfg.detector:
        from jaxgrasp.experiments import learned_detector

        detector = learned_detector.load(cfg.detector, score_threshold=cfg.detector_threshold,
                                         masks="grabcut")  # fmt: skip
    rng = np.random.default_rng(cfg.seeds[0])
    cx, cy = cfg.tray.center
    T_center = scene.look_down_pose((cx, cy), cfg.camera_height_m)
    q_left, q_right = scene.stereo_pair_q(chain, T_fc, T_center, cfg.baseline_m)
    # hand-eye calibration of the mount (what the frame chain uses); images use the true one
    if cfg.hand_eye.noise_px > 0:
        T_base_target = np.eye(4)
        T_base_target[:3, 3] = [cx, cy, 0.0]
        A, B = hand_eye.captures(
            chain,
            T_fc,
            cam,
            q_left,
            T_base_target,
            n_poses=cfg.hand_eye.n_poses,
            noise_px=cfg.hand_eye.noise_px,
            seed=cfg.seeds[0],
        )
        T_fc_est = jg.perception.hand_eye(A, B)
    else:
        T_fc_est = T_fc
    he_t_mm = 1e3 * float(np.linalg.norm(T_fc_est[:3, 3] - T_fc[:3, 3]))
    renderer = scene.EyeInHandCamera(model, cam)
    body_ids = {o.name: model.geom_bodyid[renderer.geom_id(o.name)] for o in objs}
    records = []
    try:
        for trial in tqdm(range(cfg.n_trials), desc="localisations", disable=not progress):
            k = int(rng.integers(len(objs)))
            o = objs[k]
            r, phi = cfg.tray.placement_radius_m * np.sqrt(rng.random()), 2 * np.pi * rng.random()
            pos = np.array([cx + r * np.cos(phi), cy + r * np.sin(phi), o.half_height])
            yaw = float(rng.uniform(-np.pi, np.pi))
            bid = body_ids[o.name]
            if detector is not None:  # its colour says nothing of its class
                paint_target(model, o.name, np.random.default_rng((cfg.seeds[0], trial, 1)))
            park = model.body_pos[bid].copy()
            model.body_pos[bid] = pos
            model.body_quat[bid] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
            try:
                left = renderer.render(q_left).rgb
                right = renderer.render(q_right).rgb
            finally:
                model.body_pos[bid] = park
            t0 = time.perf_counter()
            truth = pos + [0, 0, o.half_height]
            rec = {"trial": trial, "target": o.name, "truth_m": truth.tolist(), "yaw_rad": yaw}
            try:
                p_est, yaw_est, diag = localise(cfg, left, right, cam, chain, q_left, T_fc_est,
                                                detector, o.name)  # fmt: skip
                rec.update(
                    found=True,
                    estimate_m=p_est.tolist(),
                    pos_err_mm=1e3 * float(np.linalg.norm(p_est - truth)),
                    depth_err_mm=1e3 * float(abs(p_est[2] - truth[2])),
                    seconds=time.perf_counter() - t0,
                    **diag,
                )
                if o.name in cfg.elongated:
                    rec["rot_err_deg"] = float(np.rad2deg(_angle_mod_pi(yaw_est - yaw)))
            except ValueError as err:
                rec.update(found=False, reason=str(err))
            records.append(rec)
    finally:
        renderer.close()
    rows = _rows(cfg, records, he_t_mm)
    figures = _figures(out, records)
    scene_pictures = common.scene_media(media, cfg, out)
    segmentation = (
        f"the learned detector {cfg.detector} (GrabCut outline) on targets coloured "
        "independently of their class"
        if cfg.detector
        else "classical segmentation (CLAHE, Otsu on saturation)"
    )
    setting = (
        f"simulated: MuJoCo renders of a {cfg.camera.width}x{cfg.camera.height} pinhole camera "
        f"(DFoV {cfg.camera.dfov_deg} deg) on the {cfg.robot} flange, "
        f"{1e3 * cfg.camera_height_m:.0f} mm above a tray, {1e3 * cfg.baseline_m:.0f} mm "
        "stereo-like shift by jg.ik; one target per trial at a random position and yaw; "
        f"{segmentation}, paper A's block matching, frame "
        f"chain through jg.fk and a hand-eye mount calibrated with {cfg.hand_eye.noise_px} px "
        "corner noise"
    )
    result = common.results_document(
        "eye-in-hand-localization",
        cfg,
        rows,
        setting=setting,
        extra={
            "records": records,
            "hand_eye_translation_error_mm": he_t_mm,
            "figures": figures,
            "media": scene_pictures,
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(out, result, title="Paper A, Table 5: eye-in-hand target localisation")
    return result


def _rows(cfg: Config, records: list[dict], he_t_mm: float) -> list[dict]:
    found = [r for r in records if r["found"]]
    if not found:
        raise RuntimeError("no target was localised: check the scene and the pipeline settings")
    pos = np.array([r["pos_err_mm"] for r in found])
    rot = np.array([r["rot_err_deg"] for r in found if "rot_err_deg" in r])
    dep = np.array([r["depth_err_mm"] for r in found])
    rows = [
        common.row("localisations attempted", "count", 14, len(records)),
        common.row("targets found", "fraction", None, len(found) / len(records)),
        common.row("position error, mean", "mm", PAPER["pos_mean_mm"], pos.mean()),
        common.row(
            "position error, sd", "mm", PAPER["pos_sd_mm"], pos.std(ddof=1) if len(pos) > 1 else 0.0
        ),
        common.row("position error, median", "mm", None, np.median(pos)),
        common.row("position error, p95", "mm", None, np.percentile(pos, 95)),
        common.row("depth (z) error, mean", "mm", None, dep.mean()),
        common.row("hand-eye calibration: mount translation error", "mm", None, he_t_mm),
        common.row(
            "time per localisation (segmentation + block matching), median",
            "s",
            0.16,
            float(np.median([r["seconds"] for r in found])),
        ),
    ]
    if rot.size:
        rows += [
            common.row(
                "orientation error (elongated targets), mean",
                "deg",
                PAPER["rot_mean_deg"],
                rot.mean(),
            ),
            common.row(
                "orientation error (elongated targets), sd",
                "deg",
                PAPER["rot_sd_deg"],
                rot.std(ddof=1) if len(rot) > 1 else 0.0,
            ),
        ]
    for name in dict.fromkeys(r["target"] for r in records):
        e = [r["pos_err_mm"] for r in found if r["target"] == name]
        if e:
            rows.append(common.row(f"{name}: position error, mean", "mm", None, float(np.mean(e))))
    return rows


def _figures(out: Path, records: list[dict]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = [r for r in records if r["found"]]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].hist([r["pos_err_mm"] for r in found], bins=30)
    axes[0].set_xlabel("position error [mm]")
    axes[0].set_ylabel("trials")
    rot = [r["rot_err_deg"] for r in found if "rot_err_deg" in r]
    if rot:
        axes[1].hist(rot, bins=30)
    axes[1].set_xlabel("orientation error [deg]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return [common.save_png(fig, out, "localization_errors.png")]
