"""Reproduction of paper C's tracker comparison (MARGOT, Sec. 3.1.4, Table 4), measured, in
simulation.

Simulated setting: the PRBT 6 with a 640 x 480 C270-like camera (DFoV 55 deg) on its flange,
rendered by MuJoCo, descending from about 0.5 m to 0.3 m over a machined metal block that slides
up to 6 cm on the table among three other objects, while a grey plate passes between camera and
block: in half of the videos over its centre (the block wholly hidden for a few frames), in the
rest beside it (partly hidden). ``jaxgrasp.sim.track_videos`` renders them with the box of the
block's whole silhouette and the share of it visible, per frame. Each of paper C's seven OpenCV
trackers starts on the true box of the first frame and runs through every video twice
(``jaxgrasp.perception.track``): as OpenCV gives it (its own loss reports, its own retrieval),
and with the appearance check and SIFT re-acquisition ("+sift").

Measured per tracker, over the frames where at least half of the block is visible: mean IoU
with the true (whole-silhouette) box and the share of frames tracked (IoU >= 0.5); whether it
reports the loss while the block is wholly hidden (paper C's "stop tracking when the object is
lost"); re-acquisition: the share of full occlusions after which it has the block again (IoU >=
0.5) within ``reacquire_frames`` frames of its re-appearance (visible share back to 0.5); the
partly hidden frames' IoU (paper C's "management of partial occlusions"); frames per second of
``update`` on this machine. Paper C's Table 4 is qualitative except the frame rates; its rows
are beside ours.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.margot_depth import CameraConfig, TableConfig

# paper C's Table 4: accuracy, retrieves the track, handles partial occlusions, stops when lost, fps
PAPER_TABLE4 = {
    "boosting": ("good", False, True, False, 40),
    "mil": ("good", False, True, False, 25),
    "kcf": ("good", True, True, True, 90),
    "tld": ("bad", False, False, False, 70),
    "medianflow": ("good", False, True, True, 1000),
    "mosse": ("regular", True, True, True, 1000),
    "csrt": ("good", False, True, False, 35),
}


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "prbt6"
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    table: TableConfig = dataclasses.field(default_factory=TableConfig)
    n_videos: int = 40
    n_frames: int = 60
    trackers: list[str] = dataclasses.field(default_factory=lambda: list(PAPER_TABLE4))
    min_similarity: float = 0.4  # the appearance check's threshold (track.Tracker)
    reacquire_frames: int = 5  # the target: within 5 frames of re-appearing
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        from jaxgrasp.perception.track import TRACKERS

        if self.experiment != "margot-tracking":
            raise ValueError(f"experiment must be 'margot-tracking', got {self.experiment!r}")
        if self.n_videos < 1 or self.n_frames < 10:
            raise ValueError("n_videos must be >= 1 and n_frames >= 10")
        bad = [t for t in self.trackers if t not in TRACKERS]
        if bad or not self.trackers:
            raise ValueError(f"trackers must be a non-empty list from {TRACKERS}, got {bad}")
        if self.reacquire_frames < 1:
            raise ValueError(f"reacquire_frames must be >= 1, got {self.reacquire_frames}")


def _scene(cfg: Config):
    import mujoco

    import jaxgrasp as jg
    from jaxgrasp.sim import scene, track_videos

    chain = jg.robots.load(cfg.robot)
    cam = jg.perception.PinholeCamera.from_dfov(cfg.camera.width, cfg.camera.height,
                                                cfg.camera.dfov_deg)  # fmt: skip
    T_fc = np.eye(4)
    T_fc[2, 3] = cfg.camera.flange_offset_m
    table = scene.Table(tuple(cfg.table.center), tuple(cfg.table.half_extents), cfg.table.height)
    objs = track_videos.tracking_scene(chain, cam, T_fc, table)
    xml = scene.build_scene(chain, objs, camera=cam, T_flange_cam=T_fc, table=table)
    return chain, T_fc, table, scene.EyeInHandCamera(mujoco.MjModel.from_xml_string(xml), cam)


def score_run(steps, video, reacquire_frames: int) -> dict:
    """One tracker's run through one video, scored against the video's truth."""
    from jaxgrasp.perception.track import box_iou

    truth = [None if b[0] < 0 else tuple(int(v) for v in b) for b in video.boxes]
    iou = np.array([box_iou(s.box, t) for s, t in zip(steps, truth, strict=True)])
    seen = video.visible >= 0.5
    partly = (video.visible > 0.05) & (video.visible < 0.9)
    hidden = video.visible <= 0.05
    lost = np.array([s.state == "lost" for s in steps])
    occlusions, reacquired = 0, 0
    k = 1
    while k < len(steps):  # each run of wholly hidden frames, then the first frame seen again
        if hidden[k]:
            end = k
            while end < len(steps) and not seen[end]:
                end += 1
            if end < len(steps):
                occlusions += 1
                window = iou[end : end + reacquire_frames]
                reacquired += int(np.any(window >= 0.5))
            k = end
        k += 1
    return {
        "mean_iou": float(iou[seen].mean()) if seen.any() else float("nan"),
        "tracked_share": float((iou[seen] >= 0.5).mean()) if seen.any() else float("nan"),
        "partly_hidden_iou": float(iou[partly].mean()) if partly.any() else None,
        "reports_loss": bool(lost[hidden].any()) if hidden.any() else None,
        "occlusions": occlusions,
        "reacquired": reacquired,
    }


def _track(name: str, recover: bool, cfg: Config, video) -> tuple[list, float]:
    from jaxgrasp.perception.track import Tracker, TrackStep

    # plain: the OpenCV tracker as it is (its own loss reports and retrieval, paper C's
    # columns); recover: with the appearance check and SIFT re-acquisition
    tr = Tracker(
        name, sift_recovery=recover, min_similarity=cfg.min_similarity if recover else None
    )
    tr.init(video.frames[0], tuple(int(v) for v in video.boxes[0]))
    steps = [TrackStep(tuple(int(v) for v in video.boxes[0]), "tracked")]
    t0 = time.perf_counter()
    for f in video.frames[1:]:
        steps.append(tr.update(f))
    return steps, time.perf_counter() - t0


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    from jaxgrasp.io import write_text_atomic
    from jaxgrasp.sim import track_videos

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    log = out / "videos.jsonl"  # one line per video: the resume point
    done = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    done = [d for d in done if d.get("config") == dataclasses.asdict(cfg)]
    records = {d["video"]: d for d in done}
    chain, T_fc, table, renderer = _scene(cfg)
    try:
        bar = tqdm(range(cfg.n_videos), desc="videos", disable=not progress)
        for i in bar:
            if i in records:
                continue
            spec = track_videos.random_spec(np.random.default_rng((cfg.seeds[0], i)), cfg.n_frames)
            video = track_videos.render_video(renderer, chain, T_fc, table, spec)
            runs = {}
            for name in cfg.trackers:
                for recover in (False, True):
                    steps, seconds = _track(name, recover, cfg, video)
                    runs[f"{name}{'+sift' if recover else ''}"] = {
                        **score_run(steps, video, cfg.reacquire_frames),
                        "seconds": seconds,
                        "frames": len(steps) - 1,
                    }
            rec = {"video": i, "spec": dataclasses.asdict(spec), "runs": runs,
                   "config": dataclasses.asdict(cfg)}  # fmt: skip
            records[i] = rec
            write_text_atomic(log, "".join(json.dumps(records[k]) + "\n" for k in sorted(records)))
    finally:
        renderer.close()
    rows, table4 = _summary(cfg, [records[k] for k in sorted(records)])
    setting = (
        f"simulated: MuJoCo renders of a {cfg.camera.width}x{cfg.camera.height} camera (DFoV "
        f"{cfg.camera.dfov_deg} deg) on the {cfg.robot} flange descending from ~0.5 to ~0.3 m "
        f"over a sliding metallic block, a plate passing between them; {cfg.n_videos} videos of "
        f"{cfg.n_frames} frames; OpenCV {_cv2_version()} trackers started on the true first box"
    )
    result = common.results_document(
        "margot-tracking",
        cfg,
        rows,
        setting=setting,
        extra={"table4": table4, "wall_seconds": time.perf_counter() - t_start},
    )
    common.write_results(out, result, title="Paper C, Table 4: the trackers, measured",
                         sections=_table_md(table4))  # fmt: skip
    return result


def _cv2_version() -> str:
    import cv2

    return cv2.__version__


def _summary(cfg: Config, records: list[dict]) -> tuple[list[dict], dict]:
    table4 = {}
    for key in records[0]["runs"]:
        runs = [r["runs"][key] for r in records]
        occl = sum(r["occlusions"] for r in runs)
        partly = [r["partly_hidden_iou"] for r in runs if r["partly_hidden_iou"] is not None]
        loss = [r["reports_loss"] for r in runs if r["reports_loss"] is not None]
        table4[key] = {
            "mean_iou": float(np.mean([r["mean_iou"] for r in runs])),
            "tracked_share": float(np.mean([r["tracked_share"] for r in runs])),
            "partly_hidden_iou": float(np.mean(partly)) if partly else None,
            "reports_loss_share": float(np.mean(loss)) if loss else None,
            "occlusions": occl,
            "reacquired_share": sum(r["reacquired"] for r in runs) / occl if occl else None,
            "fps": sum(r["frames"] for r in runs) / sum(r["seconds"] for r in runs),
        }
    rows = []
    for key, t in table4.items():
        name = key.split("+")[0]
        rows.append(
            common.row(f"{key}: mean IoU (frames >= half visible)", "", None, t["mean_iou"])
        )
        rows.append(common.row(f"{key}: frames tracked (IoU >= 0.5)", "fraction", None,
                               t["tracked_share"]))  # fmt: skip
        if t["reacquired_share"] is not None:
            rows.append(
                common.row(
                    f"{key}: re-acquired within {cfg.reacquire_frames} frames of re-appearing",
                    "fraction",
                    None,
                    t["reacquired_share"],
                )
            )
        rows.append(common.row(f"{key}: frames per second", "1/s", float(PAPER_TABLE4[name][4]),
                               t["fps"]))  # fmt: skip
    return rows, table4


def _table_md(table4: dict) -> str:
    yn = lambda b: "yes" if b else "no"  # noqa: E731
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    lines = [
        "",
        "## Table 4, measured (paper C's qualitative verdicts in brackets)",
        "",
        "| tracker | mean IoU | frames tracked | IoU partly hidden | reports loss | "
        "re-acquired after full occlusion | fps |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, t in table4.items():
        acc, retrieve, partial, stop, fps = PAPER_TABLE4[key.split("+")[0]]
        lines.append(f"| {key} | {t['mean_iou']:.2f} ({acc}) | {t['tracked_share']:.2f} | "
                     f"{fmt(t['partly_hidden_iou'])} ({yn(partial)}) | "
                     f"{fmt(t['reports_loss_share'])} ({yn(stop)}) | "
                     f"{fmt(t['reacquired_share'])} of {t['occlusions']} ({yn(retrieve)}) | "
                     f"{t['fps']:.0f} ({fps}) |")  # fmt: skip
    return "\n".join(lines) + "\n"


def media(cfg: Config, out: str | Path) -> list[str]:
    """Frames of the first video: before, during and after the plate's pass, true box drawn."""
    import cv2

    from jaxgrasp.sim import track_videos

    chain, T_fc, table, renderer = _scene(cfg)
    with renderer:
        spec = track_videos.random_spec(np.random.default_rng((cfg.seeds[0], 0)), cfg.n_frames)
        video = track_videos.render_video(renderer, chain, T_fc, table, spec)
    a, b = spec.occluder_frames
    picks = [0, (a + b) // 2, min(b + 3, cfg.n_frames - 1), cfg.n_frames - 1]
    tiles = []
    for k in picks:
        f = video.frames[k].copy()
        x, y, w, h = (int(v) for v in video.boxes[k])
        if x >= 0:
            cv2.rectangle(f, (x, y), (x + w, y + h), (0, 255, 0), 2)
        tiles.append(cv2.resize(f, (320, 240))[..., ::-1])
    from PIL import Image

    Image.fromarray(np.concatenate(tiles, axis=1)).save(Path(out) / "frames.png")
    return ["frames.png"]
