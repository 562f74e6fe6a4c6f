"""Paper C's whole pipeline (MARGOT, Secs. 3.1-3.4, Table 6), in simulation: capture ->
tracking -> CLAHE -> segmentation -> mask post-processing -> contour -> grasp points ->
monocular depth -> the grasp executed in MuJoCo physics.

Simulated setting: the PRBT 6 with a 640 x 480 C270-like camera (DFoV 55 deg) on its flange
descends from 45 to 35 cm over a metallic mat on which one of the metallic parts (a brushed
block, a polished cylinder, a brushed hexagonal nut-like prism; sizes in the config) lies at a
random place and yaw among two distractors (a polished bolt and a grey matte block of low
contrast). Per trial:

1. capture: the descent's frames (MuJoCo renders); the operator's selection is the part's true
   box in the first frame (paper C's operator picks the target);
2. tracking: ``perception.track.Tracker`` (MedianFlow, which scales its box with the descent,
   with SIFT re-acquisition) follows it down;
3. CLAHE on the last frame; 4. segmentation: the trained U2Net on the square ROI around the
   tracked box (``salient_segmenter``, the committed ``margot-segmentation`` network), Otsu,
   opening + closing, blur;
5. geometric analysis: the largest contour and its moments;
6. monocular depth: the camera moved 3 cm along its x axis by ``jg.ik``, SGBM + WLS, the median
   disparity over the (eroded) mask through paper C's calibration (fitted in the run on flat
   table captures at 30-50 cm);
7. grasp determination: ``jg.grasp.antipodal_grasps`` on the contour (paper C's friction,
   parallelism, uniformity and centroid-distance terms; steel mu 0.5), its contact points
   back-projected at the measured depth into the robot's base frame;
8. execution: the PRBT's reach is checked by ``jg.ik`` for the pre-grasp (10 cm above) and the
   grasp pose of its two-finger gripper (TCP 0.15 m beyond the flange); the grasp itself runs
   as an MJX trial of the parallel-jaw gripper (``sim.grasp_trials``: descend, close, lift
   10 cm, shake, hold), the part at its true pose, pads at its mid-height.

Success: physics success, reachable, and every module gave its output. Paper C reports errors,
not a success rate: both are here, with Table 6's module times (median ms on this machine; the
capture's time is the simulator's render of one frame, not a camera's read-out).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.grasp_setup import GripperConfig
from jaxgrasp.experiments.margot_cell import Cell, execute, perceive, reachable
from jaxgrasp.experiments.margot_depth import CameraConfig, TableConfig

PAPER_TABLE6_MS = {
    "tracking": 20.0,
    "preprocessing": 1.0,
    "segmentation": 80.0,
    "geometric analysis": 5.0,
    "grasp determination": 30.0,
    "capture": 10.0,
    "depth": 5.0,
}


@dataclasses.dataclass(frozen=True)
class PartConfig:
    name: str
    shape: str  # box, cylinder or prism (sides 6)
    size: list[float]
    material: str = "brushed"
    mass: float = 0.15


def _default_parts() -> list[PartConfig]:
    return [
        PartConfig("block", "box", [0.03, 0.018, 0.015]),
        PartConfig("cylinder", "cylinder", [0.02, 0.02], "metallic"),
        PartConfig("nut", "prism", [0.024, 0.012]),
    ]


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "prbt6"
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    table: TableConfig = dataclasses.field(default_factory=TableConfig)
    parts: list[PartConfig] = dataclasses.field(default_factory=_default_parts)
    trials: int = 201
    segmenter: str = "experiments/results/margot_segmentation_cpu/segmenters/finetuned"
    tracker: str = "medianflow"
    heights_m: list[float] = dataclasses.field(default_factory=lambda: [0.45, 0.35])
    n_frames: int = 5
    baseline_m: float = 0.03
    placement_m: float = 0.03  # the part lies within +- this of the table centre
    mu: float = 0.5  # steel on steel (paper C, Table 5)
    pad_length_m: float = 0.02
    tcp_offset_m: float = 0.15  # the gripper's TCP beyond the flange
    gripper: GripperConfig = dataclasses.field(default_factory=lambda: GripperConfig(0.09))
    friction: float = 0.5
    chunk: int = 67  # MJX trials per compiled rollout
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        from jaxgrasp.perception.track import TRACKERS

        if self.experiment != "margot-grasp":
            raise ValueError(f"experiment must be 'margot-grasp', got {self.experiment!r}")
        if self.trials < 1 or self.n_frames < 2 or self.chunk < 1:
            raise ValueError("trials and chunk must be >= 1 and n_frames >= 2")
        if self.tracker not in TRACKERS:
            raise ValueError(f"tracker must be one of {TRACKERS}, got {self.tracker!r}")
        if not self.parts or any(p.shape not in ("box", "cylinder", "prism") for p in self.parts):
            raise ValueError("parts must list boxes, cylinders or prisms")
        if len(self.heights_m) != 2 or min(self.heights_m) < 0.3 or self.baseline_m <= 0:
            raise ValueError("heights_m must be (start, end) >= 0.3 m; baseline_m > 0")


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    import json

    from tqdm.auto import tqdm

    from jaxgrasp.io import write_text_atomic
    from jaxgrasp.stats import wilson_interval

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    log = out / "trials.jsonl"  # one line per trial: the resume point
    done = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    records = {d["trial"]: d for d in done if d.get("config") == dataclasses.asdict(cfg)}
    times = {k: [] for k in PAPER_TABLE6_MS}
    cell = Cell(cfg)
    try:
        cell.calibrate(out)
        for i in tqdm(range(cfg.trials), desc="margot-grasp trials", disable=not progress):
            if i in records:
                continue
            k = i % len(cfg.parts)
            pose = cell.place(np.random.default_rng([cfg.seeds[0], i]), k)
            tm = {key: [] for key in PAPER_TABLE6_MS}
            seen = perceive(cell, k, tm)
            records[i] = {
                "trial": i,
                "part": k,
                "pose": pose.tolist(),
                **{f: np.asarray(v).tolist() for f, v in seen._asdict().items()},
                "times": tm,
                "config": dataclasses.asdict(cfg),
            }
            write_text_atomic(log, "".join(json.dumps(records[j]) + "\n" for j in sorted(records)))
    finally:
        cell.close()
    rec = [records[j] for j in sorted(records)]
    for r in rec:
        for key, v in r["times"].items():
            times[key] += v
    ok = np.array([r["ok"] for r in rec])
    grasp = np.array([r["grasp"] for r in rec])
    pose = np.array([r["pose"] for r in rec])
    part = np.array([r["part"] for r in rec])
    depth = np.array([r["depth_m"] for r in rec], float)
    # the pads' centre: halfway between the mat and the part's top as the depth puts it
    surface = cfg.table.height + 0.004
    cam_z = cell.T_base_cam[2, 3]
    pz = cfg.gripper.build().pad_half[2]
    top = np.where(np.isfinite(depth), cam_z - depth, surface + 0.02)
    pad_z = np.maximum(0.5 * (top + surface), surface + pz + 0.002)
    reach = np.zeros(len(rec), bool)
    reach[ok] = reachable(cell, grasp[ok], pad_z[ok])
    physics = np.zeros(len(rec), bool)
    for k in range(len(cfg.parts)):
        sel = part == k
        physics[sel] = execute(cfg, k, pose[sel], np.where(ok[sel, None], grasp[sel], 0.0))
    success = physics & ok & reach
    rows, summary = _rows(cfg, rec, success, reach, times, wilson_interval)
    setting = (
        f"simulated: MuJoCo renders of the {cfg.robot}'s {cfg.camera.width}x{cfg.camera.height} "
        f"camera (DFoV {cfg.camera.dfov_deg} deg) descending {cfg.heights_m[0]}-"
        f"{cfg.heights_m[1]} m over a metallic mat; {len(rec)} trials on "
        f"{', '.join(p.name for p in cfg.parts)} (metallic) among two distractors; "
        f"{cfg.tracker} + SIFT, CLAHE, the trained U2Net ({cfg.segmenter}), contour, "
        f"{100 * cfg.baseline_m:g} cm monocular depth, antipodal grasp; the PRBT's reach by "
        "jg.ik, the grasp as an MJX trial of a parallel-jaw gripper at the part's true pose"
    )
    result = common.results_document(
        "margot-grasp",
        cfg,
        rows,
        setting=setting,
        extra={
            "summary": summary,
            "success": success.tolist(),
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(
        out, result, title="Paper C: the whole pipeline and Table 6", sections=_table6_md(times)
    )
    return result


def _rows(cfg: Config, rec: list, success, reach, times: dict, wilson) -> tuple[list, dict]:
    n = len(rec)
    lo, hi = wilson(int(success.sum()), n)
    rows = [
        common.row(f"grasp success, {n} trials", "fraction", None, success.mean()),
        common.row("grasp success, 95% CI low", "fraction", None, lo),
        common.row("grasp success, 95% CI high", "fraction", None, hi),
    ]
    part = np.array([r["part"] for r in rec])
    for k, p in enumerate(cfg.parts):
        sel = part == k
        rows.append(
            common.row(
                f"{p.name}: grasp success ({int(sel.sum())} trials)",
                "fraction",
                None,
                success[sel].mean(),
            )
        )
    why = [r["failure"] for r in rec]
    ok = np.array([r["ok"] for r in rec])
    summary = {
        "failures": {w: why.count(w) for w in sorted(set(why)) if w},
        "unreachable": int((ok & ~reach).sum()),
    }
    centre = np.array([r["centre_xy"] for r in rec], float)
    true = np.array([r["pose"] for r in rec])[:, :2]
    e_mm = 1e3 * np.hypot(*(centre - true).T)
    e_mm = e_mm[np.isfinite(e_mm)]
    dz_mm = 1e3 * np.abs(np.array([r["depth_m"] - r["true_depth_m"] for r in rec], float))
    dz_mm = dz_mm[np.isfinite(dz_mm)]
    if e_mm.size:  # trials that got as far as a mask
        rows += [
            common.row("part centre (mask centroid) error, median", "mm", None, np.median(e_mm)),
            common.row(
                "part centre (mask centroid) error, 95th percentile",
                "mm",
                None,
                np.percentile(e_mm, 95),
            ),
        ]
    if dz_mm.size:
        rows += [
            common.row("depth error, mean", "mm", 6.0, dz_mm.mean()),
            common.row("depth error, max", "mm", 13.0, dz_mm.max()),
        ]
    rows += [
        common.row(
            "segmentation IoU with the true mask, mean",
            "",
            None,
            np.mean([r["mask_iou"] for r in rec]),
        ),
        common.row(
            "tracked box IoU at the last frame, mean",
            "",
            None,
            np.mean([r["track_iou"] for r in rec]),
        ),
    ]
    for key, paper in PAPER_TABLE6_MS.items():
        if times[key]:  # a module no trial reached has no time
            rows.append(
                common.row(
                    f"Table 6: {key} (median)", "ms", paper, 1e3 * float(np.median(times[key]))
                )
            )
    return rows, summary


def _table6_md(times: dict) -> str:
    lines = [
        "",
        "## Table 6: module times (median over the trials)",
        "",
        "| module | ours [ms] | paper C [ms] |",
        "|---|---|---|",
    ]
    for key, paper in PAPER_TABLE6_MS.items():
        ours = f"{1e3 * float(np.median(times[key])):.1f}" if times[key] else "-"
        lines.append(f"| {key} | {ours} | {paper:g} |")
    return "\n".join(lines) + "\n"
