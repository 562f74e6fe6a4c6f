"""Reproduction of paper A's self-correcting grasping (Tables 6-7, Fig. 17), in simulation.

Simulated setting: paper A's MELFA RV-3SD carries a 640 x 480 C920-like camera (DFoV 78 deg);
MuJoCo renders its views of a tray with 4-8 of paper A's ten target classes dropped into it
(``jaxgrasp.sim.clutter``: touching, overlapping, leaning), one of them the target. Perception
sees only the rendered RGB images: a colour detector (one hue per class, in place of paper A's
YOLOv3), paper A's stereo-like pair (100 mm shift through ``jg.ik``) and block matching for
depth, the ellipse orientation classes, kNN clutter analysis (k = 5). A free-floating parallel
jaw (paper A's three-finger hand has no public model; reachability is checked by ``jg.ik`` on
the arm) grasps, lifts and carries to a bin in MuJoCo; the robot verifies by re-detection and
its finger readings; success = the target lies in the bin (ground truth).

Conditions, in the same scenes (episode i has the same seed in every condition): without
action learning (every cycle perceives and grasps as paper A's plan, whatever beta is) and with
it (``jaxgrasp.learning.action_learning``), at cycle limits 2 and 3. Without learning a run at
limit 3 also gives limit 2 (the first two cycles are the same); with learning each limit runs
on its own, since the memory of one episode shapes the next. An ablation separates the loop
from the better grasps it can fall back on: paper A's plan with every correction applied from
the first cycle (close view, collision-free antipodal grasp, lower and slower), no gate, no
pushes, no memory.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.stats import fisher_exact_p, wilson_interval

PAPER = {  # Tables 6-7: success rate over 21 real trials
    (False, 2): 0.142,
    (True, 2): 0.642,
    (False, 3): 0.285,
    (True, 3): 0.857,
}


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "melfa_rv3sd"
    n_episodes: int = 500
    n_objects: list[int] = dataclasses.field(default_factory=lambda: [4, 8])  # per tray, inclusive
    cycle_limits: list[int] = dataclasses.field(default_factory=lambda: [2, 3])
    beta_p: float = 65.0  # paper A: 60 and 70
    weights: dict = dataclasses.field(default_factory=dict)  # {} = the module's defaults
    workers: int = 2  # processes (one condition each)
    # also run the ablation: paper A's plan with every correction from the first cycle (the
    # antipodal, collision-free grasp, close view, ...) but no gate, pushes or memory
    ablation: bool = True
    # overrides of jaxgrasp.sim.clutter.CellConfig (the cell's geometry, physics and pads)
    cell: dict = dataclasses.field(default_factory=dict)
    # overrides of jaxgrasp.sim.pick_place.WorldConfig (perception and planning settings)
    world: dict = dataclasses.field(default_factory=dict)
    # "": the colour detector of the cell's painted classes (one hue per class). A folder of a
    # saved learned detector (``learned_detector.save``, e.g. a detection-a run's
    # detectors/sgdm): that detector (GrabCut outlines), and every episode's objects painted
    # colours drawn independently of their class (the detection renders' TRAINING ranges), the
    # layout still the episode's own
    detector: str = ""
    detector_threshold: float = 0.3  # the learned detector's score threshold
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        from jaxgrasp.learning import action_learning as al

        if self.experiment != "action-learning":
            raise ValueError(f"experiment must be 'action-learning', got {self.experiment!r}")
        if self.n_episodes < 1:
            raise ValueError(f"n_episodes must be >= 1, got {self.n_episodes}")
        lo, hi = self.n_objects
        if not 2 <= lo <= hi <= 10:
            raise ValueError(
                f"n_objects must be [lo, hi] with 2 <= lo <= hi <= 10, got {self.n_objects}"
            )
        if not self.cycle_limits or min(self.cycle_limits) < 1:
            raise ValueError(f"cycle_limits must be positive, got {self.cycle_limits}")
        if not 0 <= self.beta_p <= 100:
            raise ValueError(f"beta_p must be in [0, 100], got {self.beta_p}")
        if self.weights:
            al.weight_vector(self.weights)  # raises on bad names or values
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.detector and not (Path(self.detector) / "detector.json").is_file():
            raise ValueError(f"detector must be '' or a saved detector's folder (with "
                             f"detector.json), got {self.detector!r}")  # fmt: skip
        if not 0.0 < self.detector_threshold < 1.0:
            raise ValueError(f"detector_threshold must be in (0, 1), got {self.detector_threshold}")
        from jaxgrasp.sim.clutter import CellConfig
        from jaxgrasp.sim.pick_place import WorldConfig

        for name, cls in (("cell", CellConfig), ("world", WorldConfig)):
            known = {f.name for f in dataclasses.fields(cls)}
            unknown = set(getattr(self, name)) - known
            if unknown:
                raise ValueError(
                    f"{name} has unknown keys {sorted(unknown)}; valid: {sorted(known)}"
                )


MODES = {  # condition -> (learning, corrections fixed from the first cycle), report tag
    "plain": (False, frozenset(), "without"),
    "al": (True, frozenset(), "with"),
    "refined": (False, frozenset({"position", "orientation", "obstacle", "slip"}), "refined"),
}


def _conditions(cfg: Config) -> list[tuple[str, int]]:
    """(mode, cycle limit) runs: without learning at the largest limit, with learning per
    limit, and (``ablation``) the refined planner without the loop at the largest limit."""
    top = max(cfg.cycle_limits)
    conds = [("plain", top)] + [("al", c) for c in sorted(cfg.cycle_limits)]
    return conds + ([("refined", top)] if cfg.ablation else [])


def _tag(c: tuple[str, int]) -> str:
    return f"{MODES[c[0]][2]}_limit{c[1]}"


def episode_seed(cfg: Config, i: int) -> int:
    """The seed of episode i's scene (the same in every condition, and in the RL baseline)."""
    return cfg.seeds[0] * 1_000_003 + i


