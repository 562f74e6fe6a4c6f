"""Reproduction of paper B's action recognition (thesis Sec. 5.5, Table 5.5), in simulation, with
networks trained here from scratch (pretrained GoogLeNet is not reachable offline).

Simulated setting: rendered demonstrations of paper B's pick-and-place task
(``jaxgrasp.sim.demo_scripts``, ``demo_render``): five demonstrators with their own styles each
perform the task <idle, move, pick, move, place, move, idle> under the overhead camera, each
move MoveJ-like (a curved path) or MoveL-like (a straight line); the frame labels come from the
script. Splits are by demonstrator (leave one demonstrator out): each fold trains on four
people and tests on the fifth, so every score is on people the networks never saw.

Per fold: the frame CNN (``action_recognition.FrameCNN``) is trained on the training frames,
its features feed an LSTM (paper B's model) and a temporal-convolution network over 15-frame
windows, and each window's label is voted onto its frames (paper B's sliding window). Scored
per frame on the held-out demonstrations: the CNN alone, each sequence model without the vote
(each frame takes the window centred on it) and with it; Table 5.5's confusion matrix is the
LSTM's with the vote, pooled over the folds.

Beyond paper B (``BEST``): a bidirectional recurrent network labels each held-out video whole
from the two stickers' tracks (``learning.video_labeller``), the task grammar decodes its
probabilities (``learning.grammar``), and each decoded move takes MoveJ or MoveL from the bend
of the hand's tracked path (``learning.path_bend``, the threshold fit on the training people's
moves).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments import lfd_actions_report as report
from jaxgrasp.experiments.lfd_actions_report import BEST, METHODS, TRAINED


@dataclasses.dataclass(frozen=True)
class StepsConfig:
    steps: int = 1500
    batch_size: int = 64
    learning_rate: float = 1e-3
    checkpoint_every: int = 250


@dataclasses.dataclass(frozen=True)
class CnnConfig(StepsConfig):
    widths: list[int] = dataclasses.field(default_factory=lambda: [16, 32, 32, 32])
    strided: int = 2  # the first convolutions of stride 2 (the rest keep the resolution)
    hand_weight: float = 1.0


@dataclasses.dataclass(frozen=True)
class LstmConfig(StepsConfig):
    hidden: int = 256
    projection: int = 128
    dropout: float = 0.3


@dataclasses.dataclass(frozen=True)
class TcnConfig(StepsConfig):
    channels: int = 128
    dilations: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 4])
    dropout: float = 0.3


@dataclasses.dataclass(frozen=True)
class VideoConfig(StepsConfig):
    """The whole-video labeller (beyond paper B): bidirectional recurrent layers ("gru" or
    "lstm" cells) and their width; ``batch_size`` counts videos; ``warp``: training videos
    replayed up to 1 + warp times faster or slower."""

    hidden: int = 64
    layers: int = 2
    dropout: float = 0.2
    cell: str = "gru"
    warp: float = 0.2


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    demos_per_demonstrator: int = 24
    fps: float = 20.0
    side_px: int = 64
    render_px: int = 128
    window: int = 15
    folds: list[int] = dataclasses.field(default_factory=lambda: [0, 1, 2, 3, 4])
    cnn: CnnConfig = dataclasses.field(default_factory=CnnConfig)
    lstm: LstmConfig = dataclasses.field(default_factory=LstmConfig)
    tcn: TcnConfig = dataclasses.field(default_factory=TcnConfig)
    video: VideoConfig = dataclasses.field(default_factory=VideoConfig)
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        from jaxgrasp.sim.demo_scripts import DEMONSTRATORS

        if self.experiment != "lfd-actions":
            raise ValueError(f"experiment must be 'lfd-actions', got {self.experiment!r}")
        if self.demos_per_demonstrator < 1:
            raise ValueError(
                f"demos_per_demonstrator must be >= 1, got {self.demos_per_demonstrator}"
            )
        if not self.folds or any(not 0 <= f < len(DEMONSTRATORS) for f in self.folds):
            raise ValueError(
                f"folds must name held-out demonstrators in [0, "
                f"{len(DEMONSTRATORS)}), got {self.folds}"
            )
        if len(set(self.folds)) != len(self.folds):
            raise ValueError(f"folds must not repeat a demonstrator, got {self.folds}")
        if self.window < 1 or self.side_px < 16 or self.render_px < self.side_px:
            raise ValueError("need window >= 1 and 16 <= side_px <= render_px")


# track_features' columns that are horizontal image coordinates (the hand's u, the object's u,
# their difference): the ones a left-right mirror image negates
TRACK_U_COLUMNS = [0, 3, 6]


def grammar_slots() -> tuple:
    """Paper B's task grammar as ``learning.grammar`` slots (move = MoveJ or MoveL)."""
    from jaxgrasp.sim import demo_scripts as ds

    move = (ds.MOVEJ, ds.MOVEL)
    return ((ds.IDLE,), move, (ds.PICK,), move, (ds.PLACE,), move, (ds.IDLE,))


