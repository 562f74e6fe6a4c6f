"""Paper B end to end, in simulation: a rendered demonstration -> recognised primitives -> a robot
program -> the FANUC M-10iA picks and places the object in MuJoCo where the person put it.

Simulated setting. Demonstrations are those of ``lfd-actions`` (``demo_scripts``,
``demo_render``: five demonstrators, paper B's four objects on the table, the overhead camera at
128 px, the stickers on the hand and on the object). Per held-out demonstration:

1. recognition: the frame CNN and the temporal-convolution model (``action_recognition``,
   trained here from scratch on other demonstrations of the same five people) label each
   15-frame window; the windows' probabilities are voted onto the frames and decoded with the
   task grammar (``learning.grammar``: the labelling always parses; ``decode: vote`` uses the
   plain vote, which may not);
2. calibration (paper B's): a homography from a grid of fiducials on the table (their pixels
   with ``calibration_noise_px`` of noise) maps pixels to the user frame, the objects' known
   heights correct the parallax of the object's sticker;
3. the program (``learning.program``): pick where the object's sticker rested before the pick,
   place where it rested after the place, turned by the object's turn (its outline's angle,
   ``cv2.minAreaRect``, in the first and the last frame);
4. the grasp: paper B's GraspNet (trained in the run on 5 demonstrators x 20 demonstrated
   grasps per object, as ``lfd-grasp``) on a top view centred at the program's pick position;
   for a box, its yaw turned to the nearest one square to the box's faces as the first frame's
   outline shows them (``square_grasp``; beyond the paper: the closing jaws would turn the box
   so, and by a half-known amount);
5. execution (``sim.program_exec``): every instruction planned on the FANUC by ``jg.ik`` and
   checked (reach, limits, MoveL lines within 1 mm) before moving, then the gripper follows the
   planned TCP in MJX with the object a free body (the arm's own dynamics are not simulated; the
   other objects stay out of the physics).

Success: the object ends within ``tolerance_mm`` and ``tolerance_deg`` (modulo its symmetry) of
the pose the demonstrator left it in. Each failure gets one cause, the first that applies:
"parse" (the labels do not parse), "recognition" (the program's pick or place is off by more
than the tolerance but the one made from the true labels is not), "perception" (off even from
the true labels: calibration, tracking, the turn), "IK" (the planner refused a step), "grasp"
(not held when the carry ended), "place" (held, but left off the pose).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.grasp_setup import GripperConfig
from jaxgrasp.experiments.lfd_actions import CnnConfig, TcnConfig
from jaxgrasp.experiments.lfd_cell import (
    Calibration,
    calibrate,
    object_yaw,
    pose_error,
    symmetry_rad,
    trial_object,
    with_grasp,
)
from jaxgrasp.experiments.lfd_grasp import GraspNetConfig
from jaxgrasp.learning import program as P

CAUSES = ("parse", "recognition", "perception", "IK", "grasp", "place")


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    targets: list[str] = dataclasses.field(
        default_factory=lambda: ["cylinder", "rectangle", "round", "square"]
    )  # the objects carried (all four are always on the table)
    tests_per_object: int = 100  # held-out demonstrations carrying each object
    train_per_demonstrator: int = 24  # the recognisers' training demonstrations per person
    fps: float = 20.0
    side_px: int = 64
    render_px: int = 128
    window: int = 15
    cnn: CnnConfig = dataclasses.field(default_factory=CnnConfig)
    tcn: TcnConfig = dataclasses.field(default_factory=TcnConfig)
    decode: str = "grammar"  # "grammar" or "vote"
    graspnet: GraspNetConfig = dataclasses.field(default_factory=GraspNetConfig)
    square_grasp: bool = True  # GraspNet's yaw squared to a box's faces (its outline's yaw)
    calibration_noise_px: float = 0.2
    approach_m: float = 0.1
    tolerance_mm: float = 10.0
    tolerance_deg: float = 10.0
    gripper: GripperConfig = dataclasses.field(default_factory=GripperConfig)
    friction: float = 0.8
    chunk: int = 20  # programs per planning batch and MJX rollout
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "lfd-program":
            raise ValueError(f"experiment must be 'lfd-program', got {self.experiment!r}")
        names = ("cylinder", "rectangle", "round", "square")
        if not self.targets or any(t not in names for t in self.targets):
            raise ValueError(f"targets must name paper B's objects {names}, got {self.targets}")
        if self.decode not in ("grammar", "vote"):
            raise ValueError(f"decode must be 'grammar' or 'vote', got {self.decode!r}")
        if min(self.tests_per_object, self.train_per_demonstrator, self.chunk) < 1:
            raise ValueError("tests_per_object, train_per_demonstrator and chunk must be >= 1")
        if not (self.tolerance_mm > 0 and self.tolerance_deg > 0 and self.approach_m > 0):
            raise ValueError("tolerance_mm, tolerance_deg and approach_m must be > 0")


# ------------------------------------------------------------------------------ recognition


@dataclasses.dataclass(frozen=True)
class Recogniser:
    """The trained recognisers: the frame CNN and its parameters, the temporal-convolution
    window model (``action_recognition.WindowModel``)."""

    cnn: object
    cnn_params: dict
    tcn: object


def _settings(c, **extra):
    from jaxgrasp.learning.action_recognition import RecognitionSettings

    return RecognitionSettings(c.steps, c.batch_size, c.learning_rate, c.checkpoint_every, **extra)


def train_recogniser(cfg: Config, out: Path, progress: bool = True) -> Recogniser:
    """Render ``train_per_demonstrator`` demonstrations per person (seeds apart from the test
    ones; cached in out/cache) and train the frame CNN and the temporal-convolution model on
    them (checkpointed in out/checkpoints: a killed run resumes)."""
    from jaxgrasp import io
    from jaxgrasp.learning import action_recognition as ar
    from jaxgrasp.sim import demo_render
    from jaxgrasp.sim.demo_scripts import DEMONSTRATORS

    path = out / "cache" / "training_demos.npz"
    if path.exists():
        demos = demo_render.DemoSet(**io.load_npz(path))
    else:
        n = cfg.train_per_demonstrator
        who = [d for d in range(len(DEMONSTRATORS)) for _ in range(n)]
        seeds = [1000 * cfg.seeds[0] + i for _ in DEMONSTRATORS for i in range(n)]
        r = demo_render.DemoRenderer(side_px=cfg.side_px, render_px=cfg.render_px)
        try:
            demos = demo_render.render_set(r, seeds, who, fps=cfg.fps, progress=progress)
        finally:
            r.close()
        io.save_npz_atomic(path, **dataclasses.asdict(demos))
    cnn = ar.FrameCNN(widths=tuple(cfg.cnn.widths), n_strided=cfg.cnn.strided)
    params, _ = ar.train_frame_cnn(
        cnn, _settings(cfg.cnn, hand_weight=cfg.cnn.hand_weight), demos.frames, demos.labels,
        demos.hand_px, demos.hand_state, seed=cfg.seeds[0],
        checkpoint_dir=out / "checkpoints" / "cnn", progress=progress,
    )  # fmt: skip
    features = _features(cnn, params, demos.frames, demos.tracks, cfg.side_px)
    tcn = ar.TemporalConvClassifier(cfg.tcn.channels, tuple(cfg.tcn.dilations), cfg.tcn.dropout)
    trained, _ = ar.train_sequence_model(
        tcn, _settings(cfg.tcn), features, demos.labels, demos.start, window=cfg.window,
        seed=cfg.seeds[0], checkpoint_dir=out / "checkpoints" / "tcn", progress=progress,
        desc="train tcn",
    )  # fmt: skip
    return Recogniser(cnn, params, trained)


def _features(cnn, params, frames, tracks, side_px) -> np.ndarray:
    from jaxgrasp.learning import action_recognition as ar

    heads = ar.frame_outputs(cnn, params, frames)
    return np.concatenate([ar.track_features(tracks, side_px), ar.state_features(heads)], 1)


def recognise(rec: Recogniser, cfg: Config, videos) -> list[np.ndarray]:
    """Each video's per-frame primitives: the windows' probabilities voted onto the frames,
    decoded with the task grammar (or, ``decode: vote``, the plain vote of window labels)."""
    from jaxgrasp.learning import action_recognition as ar
    from jaxgrasp.learning import grammar
    from jaxgrasp.learning.program import GRAMMAR_SLOTS

    frames = np.concatenate([v.frames for v in videos])  # one CNN pass for the whole chunk
    tracks = np.concatenate([v.tracks for v in videos])
    feats = _features(rec.cnn, rec.cnn_params, frames, tracks, cfg.side_px)
    out, start = [], 0
    for v in videos:
        n = len(v.frames)
        probs = ar.window_probabilities(rec.tcn, feats[start : start + n], cfg.window)
        if cfg.decode == "grammar":
            soft = grammar.soft_vote(probs, n, cfg.window)
            out.append(grammar.decode(soft, GRAMMAR_SLOTS))
        else:
            out.append(ar.window_vote(probs.argmax(1), n, cfg.window))
        start += n
    return out


# ------------------------------------------------------------------------------ programs


def make_program(cfg: Config, labels, video, full_first, full_last, cal: Calibration, obj):
    """The program of one video (``learning.program.program_from_demo``) from ``labels``, the
    object sticker's track and the object's outline in the first and last full frames, and the
    object's yaw in the first frame [rad]."""
    k = cfg.side_px / cfg.render_px
    uv = (video.tracks[:, 2:4] + 0.5) / k - 0.5  # the track at the rendered frame's pixels
    top = 2 * obj.half_height + 0.001  # the sticker on the object's top
    seen = np.all(np.isfinite(uv), axis=1)
    xy = np.full(uv.shape, np.nan)
    xy[seen] = cal.user_xy(uv[seen], top)
    if not (seen[0] and seen[-1]):
        raise P.ProgramError("the object's sticker is not seen in the first and last frames")
    period = symmetry_rad(obj)
    yaw0 = object_yaw(full_first, uv[0], period)
    yaw1 = object_yaw(full_last, uv[-1], period)
    turn = 0.0 if period is None else float(P.wrap_turn(yaw1 - yaw0, period))
    prog = P.program_from_demo(labels, xy, turn_rad=turn, grasp_z_m=obj.half_height,
                               object_name=obj.name, approach_m=cfg.approach_m)  # fmt: skip
    return prog, yaw0