def build_world(cfg: Config):
    """The simulated cell and its action-learning world, with the config's overrides."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import jaxgrasp as jg
    from jaxgrasp.sim import clutter, pick_place

    cell_cfg = clutter.CellConfig(**{k: _tuple(v) for k, v in cfg.cell.items()})
    if cfg.detector:  # its episodes repaint the objects
        cell_cfg = dataclasses.replace(cell_cfg, paintable=True)
    cell = clutter.ClutterCell(jg.robots.load(cfg.robot), cell_cfg)
    detector = None  # the colour detector
    if cfg.detector:
        from jaxgrasp.experiments import learned_detector

        detector = learned_detector.load(cfg.detector, score_threshold=cfg.detector_threshold,
                                         masks="grabcut")  # fmt: skip
    return pick_place.PickPlaceWorld(cell, pick_place.WorldConfig(**cfg.world), detector)


def _tuple(v):
    """YAML lists -> tuples (CellConfig is frozen and hashable)."""
    return tuple(v) if isinstance(v, list) else v


def start_episode(world, cfg: Config, i: int) -> str:
    """Set up episode i's scene in ``world`` from its own seed; returns the target's label.
    With a learned detector the objects are also painted (from a stream apart from the
    layout's, so the layout is the colour detector's)."""
    lo, hi = cfg.n_objects
    rng = np.random.default_rng(episode_seed(cfg, i))
    label = world.new_episode(rng, int(rng.integers(lo, hi + 1)))
    if cfg.detector:  # a learned detector: colours say nothing of the class
        from jaxgrasp.sim import detection_data

        paint = np.random.default_rng((episode_seed(cfg, i), 1))
        detection_data.recolour_objects(world.cell, paint)
    return label


def play_episode(world, cfg: Config, i: int, mode: str, limit: int, memory, weights) -> dict:
    """Episode i (its scene from its own seed) through the loop -> its log record."""
    from jaxgrasp.learning import action_learning as al

    label = start_episode(world, cfg, i)
    t0 = time.perf_counter()
    learning, fixed, _ = MODES[mode]
    r = al.run_episode(world, label=label, episode=i, cycle_limit=limit, beta_p=cfg.beta_p,
                       learning=learning, memory=memory, weights=weights,
                       fixed_corrections=fixed)  # fmt: skip
    return {
        "episode": i,
        "label": label,
        "n_objects": len(world.cell.active),
        "verified": r.success,
        "success": world.target_in_bin(),
        "cycles": r.cycles,
        "success_cycle": r.success_cycle,
        "seconds": time.perf_counter() - t0,
        "attempts": [common.plain(dataclasses.asdict(a)) for a in r.attempts],
    }


def run_condition(cfg: Config, mode: str, limit: int, log_path: str, progress: bool = False):
    """Run (or resume) one condition; each finished episode is appended to ``log_path`` (JSON
    lines), so a killed run resumes where it stopped: the memory is rebuilt from the logged
    attempts and the remaining episodes run as they would have."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm.auto import tqdm

    from jaxgrasp.learning import action_learning as al

    done = []
    if os.path.exists(log_path):
        with open(log_path) as f:
            for line in f:
                try:
                    done.append(json.loads(line))
                except json.JSONDecodeError:  # a line cut by the kill: run that episode again
                    break
    memory = al.Memory()
    for ep in done:
        for a in ep["attempts"]:
            memory.record(al.Attempt(**a))
    weights = al.weight_vector(cfg.weights or None)
    world = build_world(cfg)
    # rewrite the good lines, so that a partial last line is gone before appending
    with open(log_path, "w") as f:
        for ep in done:
            f.write(json.dumps(ep) + "\n")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {list(MODES)}, got {mode!r}")
    name = f"{MODES[mode][2]}, limit {limit}"
    todo = range(len(done), cfg.n_episodes)
    bar = tqdm(todo, desc=name, disable=not progress, initial=len(done), total=cfg.n_episodes)
    with open(log_path, "a") as f:
        for i in bar:
            rec = play_episode(world, cfg, i, mode, limit, memory, weights)
            f.write(json.dumps(common.plain(rec)) + "\n")
            f.flush()
    world.cell.close()
    with open(log_path) as f:
        return [json.loads(line) for line in f]