def render_demos(cfg: Config, cache: Path, progress: bool = True):
    """Every demonstration (``demos_per_demonstrator`` per person), rendered or read back
    from ``cache`` (an npz of an earlier run with the same settings)."""
    from jaxgrasp.io import atomic_path
    from jaxgrasp.sim import demo_render

    n = cfg.demos_per_demonstrator
    stamp = f"{n}:{cfg.fps}:{cfg.side_px}:{cfg.render_px}:{cfg.seeds[0]}:tracks"
    path = cache / "demos.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as z:
            if str(z["stamp"]) == stamp:
                return demo_render.DemoSet(
                    *(z[f.name] for f in dataclasses.fields(demo_render.DemoSet))
                )
    from jaxgrasp.sim.demo_scripts import DEMONSTRATORS

    who = [d for d in range(len(DEMONSTRATORS)) for _ in range(n)]
    seeds = [1000 * cfg.seeds[0] + i for _ in DEMONSTRATORS for i in range(n)]
    r = demo_render.DemoRenderer(side_px=cfg.side_px, render_px=cfg.render_px)
    try:
        s = demo_render.render_set(r, seeds, who, fps=cfg.fps, progress=progress)
    finally:
        r.close()
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, stamp=stamp, **dataclasses.asdict(s))
    return s


def _settings(c: StepsConfig, **extra):
    from jaxgrasp.learning.action_recognition import RecognitionSettings

    return RecognitionSettings(c.steps, c.batch_size, c.learning_rate, c.checkpoint_every, **extra)


