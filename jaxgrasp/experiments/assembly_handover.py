"""Paper D end to end on the simulated assembly cell (Secs. 3-4, Figs. 11-12): a request for one
of the five parts and tools -> the cell's camera image -> the SSD -> the part's boxes -> the
homography -> the grasp -> the self-supervised IK MLP's joints (alone, as paper D ran it, and
refined by ``ik_mlp.refine``) -> reach 100 mm above, descend (detecting frame by frame), close,
lift, carry -> the part handed over.

Simulated setting (``jaxgrasp.sim.assembly_cell``): the e.DO beside a table, paper D's five parts
and tools as compounds of MuJoCo primitives that the parallel jaw really holds (masses, friction),
among the Allen key, wrench and pliers that the SSD never saw in training; the fixed 1280 x 720
camera above the table; the image -> table homography from four marks on the table. Stages, each
kept in the run folder and resumed:

1. detector/: ``jaxgrasp reproduce detection-assembly`` (its config, by default
   configs/detection_assembly.yaml): paper D's SSD trained from scratch on the cell's renders,
   scored with COCO metrics;
2. ik/: paper D's IK MLP (the residual sine network of configs/ik_mlp_paper.yaml) trained
   self-supervised on the cell's side of the workspace (``IKConfig``);
3. requests.jsonl: per request a random layout (3-5 parts, 1-3 distractors), a random part among
   those laid out, served once with the MLP alone and once refined, from the same layout.

Metrics: the right part detected and no distractor taken (the ground truth under the chosen
boxes), grasp (lifted > 5 cm) and handover success (still held at the handover pose), the TCP's
error at the grasp against the planned grasp (the IK's: paper D's 15 mm / 1.5 deg) and against
the part's true grasp (perception and IK), and detection accuracy against the TCP's height in
the descent (paper D's Fig. 12; ``descent_frames`` detections in each refined execution's
descent). Units: metres and radians in the records, mm / deg in the rows.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.assembly_pipeline import Choice

VARIANTS = ("mlp", "refined")  # paper D's MLP alone; its prediction refined by ik_mlp.refine


@dataclasses.dataclass(frozen=True)
class DetectorConfig:
    """The detection reproduction that trains the SSD (its config file: a name in the
    package's configs or a path) and the confidence below which its boxes are dropped (the
    pipeline's ``choice`` takes from the rest). ``kind: truth``
    reads the segmentation render instead (``assembly_pipeline.TruthDetector``, the upper
    bound of perception; no SSD is trained)."""

    kind: str = "ssd"  # ssd | truth
    config: str = "detection_assembly.yaml"
    overrides: list[str] = dataclasses.field(default_factory=list)
    score_threshold: float = 0.1


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Paper D's IK MLP: the ik-mlp reproduction's config and model, with overrides. The
    default trains it on the cell's side of paper D's 1 m cube (x >= -0.1 m, z <= 0.5 m): one
    network over the whole annulus around the base must switch IK branch somewhere, and on the
    full cube that switch fell on the table (docs/assembly.md)."""

    config: str = "ik_mlp_paper.yaml"
    model: str = "residual_sine"
    overrides: list[str] = dataclasses.field(
        default_factory=lambda: ["task.cube_lo=[-0.1,-0.55,0.0]", "task.cube_hi=[0.6,0.55,0.5]"]
    )
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    detector: DetectorConfig = dataclasses.field(default_factory=DetectorConfig)
    choice: Choice = dataclasses.field(default_factory=Choice)  # assembly_pipeline.Choice
    ik: IKConfig = dataclasses.field(default_factory=IKConfig)
    requests: int = 300
    parts: list[int] = dataclasses.field(default_factory=lambda: [3, 5])  # per layout (lo, hi)
    distractors: list[int] = dataclasses.field(default_factory=lambda: [1, 3])
    refine_steps: int = 5
    descent_frames: int = 8  # detections during the 1 s descent
    height_bins_m: list[float] = dataclasses.field(
        default_factory=lambda: [0.02, 0.05, 0.08, 0.11, 0.14]
    )
    video_fps: float = 10.0
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        from jaxgrasp.sim.assembly_cell import DISTRACTORS, PART_NAMES

        if self.experiment != "assembly-handover":
            raise ValueError(f"experiment must be 'assembly-handover', got {self.experiment!r}")
        if self.requests < 1 or self.refine_steps < 1 or self.descent_frames < 1:
            raise ValueError("requests, refine_steps and descent_frames must be >= 1")
        for name, (lo, hi), least, most in (
            ("parts", self.parts, 1, len(PART_NAMES)),
            ("distractors", self.distractors, 0, len(DISTRACTORS)),
        ):
            if not least <= lo <= hi <= most:
                raise ValueError(f"{name} must be (lo, hi) with {least} <= lo <= hi <= {most}, "
                                 f"got {[lo, hi]}")  # fmt: skip
        if self.detector.kind not in ("ssd", "truth"):
            raise ValueError(f"detector.kind must be 'ssd' or 'truth', got {self.detector.kind!r}")
        if not 0 < self.detector.score_threshold < 1:
            raise ValueError("detector.score_threshold must be in (0, 1)")
        if len(self.height_bins_m) < 2 or np.any(np.diff(self.height_bins_m) <= 0):
            raise ValueError("height_bins_m must be >= 2 increasing heights [m]")


def _config_path(name: str) -> str:
    from jaxgrasp.experiments import CONFIG_DIR

    return str(CONFIG_DIR / name) if "/" not in name else name


def detector_config(cfg: Config):
    """The detection reproduction's config the SSD is trained under."""
    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import detection

    d = config_lib.load(_config_path(cfg.detector.config), detection.Config, cfg.detector.overrides)
    if not d.data.scene.startswith("assembly-d"):
        raise ValueError(f"detector.config must train on an assembly scene, got {d.data.scene!r}")
    return d


def ik_config(cfg: Config):
    """The ik-mlp reproduction's config of the IK MLP."""
    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import ik_mlp

    c = config_lib.load(_config_path(cfg.ik.config), ik_mlp.Config, cfg.ik.overrides)
    if c.robot != "edo" or c.task.orientation_axis != "z":
        raise ValueError("ik.config must be paper D's task (the e.DO, the z axis)")
    if cfg.ik.model not in [m.name for m in c.models]:
        raise ValueError(f"ik.model must be one of {[m.name for m in c.models]}")
    return c


def train_detector(cfg: Config, out: Path, progress: bool) -> tuple:
    """(LearnedDetector, the detection run's results) of stage 1; a finished run is read back."""
    from jaxgrasp.experiments import detection
    from jaxgrasp.experiments import learned_detector as ld

    dcfg = detector_config(cfg)
    folder = out / "detector"
    done = folder / "results.json"
    result = json.loads(done.read_text()) if done.is_file() else None
    if result is None or result.get("config") != common.plain(dataclasses.asdict(dcfg)):
        result = detection.run(dcfg, folder, progress=progress)
    opt = dcfg.train.optimisers[0]
    detector = ld.load(folder / "detectors" / opt, score_threshold=cfg.detector.score_threshold)
    return detector, result


def train_ik(cfg: Config, out: Path, progress: bool) -> tuple:
    """(IKNet, {"pos_mm", "rot_deg"}: mean test errors) of stage 2 (resumed from its
    checkpoints; a finished training is read back)."""
    from jaxgrasp.experiments import assembly_pipeline as ap
    from jaxgrasp.experiments import ik_mlp as E
    from jaxgrasp.learning import ik_mlp
    from jaxgrasp.learning.train import Trainer, TrainSettings

    c = ik_config(cfg)
    m = next(m for m in c.models if m.name == cfg.ik.model)
    task = E.task_from_config(c)
    n_train, train, test, _ = E.split_poses(c, task)
    model = E.model_from_config(m, task)
    trainer = Trainer(model, task, TrainSettings(**dataclasses.asdict(c.train)), n_train)
    ckpt = out / "ik" / "checkpoints" / E.run_id(c, m, cfg.ik.seed)
    res = trainer.fit(cfg.ik.seed, train, test, checkpoint_dir=str(ckpt), progress=progress)
    pos_mm, rot_deg = (np.asarray(v) for v in ik_mlp.errors(model, res.params, task, *test))
    return ap.IKNet(model, res.params, task), {"pos_mm": float(pos_mm.mean()),
                                               "rot_deg": float(rot_deg.mean())}  # fmt: skip


def layout(cfg: Config, cell, i: int) -> tuple[dict, str]:
    """Request i's layout (name -> (x, y, yaw)) and the part asked for (deterministic in the
    first seed and i)."""
    from jaxgrasp.sim.assembly_cell import PART_NAMES

    rng = np.random.default_rng([cfg.seeds[0], i])
    n_parts = int(rng.integers(cfg.parts[0], cfg.parts[1] + 1))
    n_distractors = int(rng.integers(cfg.distractors[0], cfg.distractors[1] + 1))
    poses = cell.random_layout(rng, n_parts, n_distractors)
    placed = [n for n in poses if n in PART_NAMES]
    return poses, str(placed[int(rng.integers(len(placed)))])


def record(outcome) -> dict:
    """A RequestOutcome as JSON data (metres, radians)."""
    from jaxgrasp.sim.assembly_cell import DISTRACTORS

    h = outcome.handover
    distractors = {o.name for o in DISTRACTORS}
    return {
        "found": outcome.found,
        "right_part": outcome.found and all(n == outcome.part for n in outcome.chosen_objects),
        "distractor_taken": any(n in distractors for n in outcome.chosen_objects),
        "chosen_objects": list(outcome.chosen_objects),
        "grasp_error_m": outcome.grasp_error_m,
        "tcp_pos_err_m": outcome.tcp_pos_err_m,
        "tcp_rot_err_rad": outcome.tcp_rot_err_rad,
        "tcp_true_err_m": outcome.tcp_true_err_m,
        "executed": h is not None,
        "lifted": bool(h is not None and h.lifted),
        "handed_over": bool(h is not None and h.handed_over),
        "descent": [list(f) for f in outcome.descent],
    }


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    from jaxgrasp.experiments import assembly_handover_report as report
    from jaxgrasp.experiments import assembly_pipeline as ap
    from jaxgrasp.io import write_text_atomic
    from jaxgrasp.sim.assembly_cell import AssemblyCell

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cell = AssemblyCell()
    try:
        if cfg.detector.kind == "ssd":
            detector, detection = train_detector(cfg, out, progress)
            detection_map50 = {k: m["test"]["map50"] for k, m in detection["models"].items()}
            seen_by = f"the SSD ({detection['config']['data']['train_images']} renders)"
        else:
            detector, detection_map50 = ap.TruthDetector(cell), None
            seen_by = "the segmentation render (no detector: perception's upper bound)"
        t_detector = time.perf_counter() - t0
        net, ik_test = train_ik(cfg, out, progress)
        t_ik = time.perf_counter() - t0 - t_detector
        log = out / "requests.jsonl"  # one line per request: the resume point
        key = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "quick"}
        done = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
        records = {d["request"]: d for d in done if d.get("config") == common.plain(key)}
        t1 = time.perf_counter()
        choice = cfg.choice
        H = cell.calibrate()
        calibration = cell.table_error(H)
        for i in tqdm(range(cfg.requests), desc="assembly-handover requests",
                      disable=not progress):  # fmt: skip
            if i in records:
                continue
            poses, part = layout(cfg, cell, i)
            rec = {"request": i, "part": part, "poses": poses}
            for variant in VARIANTS:
                cell.place(poses)  # the same layout for both
                refined = variant == "refined"
                # the descent is detected in the refined execution only: each frame costs two
                # renders, and the MLP's few mm do not change what the camera sees
                outcome = ap.serve_request(
                    cell, detector, H, part, net,
                    refine_steps=cfg.refine_steps if refined else 0,
                    descent_frames=cfg.descent_frames if refined else 0, choice=choice,
                )  # fmt: skip
                rec[variant] = record(outcome)
            rec["config"] = key
            records[i] = common.plain(rec)
            write_text_atomic(log, "".join(json.dumps(records[j]) + "\n" for j in sorted(records)))
        t_requests = time.perf_counter() - t1
        recs = [records[j] for j in sorted(records)][: cfg.requests]
        figures = report.figures(cfg, out, recs)
        try:
            figures += report.video(cfg, out, cell, detector, H, net, recs, choice)
        except Exception as err:  # noqa: BLE001 (pictures only; the run's numbers stand)
            print(f"warning: no video of a request: {type(err).__name__}: {err}")
    finally:
        cell.close()
    rows, summary = report.rows(cfg, recs)
    rows += [common.row("IK MLP: test position error, mean", "mm", None, ik_test["pos_mm"]),
             common.row("IK MLP: test orientation error, mean", "deg", None, ik_test["rot_deg"]),
             common.row("homography: table error over the marks' hull, mean", "mm", None,
                        1e3 * calibration["mean_m"])]  # fmt: skip
    for opt, map50 in (detection_map50 or {}).items():
        rows.append(common.row(f"SSD ({opt}): mAP@0.5 on the test renders", "", None, map50))
    scene = common.scene_media(media, cfg, out)
    times = {"detector_s": t_detector, "ik_s": t_ik, "requests_s": t_requests,
             "wall_s": time.perf_counter() - t0}  # fmt: skip
    setting = (
        f"simulated: MuJoCo's assembly cell (the e.DO, paper D's five parts and tools among "
        f"{cfg.distractors[0]}-{cfg.distractors[1]} unseen distractors, {cfg.parts[0]}-"
        f"{cfg.parts[1]} parts per layout, a fixed 1280 x 720 camera, the homography from four "
        f"table marks); {len(recs)} requests, each served with the MLP alone and refined "
        f"{cfg.refine_steps} steps; parts seen by {seen_by}; the IK MLP trained from scratch "
        "in the run"
    )
    result = common.results_document(
        "assembly-handover", cfg, rows, setting=setting,
        extra={"summary": summary, "calibration": calibration, "ik_test": ik_test,
               "detection": detection_map50,
               "times": times, "figures": figures, "media": scene},
    )  # fmt: skip
    title = "Paper D end to end: from the camera image to a handed-over part (simulated)"
    common.write_results(out, result, title=title, sections=report.tables(summary))
    return result


def media(cfg: Config, out: str | Path) -> list[str]:
    """The cell's camera image of the first request's layout."""
    from jaxgrasp.sim import media as media_lib
    from jaxgrasp.sim.assembly_cell import AssemblyCell

    cell = AssemblyCell()
    try:
        poses, _ = layout(cfg, cell, 0)
        cell.place(poses)
        return [media_lib.save_png(Path(out) / "cell.png", cell.render())]
    finally:
        cell.close()