# ------------------------------------------------------------------------------ the run


def _test_seed(cfg: Config, k: int, i: int) -> int:
    return 1_000_000 * (cfg.seeds[0] + 1) + 1000 * k + i  # apart from the training seeds


def run_chunk(cfg: Config, k: int, index: list[int], cell: dict) -> list[dict]:
    """Demonstrations ``index`` carrying object k, end to end: one record per demonstration."""
    from jaxgrasp.experiments import grasp_learning as L
    from jaxgrasp.sim import demo_scripts as ds
    from jaxgrasp.sim import program_exec as X

    renderer = cell["renderer"]
    obj = renderer.objects[k]
    videos, firsts, lasts = [], [], []
    for i in index:
        d = i % len(ds.DEMONSTRATORS)
        rng = np.random.default_rng([_test_seed(cfg, k, i), d])
        script = ds.script_demo(rng, d, objects=renderer.objects, fps=cfg.fps, target=k)
        v, full = renderer.render(rng, script, full_frames=True)
        videos.append(v)
        firsts.append(full[0])
        lasts.append(full[-1])
    labels = recognise(cell["recogniser"], cfg, videos)
    period = symmetry_rad(obj)
    records, programs, grasps, starts = [], [], [], []
    for i, v, lab, f0, f1 in zip(index, videos, labels, firsts, lasts, strict=True):
        s = v.script
        start = s.layout[s.target]
        turn = P.wrap_turn(s.place_pose[2] - start[2], period)
        truth = {"pick": start[:2], "place": s.place_pose[:2], "turn": float(turn)}
        r = {"demo": i, "demonstrator": int(s.demonstrator), "frames": len(lab),
             "frame_accuracy": float(np.mean(lab == v.labels)),
             "moves_true": [P.PRIMITIVES[m] for m in s.moves]}  # fmt: skip
        records.append(r)
        try:
            P.parse(lab)
        except P.ProgramError as e:
            r.update(cause="parse", error=str(e))
            continue
        try:
            prog, yaw0 = make_program(cfg, lab, v, f0, f1, cell["calibration"], obj)
        except P.ProgramError as e:
            r.update(cause="perception", error=str(e))
            continue
        r["program_error"] = _program_error(prog, truth, period)
        try:
            r["program_error_true_labels"] = _program_error(
                make_program(cfg, v.labels, v, f0, f1, cell["calibration"], obj)[0], truth, period
            )
        except P.ProgramError:
            r["program_error_true_labels"] = None
        r["moves"] = [prog.steps[j].instruction for j in (0, 2, 4)]
        r["program"] = prog.to_json()
        programs.append((r, prog, yaw0))
        starts.append(start)
    if programs:
        saved, views = cell["graspnet"]
        seen = np.array([[*p.pick.position_m[:2], 0.0] for _, p, _ in programs])
        im = views.views(k, np.asarray(starts), seen[:, :2], np.random.default_rng(index))
        grasps = L.choose_grasps(cfg.graspnet.view, saved, im, seen, L.opening(cfg.gripper))
        if cfg.square_grasp and period is not None:
            # GraspNet's yaw turned to the nearest one square to the box's faces, as the
            # outline in the first frame shows them: the jaws would turn the box so anyway
            yaw0s = np.array([y for _, _, y in programs])
            grasps[:, 2] -= P.wrap_turn(grasps[:, 2] - yaw0s, period)
        progs = [with_grasp(p, g, yaw0, period)
                 for (_, p, yaw0), g in zip(programs, grasps, strict=True)]  # fmt: skip
        plans = X.plan_batch(progs, grasps[:, 2], cell["cell"], seed=int(index[0]))
        ok = [j for j, pl in enumerate(plans) if not isinstance(pl, X.UnreachableError)]
        for j, pl in enumerate(plans):
            if isinstance(pl, X.UnreachableError):
                programs[j][0].update(cause="IK", error=str(pl))
        if ok:
            # simulated for a multiple of 4 s (at least 8): one compiled rollout per object
            longest = max(plans[j].duration_s for j in ok)
            seconds = max(8.0, 4.0 * np.ceil(longest / 4.0))
            ex = cell["trials"][k].run(np.asarray(starts)[ok], [plans[j] for j in ok],
                                       batch=cfg.chunk, duration_s=seconds)  # fmt: skip
            for n, j in enumerate(ok):
                r = programs[j][0]
                mm, deg = pose_error(ex.final_pose[n], _target(videos, index, r), period)
                r.update(final_pose=ex.final_pose[n].tolist(), held=bool(ex.held[n]),
                         error_mm=mm, error_deg=deg, line_error_mm=1e3 * plans[j].max_line_error_m,
                         tilt_deg=float(np.degrees(plans[j].max_tilt_rad)))  # fmt: skip
    for r in records:
        r["success"] = bool(r.get("error_mm", np.inf) <= cfg.tolerance_mm
                            and r.get("error_deg", np.inf) <= cfg.tolerance_deg)  # fmt: skip
        if not r["success"] and "cause" not in r:
            r["cause"] = _cause(cfg, r)
    return records