def run_fold(cfg: Config, demos, held_out: int, out: Path, progress: bool = True) -> dict:
    """Train on every demonstrator but ``held_out``, predict the held-out frames. Returns
    {"truth": (n,), method: (n,) predicted labels, "demo": (n,) demonstration index,
    "seconds": {...}} (n: the held-out frames)."""
    from jaxgrasp.learning import action_recognition as ar
    from jaxgrasp.learning import grammar, path_bend, video_labeller
    from jaxgrasp.sim.demo_scripts import MOVEJ

    per_frame = np.repeat(demos.demonstrator, np.diff(demos.start))
    train = per_frame != held_out
    train_demos = np.flatnonzero(demos.demonstrator != held_out)
    start_train = np.r_[0, np.cumsum(np.diff(demos.start)[train_demos])]
    ckpt = out / "checkpoints" / f"fold{held_out}"
    seconds = {}
    t0 = time.perf_counter()
    cnn = ar.FrameCNN(widths=tuple(cfg.cnn.widths), n_strided=cfg.cnn.strided)
    cnn_params, cnn_loss = ar.train_frame_cnn(
        cnn,
        _settings(cfg.cnn, hand_weight=cfg.cnn.hand_weight),
        demos.frames[train],
        demos.labels[train],
        demos.hand_px[train],
        demos.hand_state[train],
        seed=cfg.seeds[0],
        checkpoint_dir=ckpt / "cnn",
        progress=progress,
    )
    heads = ar.frame_outputs(cnn, cnn_params, demos.frames)
    seconds["cnn"] = time.perf_counter() - t0
    # what the sequence models read: the two stickers' tracks and the CNN's estimate of the
    # hand's state (its 128 features themselves let the models learn the training people)
    features = np.concatenate(
        [ar.track_features(demos.tracks, cfg.side_px), ar.state_features(heads)], 1
    )
    test_demos = np.flatnonzero(demos.demonstrator == held_out)
    pred = {k: [] for k in METHODS}
    truth, demo_of = [], []
    for d in test_demos:
        sl = demos.demo(d)
        truth.append(demos.labels[sl])
        demo_of.append(np.full(sl.stop - sl.start, d))
        pred["cnn"].append(heads.logits[sl].argmax(1))
    losses = {"cnn": cnn_loss}
    models = {
        "lstm": ar.LSTMClassifier(cfg.lstm.hidden, cfg.lstm.projection, cfg.lstm.dropout),
        "tcn": ar.TemporalConvClassifier(
            cfg.tcn.channels, tuple(cfg.tcn.dilations), cfg.tcn.dropout
        ),
    }
    for name, model in models.items():
        t0 = time.perf_counter()
        trained, losses[name] = ar.train_sequence_model(
            model,
            _settings(getattr(cfg, name)),
            features[train],
            demos.labels[train],
            start_train,
            window=cfg.window,
            seed=cfg.seeds[0],
            checkpoint_dir=ckpt / name,
            progress=progress,
            desc=f"train {name} (fold {held_out})",
        )
        seconds[name] = time.perf_counter() - t0
        for d in test_demos:
            sl = demos.demo(d)
            n = sl.stop - sl.start
            probs = ar.window_probabilities(trained, features[sl], cfg.window)
            win = probs.argmax(1)
            pred[name].append(ar.centred_window_labels(win, n, cfg.window))
            pred[f"{name}_vote"].append(ar.window_vote(win, n, cfg.window))
            soft = grammar.soft_vote(probs, n, cfg.window)
            pred[f"{name}_grammar"].append(grammar.decode(soft, grammar_slots()))
    # beyond paper B: the whole video labelled at once from the stickers' tracks, decoded with
    # the grammar, each move's kind from its tracked path's bend
    t0 = time.perf_counter()
    tracks = ar.track_features(demos.tracks, cfg.side_px)
    mirror = np.ones(tracks.shape[1])
    mirror[TRACK_U_COLUMNS] = -1.0
    video, losses["video"] = video_labeller.train_video_labeller(
        video_labeller.VideoLabeller(
            cfg.video.hidden, cfg.video.layers, cfg.video.dropout, cell=cfg.video.cell
        ),
        _settings(cfg.video),
        tracks[train],
        demos.labels[train],
        start_train,
        mirror_sign=mirror,
        warp=cfg.video.warp,
        seed=cfg.seeds[0],
        checkpoint_dir=ckpt / "video",
        progress=progress,
        desc=f"train video labeller (fold {held_out})",
    )
    hand_px = demos.tracks[:, :2]
    moves = [
        m
        for d in train_demos
        for m in path_bend.move_segments(demos.labels[demos.demo(d)], hand_px[demos.demo(d)])
    ]
    threshold = path_bend.fit_threshold([m[3] for m in moves], [m[0] == MOVEJ for m in moves])
    for d in test_demos:
        sl = demos.demo(d)
        probs = video_labeller.video_probabilities(video, tracks[sl])
        pred["video"].append(probs.argmax(1))
        pred["video_grammar"].append(grammar.decode(probs, grammar_slots()))
        pred["video_bend"].append(
            path_bend.assign_move_kinds(pred["video_grammar"][-1], hand_px[sl], threshold)
        )
    seconds["video"] = time.perf_counter() - t0
    return {
        "truth": np.concatenate(truth),
        "demo": np.concatenate(demo_of),
        "bend_threshold": threshold,
        **{k: np.concatenate(v) for k, v in pred.items()},
        "losses": losses,
        "seconds": seconds,
    }