def sweep(
    cfg: Config,
    param: str,
    values: list,
    *,
    limit: int = 3,
    n_episodes: int = 20,
    learning: bool = True,
    progress: bool = False,
) -> list[dict]:
    """Success with action learning for each value of one config key (``beta_p``, or
    ``weights`` given as whole dicts), in the same scenes (episodes 0 .. n_episodes - 1), one
    in-process world for all points. Returns [{"value", "k", "n", "rate", "ci95", "grasps"}]."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tqdm.auto import tqdm

    from jaxgrasp.learning import action_learning as al

    if param not in ("beta_p", "weights"):
        raise ValueError(f"param must be 'beta_p' or 'weights', got {param!r}")
    world = build_world(cfg)
    out = []
    for v in values:
        c = dataclasses.replace(cfg, **{param: v})
        weights = al.weight_vector(c.weights or None)
        memory = al.Memory()
        recs = [
            play_episode(world, c, i, "al" if learning else "plain", limit, memory, weights)
            for i in tqdm(range(n_episodes), desc=f"{param}={v}", disable=not progress)
        ]
        wins = sum(r["success"] for r in recs)
        grasps = sum(a["action"].endswith("grasp") for r in recs for a in r["attempts"])
        ci = wilson_interval(wins, n_episodes)
        out.append({"value": v, "k": wins, "n": n_episodes, "rate": wins / n_episodes,
                    "ci95": ci, "grasps": grasps / n_episodes})  # fmt: skip
    world.cell.close()
    return out


def _success_within(episodes: list[dict], limit: int) -> np.ndarray:
    """Ground-truth success with at most ``limit`` cycles: the target ended in the bin and the
    loop stopped by then (for runs whose loop is the same up to that cycle)."""
    return np.array([e["success"] and e["cycles"] <= limit for e in episodes])


def media(cfg: Config, out: str | Path, episode: int = 0) -> list[str]:
    """``tray.png``: episode ``episode``'s tray from above the cell beside the eye-in-hand tray
    view the robot plans from; ``episode.gif``: that episode with action learning at the
    largest cycle limit (pushes, grasps, carries), filmed while it runs."""
    from jaxgrasp.learning import action_learning as al
    from jaxgrasp.sim import media as media_lib

    out = Path(out)
    world = build_world(cfg)
    cell = world.cell
    (tx, ty), (bx, by) = cell.cfg.tray_center, cell.cfg.bin_center
    lookat = (0.6 * tx + 0.4 * bx, 0.6 * ty + 0.4 * by, 0.0)
    view = dict(distance=0.75, azimuth=200.0, elevation=-55.0)
    cam = media_lib.OverviewCamera(cell.model, lookat, **view)
    small = media_lib.OverviewCamera(cell.model, lookat, **view, width=280, height=210)
    frames, steps = [], [0]

    def film(data):
        steps[0] += 1
        if steps[0] % 40 == 0:  # every 80 ms of simulated time
            frames.append(small.render(data))

    try:
        lo, hi = cfg.n_objects
        rng = np.random.default_rng(episode_seed(cfg, episode))
        world.new_episode(rng, int(rng.integers(lo, hi + 1)))  # the scene play_episode drops
        seen = world.perceive().left
        names = [media_lib.save_png(out / "tray.png", media_lib.side_by_side(
            cam.render(cell.data), seen, height=240))]  # fmt: skip
        cell.recorder = film
        play_episode(world, cfg, episode, "al", max(cfg.cycle_limits), al.Memory(),
                     al.weight_vector(cfg.weights or None))  # fmt: skip
    finally:
        cell.recorder = None
        cam.close()
        small.close()
        cell.close()
    return names + [media_lib.save_gif(out / "episode.gif", frames, fps=6.0, max_frames=45)]


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from concurrent.futures import ProcessPoolExecutor

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    conds = _conditions(cfg)
    logs = {c: str(out / f"episodes_{c[0]}_limit{c[1]}.jsonl") for c in conds}
    if cfg.workers == 1 or len(conds) == 1:
        runs = {c: run_condition(cfg, *c, logs[c], progress) for c in conds}
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(
            min(cfg.workers, len(conds)), mp_context=mp.get_context("spawn")
        ) as ex:
            futs = {c: ex.submit(run_condition, cfg, *c, logs[c], progress) for c in conds}
            runs = {c: f.result() for c, f in futs.items()}
    plain = runs[conds[0]]
    rows, summary = [], {}
    for limit in sorted(cfg.cycle_limits):
        s_plain = _success_within(plain, limit)
        s_al = _success_within(runs[("al", limit)], limit)
        n = len(s_al)
        for learning, s in ((False, s_plain), (True, s_al)):
            k = int(s.sum())
            lo, hi = wilson_interval(k, len(s))
            tag = "with" if learning else "without"
            rows.append(
                common.row(
                    f"success rate {tag} action learning, cycle limit {limit}",
                    "fraction",
                    PAPER.get((learning, limit)),
                    k / len(s),
                )
            )
            rows.append(common.row(f"  95% CI low ({tag}, limit {limit})", "fraction", None, lo))
            rows.append(common.row(f"  95% CI high ({tag}, limit {limit})", "fraction", None, hi))
            summary[f"{tag}_limit{limit}"] = {
                "k": k,
                "n": len(s),
                "rate": k / len(s),
                "ci95": [lo, hi],
            }
        p = fisher_exact_p(int(s_al.sum()), n, int(s_plain.sum()), len(s_plain))
        rows.append(common.row(f"gain p-value (Fisher exact), limit {limit}", "", None, p))
        summary[f"p_value_limit{limit}"] = p
    top = max(cfg.cycle_limits)
    al_max = runs[("al", top)]
    if ("refined", top) in runs:
        s_ref = _success_within(runs[("refined", top)], top)
        k = int(s_ref.sum())
        lo, hi = wilson_interval(k, len(s_ref))
        rows.append(common.row(f"ablation: refined planner without action learning, limit {top}",
                               "fraction", None, k / len(s_ref)))  # fmt: skip
        rows.append(common.row(f"  95% CI low (refined, limit {top})", "fraction", None, lo))
        rows.append(common.row(f"  95% CI high (refined, limit {top})", "fraction", None, hi))
        summary[f"refined_limit{top}"] = {"k": k, "n": len(s_ref), "rate": k / len(s_ref),
                                          "ci95": [lo, hi]}  # fmt: skip
        s_al_top = _success_within(al_max, top)
        p = fisher_exact_p(int(s_al_top.sum()), len(s_al_top), k, len(s_ref))
        rows.append(common.row(f"action learning vs refined planner p-value, limit {top}", "",
                               None, p))  # fmt: skip
        summary[f"p_value_al_vs_refined_limit{top}"] = p
    cycles = np.array([e["cycles"] for e in al_max])
    rows.append(
        common.row(
            f"mean cycles used with action learning (limit {max(cfg.cycle_limits)})",
            "cycles",
            None,
            float(cycles.mean()),
        )
    )
    grasps = [a for e in al_max for a in e["attempts"] if a["action"].endswith("grasp")]
    rows.append(
        common.row(
            "grasps per episode with action learning", "grasps", None, len(grasps) / len(al_max)
        )
    )
    agree = np.mean([e["verified"] == e["success"] for c in conds for e in runs[c]])
    rows.append(
        common.row(
            "verification by re-detection agrees with ground truth", "fraction", None, float(agree)
        )
    )
    causes = {}
    for c in conds:
        cnt: dict[str, int] = {}
        for e in runs[c]:
            for a in e["attempts"]:
                if a["cause"] is not None:
                    cnt[a["cause"]] = cnt.get(a["cause"], 0) + 1
        causes[_tag(c)] = cnt
    betas = {_tag(c): [a["beta"] for e in runs[c] for a in e["attempts"]] for c in conds}
    figures = _figures(out, cfg, runs, conds, betas)
    scene = common.scene_media(media, cfg, out)
    per_class = {}
    for e in al_max:
        per_class.setdefault(e["label"], []).append(e["success"])
    perception = (
        f"the learned detector {cfg.detector} on objects coloured independently of their class"
        if cfg.detector
        else "colour detector (one hue per class) in place of YOLOv3"
    )
    setting = (
        f"simulated (MuJoCo renders and physics), {cfg.n_episodes} episodes per condition, "
        f"{cfg.n_objects[0]}-{cfg.n_objects[1]} objects of paper A's 10 classes per tray, "
        f"beta_p = {cfg.beta_p}, {perception}, parallel-jaw gripper in place of the "
        "three-finger hand"
    )
    result = common.results_document(
        "action-learning",
        cfg,
        rows,
        setting=setting,
        extra={
            "summary": summary,
            "failure_causes": causes,
            "per_class_success_with_al": {k: float(np.mean(v)) for k, v in per_class.items()},
            "seconds_per_episode": {
                _tag(c): float(np.mean([e["seconds"] for e in runs[c]])) for c in conds
            },
            "figures": figures,
            "media": scene,
            "episode_logs": [Path(v).name for v in logs.values()],
            "wall_s": time.perf_counter() - t_start,
        },
    )
    common.write_results(
        out, result, title="Paper A: self-correcting grasping with action learning (simulated)"
    )
    return result


def _figures(out: Path, cfg: Config, runs, conds, betas) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    # Fig. 17: distribution of beta over attempts, with beta_p, and normal fits
    fig, ax = plt.subplots(figsize=(6, 4))
    xs = np.linspace(0, 100, 400)
    for k, (key, b) in enumerate(betas.items()):
        b = np.asarray(b, float)
        if b.size < 2:
            continue
        col = f"C{k}"
        ax.hist(b, bins=40, range=(0, 100), density=True, alpha=0.3, color=col, label=key)
        mu, sd = b.mean(), max(b.std(), 1e-6)
        pdf = np.exp(-0.5 * ((xs - mu) / sd) ** 2) / (sd * np.sqrt(2 * np.pi))
        ax.plot(xs, pdf, color=col, label=f"normal fit: {mu:.0f} +- {sd:.0f}")
    ax.axvline(cfg.beta_p, color="k", ls="--", label=f"beta_p = {cfg.beta_p:g}")
    ax.set_xlabel("environment assessment beta (attempts that saw the target)")
    ax.set_ylabel("density")
    ax.legend(fontsize=7)
    names.append(common.save_png(fig, out, "fig17_beta_pdf.png"))
    # success rate at each cycle limit
    fig, ax = plt.subplots(figsize=(6, 4))
    limits = np.arange(1, max(cfg.cycle_limits) + 1)
    for c in conds:
        rate = [_success_within(runs[c], k).mean() for k in limits if k <= c[1]]
        ax.plot(
            limits[: len(rate)],
            rate,
            "o-",
            label=_tag(c),
        )
    for (learning, limit), p in PAPER.items():
        ax.plot([limit], [p], "x", color="C3" if learning else "C7", ms=9)
    ax.set_xlabel("cycles allowed")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.set_xticks(limits)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, title="x: paper A", title_fontsize=8)
    names.append(common.save_png(fig, out, "success_vs_cycles.png"))
    # learning over episodes: rolling success with action learning
    fig, ax = plt.subplots(figsize=(6, 4))
    for c in conds:
        s = _success_within(runs[c], c[1]).astype(float)
        w = max(1, min(50, len(s) // 5))
        roll = np.convolve(s, np.ones(w) / w, mode="valid")
        ax.plot(
            np.arange(w, len(s) + 1),
            roll,
            label=_tag(c),
        )
    ax.set_xlabel("episode")
    ax.set_ylabel("success rate (rolling mean)")
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    names.append(common.save_png(fig, out, "success_over_episodes.png"))
    return names