def _target(videos, index, r) -> np.ndarray:
    return videos[index.index(r["demo"])].script.place_pose


def _program_error(prog, truth, period) -> dict:
    """How far the program's pick and place lie from the truth [mm], and its turn [deg]
    (modulo the object's symmetry)."""
    pick = np.asarray(prog.pick.position_m[:2]) - truth["pick"]
    place = np.asarray(prog.place.position_m[:2]) - truth["place"]
    turn = P.wrap_turn(prog.place.turn_rad - truth["turn"], period)
    return {"pick_mm": 1e3 * float(np.hypot(*pick)), "place_mm": 1e3 * float(np.hypot(*place)),
            "turn_deg": abs(float(np.degrees(turn)))}  # fmt: skip


def _off(cfg: Config, e: dict | None) -> bool:
    return (
        e is None
        or max(e["pick_mm"], e["place_mm"]) > cfg.tolerance_mm
        or (e["turn_deg"] > cfg.tolerance_deg)
    )


def _cause(cfg: Config, r: dict) -> str:
    if _off(cfg, r.get("program_error")):
        return "perception" if _off(cfg, r.get("program_error_true_labels")) else "recognition"
    if not r.get("held", False):
        return "grasp"
    return "place"


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    import json

    from tqdm.auto import tqdm

    from jaxgrasp import io
    from jaxgrasp.experiments import grasp_learning as L
    from jaxgrasp.sim import demo_render
    from jaxgrasp.sim import demo_scripts as ds
    from jaxgrasp.sim import program_exec as X

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    objects = ds.PAPER_B_OBJECTS
    targets = [k for k, o in enumerate(objects) if o.name in cfg.targets]
    recogniser = train_recogniser(cfg, out, progress)
    renderer = demo_render.DemoRenderer(side_px=cfg.side_px, render_px=cfg.render_px)
    trial_objects = [trial_object(o) for o in objects]
    cell = {
        "renderer": renderer,
        "recogniser": recogniser,
        "calibration": calibrate(
            renderer.camera, np.random.default_rng([cfg.seeds[0], 5]), cfg.calibration_noise_px
        ),  # fmt: skip
        "graspnet": L.demo_graspnet(
            cfg.graspnet,
            trial_objects,
            [o.name for o in objects],
            0.1,
            out,
            seed=cfg.seeds[0],
            progress=progress,
        ),  # fmt: skip
        "cell": X.Cell(),
        "trials": {
            k: X.PickPlaceTrials(
                trial_objects[k], gripper=cfg.gripper.build(), friction=cfg.friction
            )
            for k in targets
        },  # fmt: skip
    }
    records: dict[str, list] = {}
    n_chunks = -(-cfg.tests_per_object // cfg.chunk)
    bar = tqdm(total=len(targets) * n_chunks, desc="lfd-program (chunks of demonstrations)",
               disable=not progress)  # fmt: skip
    for k in targets:
        name = objects[k].name
        records[name] = []
        for c in range(n_chunks):
            path = out / "chunks" / f"{name}_{c:03d}.json"
            if path.exists():  # done by an earlier (interrupted) run
                records[name] += json.loads(path.read_text())
            else:
                index = list(range(c * cfg.chunk, min((c + 1) * cfg.chunk, cfg.tests_per_object)))
                recs = run_chunk(cfg, k, index, cell)
                io.write_json_atomic(common.plain(recs), path)
                records[name] += recs
            bar.update(1)
    bar.close()
    renderer.close()
    cell["graspnet"][1].close()
    rows, summary = _summarise(cfg, records)
    figures = [_figure(out, cfg, summary)]
    _write_example(out, records)
    setting = (
        "simulated: rendered demonstrations of five demonstrators (the lfd-actions generator, "
        f"{cfg.render_px} px overhead camera), recognised by a frame CNN + temporal-convolution "
        f"model trained here on {cfg.train_per_demonstrator} other demonstrations per person "
        f"({cfg.decode} decoding), programs in the user frame (fiducial-grid homography, "
        f"{cfg.calibration_noise_px} px noise), GraspNet trained here on 5 x "
        f"{cfg.graspnet.demos.per_demonstrator} demonstrated grasps per object, the FANUC "
        "M-10iA planned by jg.ik (MoveJ joint interpolation, MoveL lines checked within 1 mm), "
        "the pick and place executed in MJX by the free-floating parallel-jaw gripper following "
        f"the planned TCP (arm dynamics not simulated; the other objects not in the physics); "
        f"success within {cfg.tolerance_mm:g} mm / {cfg.tolerance_deg:g} deg of the "
        "demonstrated place pose"
    )
    extra = {"per_object": summary, "figures": figures,
             "wall_seconds": time.perf_counter() - t_start}  # fmt: skip
    result = common.results_document("lfd-program", cfg, rows, setting=setting, extra=extra)
    title = "Paper B end to end: demonstration -> program -> the FANUC picks and places"
    common.write_results(out, result, title=title, sections=_table_md(cfg, summary))
    return result


def _summarise(cfg: Config, records: dict) -> tuple[list, dict]:
    from jaxgrasp.stats import wilson_interval

    rows, summary = [], {}
    for name, recs in records.items():
        ok = np.array([r["success"] for r in recs])
        lo, hi = wilson_interval(int(ok.sum()), len(ok))
        causes = {c: sum(r.get("cause") == c for r in recs) for c in CAUSES}
        done = [r for r in recs if "error_mm" in r]
        summary[name] = {
            "demonstrations": len(recs), "successes": int(ok.sum()), "rate": float(ok.mean()),
            "ci95": [lo, hi], "causes": causes,
            "frame_accuracy": float(np.mean([r["frame_accuracy"] for r in recs])),
            "moves_right": float(np.mean([r.get("moves") == r["moves_true"] for r in recs])),
            "error_mm_median": float(np.median([r["error_mm"] for r in done])) if done else None,
            "error_deg_median": float(np.median([r["error_deg"] for r in done])) if done else None,
            "line_error_mm_max": max((r["line_error_mm"] for r in done), default=None),
        }  # fmt: skip
        rows.append(common.row(f"{name}: success ({len(recs)} held-out demonstrations)",
                               "fraction", None, ok.mean()))  # fmt: skip
        rows.append(common.row(f"{name}: 95% CI low", "fraction", None, lo))
        rows.append(common.row(f"{name}: frame accuracy of the recognition", "fraction", None,
                               summary[name]["frame_accuracy"]))  # fmt: skip
        if done:
            rows.append(common.row(f"{name}: place error, median", "mm", None,
                                   summary[name]["error_mm_median"]))  # fmt: skip
    every = [r for recs in records.values() for r in recs]
    rows.append(common.row(f"all objects: success ({len(every)})", "fraction", None,
                           np.mean([r["success"] for r in every])))  # fmt: skip
    return rows, summary


def _table_md(cfg: Config, summary: dict) -> str:
    head = ("| object | success (95% CI) | frames right | moves right | place error [mm, median] | "
            + " | ".join(CAUSES) + " |")  # fmt: skip
    lines = ["## Per object, with the failures' causes", "", head,
             "|---|" + "---:|" * (4 + len(CAUSES))]  # fmt: skip
    for name, s in summary.items():
        err = "-" if s["error_mm_median"] is None else f"{s['error_mm_median']:.1f}"
        causes = " | ".join(str(s["causes"][c]) for c in CAUSES)
        lines.append(f"| {name} | {s['successes']}/{s['demonstrations']} ({s['ci95'][0]:.2f}-"
                     f"{s['ci95'][1]:.2f}) | {s['frame_accuracy']:.3f} | {s['moves_right']:.2f} "
                     f"| {err} | {causes} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _write_example(out: Path, records: dict) -> None:
    """The first program of each object as text and JSON (what the robot was given)."""
    from jaxgrasp import io

    for name, recs in records.items():
        for r in recs:
            if "program" in r:
                prog = P.from_json(r["program"])
                io.write_text_atomic(out / "programs" / f"{name}.txt", prog.to_text())
                io.write_text_atomic(out / "programs" / f"{name}.json", prog.to_json())
                break


def _figure(out: Path, cfg: Config, summary: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    rate = np.array([summary[n]["rate"] for n in names])
    err = np.array([[summary[n]["rate"] - summary[n]["ci95"][0],
                     summary[n]["ci95"][1] - summary[n]["rate"]] for n in names]).T  # fmt: skip
    a.bar(names, rate, yerr=err, capsize=4)
    a.axhline(0.95, color="k", ls="--", lw=1, label="target 0.95")
    a.set_ylim(0, 1.05)
    a.set_ylabel("success (object within tolerance of the demonstrated pose)")
    a.legend(loc="lower right")
    bottom = np.zeros(len(names))
    for c in CAUSES:
        v = np.array([summary[n]["causes"][c] for n in names])
        b.bar(names, v, bottom=bottom, label=c)
        bottom += v
    b.set_ylabel("failures")
    b.legend()
    return common.save_png(fig, out, "success_and_failures.png")