def _fold_stamp(cfg: Config) -> str:
    c = dataclasses.asdict(cfg)
    c.pop("folds"), c.pop("quick")
    return repr(c)


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    """Every fold (trained, or read back from ``folds/`` of an earlier run with the same
    settings), pooled into Table 5.5 and the accuracies; results.json, report.md, PNGs."""
    from jaxgrasp.io import atomic_path
    from jaxgrasp.sim.demo_scripts import DEMONSTRATORS, PRIMITIVES

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    demos = render_demos(cfg, out / "cache", progress)
    folds, seconds, losses = {}, {}, {}
    for k in cfg.folds:
        path = out / "folds" / f"fold{k}.npz"
        if path.exists():
            with np.load(path, allow_pickle=False) as z:
                if str(z["stamp"]) == _fold_stamp(cfg):
                    folds[k] = {m: z[m] for m in ("truth", "demo", "bend_threshold", *METHODS)}
                    seconds[k] = {m: float(z[f"sec_{m}"]) for m in TRAINED}
                    losses[k] = {m: z[f"loss_{m}"] for m in TRAINED}
                    continue
        r = run_fold(cfg, demos, k, out, progress)
        folds[k], seconds[k], losses[k] = r, r["seconds"], r["losses"]
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez(
                tmp,
                stamp=_fold_stamp(cfg),
                **{m: r[m] for m in ("truth", "demo", "bend_threshold", *METHODS)},
                **{f"sec_{m}": v for m, v in r["seconds"].items()},
                **{f"loss_{m}": v for m, v in r["losses"].items()},
            )
    truth = np.concatenate([folds[k]["truth"] for k in cfg.folds])
    pred = {m: np.concatenate([folds[k][m] for k in cfg.folds]) for m in METHODS}
    demo_of = np.concatenate([folds[k]["demo"] for k in cfg.folds])
    n_cls = len(PRIMITIVES)
    confusion = {m: report.confusion_matrix(truth, pred[m], n_cls) for m in METHODS}
    segments = report.segment_confusion(truth, pred["lstm_vote"], demo_of, n_cls)
    rows = report.rows(confusion, segments, {k: folds[k] for k in cfg.folds}, PRIMITIVES)
    figures = [
        report.figure_confusion(out, confusion["lstm_vote"], PRIMITIVES),
        report.figure_confusion(
            out,
            confusion[BEST],
            PRIMITIVES,
            "whole_video_confusion.png",
            "held-out demonstrators, BiRNN + grammar + bend",
        ),
        report.figure_accuracy(out, confusion, {k: folds[k] for k in cfg.folds}, DEMONSTRATORS),
        report.figure_timeline(out, folds[cfg.folds[-1]], PRIMITIVES),
        report.figure_losses(out, losses),
    ]
    n_frames = int(np.diff(demos.start).sum())
    setting = (
        f"simulated: {len(demos.demonstrator)} rendered demonstrations of paper B's pick-and-"
        f"place task ({cfg.demos_per_demonstrator} by each of {len(DEMONSTRATORS)} "
        f"demonstrators, {n_frames} frames at {cfg.fps:g} fps, overhead camera rendered at "
        f"{cfg.render_px} px and seen at {cfg.side_px} x {cfg.side_px}); leave one "
        f"demonstrator out (folds {cfg.folds}); frame CNN, LSTM ({cfg.lstm.hidden} hidden) and "
        f"temporal convolution trained from scratch here; {cfg.window}-frame windows; beyond "
        f"the paper, a whole-video bidirectional {cfg.video.cell.upper()} ({cfg.video.layers} x "
        f"{cfg.video.hidden} per direction) on the stickers' tracks, grammar decoding and each "
        f"move's kind from its tracked path's bend (threshold fit on the training people)"
    )
    result = common.results_document(
        "lfd-actions",
        cfg,
        rows,
        setting=setting,
        extra={
            "confusion": {m: c.tolist() for m, c in confusion.items()},
            "segment_confusion": segments.tolist(),
            "primitives": list(PRIMITIVES),
            "training_seconds": {str(k): v for k, v in seconds.items()},
            "bend_threshold": {str(k): float(folds[k]["bend_threshold"]) for k in cfg.folds},
            "figures": figures,
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(
        out,
        result,
        title="Paper B, Table 5.5: action-primitive recognition",
        sections=report.tables_md(confusion["lstm_vote"], segments, confusion[BEST], PRIMITIVES),
    )
    return result
