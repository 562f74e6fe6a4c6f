"""Reproduction of paper B's grasp success per object (Table 5.4), in simulation.

Simulated setting: each attempt places one of paper B's four objects (cylinder, rectangle,
round, square; primitives, sizes in the config) at a random position and yaw on a table; a top
view gives its silhouette (the footprint projected at the *perceived* pose: the true pose plus
Gaussian noise with our eye-in-hand localisation's measured error), ``jg.grasp.antipodal_grasps``
picks the best antipodal grasp on it, and a free-floating parallel-jaw gripper executes it in
MJX (``jaxgrasp.sim.grasp_trials``: approach 100 mm above, descend, close, lift 10 cm, shake,
hold). Success = the object is lifted and still between the fingers. On the same attempts,
paper B's GraspNet chooses too (``graspnet.enabled``): trained in the run from scratch on
5 demonstrators x 20 demonstrated grasps per object, it scores crops of a top view centred at
the perceived position (``jaxgrasp.experiments.grasp_learning``); ``lfd-graspnet`` compares it
further. Counts: 25 attempts per object as in the paper, and many more with Wilson 95%
intervals.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments import grasp_learning as L
from jaxgrasp.experiments.grasp_learning import GraspNetConfig
from jaxgrasp.experiments.grasp_setup import (
    GripperConfig,
    NoiseConfig,
    ScorerConfig,
    film_trial,
    scorer_grasps,
)
from jaxgrasp.stats import wilson_interval


@dataclasses.dataclass(frozen=True)
class LfdObject:
    name: str
    shape: str
    size: list[float]
    mass: float = 0.1
    paper_success: float | None = None


@dataclasses.dataclass(frozen=True)
class PerceptionConfig:
    """How the cell perceives the object's pose. "noise": the true pose plus Gaussian noise
    (``noise:``, our eye-in-hand localisation's measured error). "learned": an overhead image
    of the table (paper B's scene, the other objects about it, colours drawn independently of
    the class) through the saved detector at ``detector`` (a folder of
    ``learned_detector.save``, e.g. experiments/results/detection_b_cpu/detectors/adam), the
    pose located from the detection's outline (``table_perception``)."""

    mode: str = "noise"
    detector: str = ""
    score_threshold: float = 0.3
    others: int = 3  # further objects on the table

    def __post_init__(self):
        if self.mode not in ("noise", "learned"):
            raise ValueError(f"perception.mode must be 'noise' or 'learned', got {self.mode!r}")
        if self.mode == "learned" and not self.detector:
            raise ValueError("perception.detector must name a saved detector folder")
        if not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f"perception.score_threshold must be in [0, 1], got "
                             f"{self.score_threshold}")  # fmt: skip
        if self.others < 0:
            raise ValueError(f"perception.others must be >= 0, got {self.others}")


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    objects: list[LfdObject] = dataclasses.field(default_factory=list)
    attempts: list[int] = dataclasses.field(default_factory=lambda: [25, 1000])
    workspace_half_extent_m: float = 0.1
    noise: NoiseConfig = dataclasses.field(default_factory=NoiseConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    scorer: ScorerConfig = dataclasses.field(default_factory=ScorerConfig)
    gripper: GripperConfig = dataclasses.field(default_factory=GripperConfig)
    graspnet: GraspNetConfig = dataclasses.field(default_factory=GraspNetConfig)
    friction: float = 0.8  # object and table
    chunk: int = 25  # environments per MJX rollout (one compiled shape; GPU: thousands)
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "lfd-grasp":
            raise ValueError(f"experiment must be 'lfd-grasp', got {self.experiment!r}")
        if not self.objects:
            raise ValueError("objects must list at least one object")
        if not self.attempts or min(self.attempts) < 1:
            raise ValueError(f"attempts must be positive counts, got {self.attempts}")
        if self.chunk < 1:
            raise ValueError(f"chunk must be >= 1, got {self.chunk}")


class Plan(NamedTuple):
    """n planned attempts: the true object poses (n, 3) x, y [m], yaw [rad]; the perceived
    ones (n, 3) (NaN where the camera did not find the object); the scorer's top grasp on each
    perceived silhouette (n, 4) x, y [m], gripper yaw [rad], opening [m] (zeros where none);
    whether a grasp was found (n,) and its score (n,)."""

    pose: np.ndarray
    seen: np.ndarray
    grasp: np.ndarray
    found: np.ndarray
    score: np.ndarray


def attempt_batch(
    cfg: Config,
    obj,
    trials,
    rng: np.random.Generator,
    n: int,
    eyes=None,
    name: str = "",
    net=None,
) -> tuple[np.ndarray, Plan, np.ndarray | None]:
    """n attempts on one object: random poses, perceived silhouettes, scorer, MJX trials.
    Returns (success (n,), the ``Plan``, GraspNet's success (n,) on the same attempts or
    None); ``eyes`` and ``name`` as ``plan_grasps``; ``net``: (the trained GraspNet, the
    ``GraspViews``, the object's index in them) or None."""
    plan = plan_grasps(cfg, obj, rng, n, eyes, name)
    out = trials.run(plan.pose, plan.grasp)
    success = np.asarray(out["success"]) & plan.found
    if net is None:
        return success, plan, None
    saved, views, k = net
    located = np.all(np.isfinite(plan.seen), axis=1)
    seen = np.where(located[:, None], plan.seen, plan.pose)  # a missed target fails below
    im = views.views(k, plan.pose, seen[:, :2], rng)
    grasp = L.choose_grasps(cfg.graspnet.view, saved, im, seen, L.opening(cfg.gripper))
    return success, plan, np.asarray(trials.run(plan.pose, grasp)["success"]) & located


def plan_grasps(cfg: Config, obj, rng: np.random.Generator, n: int, eyes=None,
                name: str = "") -> Plan:  # fmt: skip
    """n random object poses and the scorer's top grasp on each perceived silhouette (a
    ``Plan``). ``eyes``: a ``table_perception.TablePerception`` that locates object ``name``
    (perception.mode "learned"; a target it misses gets no grasp); None: the true pose plus
    the configured noise."""
    h = cfg.workspace_half_extent_m
    pose = np.c_[rng.uniform(-h, h, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    if eyes is None:
        seen = pose + np.c_[rng.normal(0, cfg.noise.position_m, (n, 2)),
                            rng.normal(0, np.deg2rad(cfg.noise.yaw_deg), n)]  # fmt: skip
        located = np.ones(n, bool)
    else:
        seen, located, _ = eyes.locate(name, pose, rng)
        seen = np.where(located[:, None], seen, pose)  # a missed target: planned, then failed
    grasp, found, score = scorer_grasps(obj, seen, cfg.scorer, cfg.gripper)
    found &= located
    grasp[~found] = [0.0, 0.0, 0.0, 0.0]  # no grasp: the attempt is a failure, run it anyway
    seen = np.where(located[:, None], seen, np.nan)
    return Plan(pose, seen, grasp, found, score)


def _tally(success: np.ndarray) -> dict:
    lo, hi = wilson_interval(int(success.sum()), len(success))
    return {"successes": int(success.sum()), "attempts": len(success),
            "rate": float(success.mean()), "ci95": [lo, hi]}  # fmt: skip


def _success_rows(o: LfdObject, n: int, t: dict, who: str) -> list[dict]:
    rows = [common.row(f"{o.name}: grasp success{who}, {n} attempts", "fraction",
                       o.paper_success, t["rate"])]  # fmt: skip
    if n > 25:
        for side, v in zip(("low", "high"), t["ci95"], strict=True):
            rows.append(common.row(f"{o.name}{who}: 95% CI {side} ({n} attempts)", "fraction",
                                   None, v))  # fmt: skip
    return rows


def graspnet_for(cfg: Config, out: Path, progress: bool = True):
    """(GraspNet trained on the demonstrations of cfg's objects, their ``GraspViews``), or
    None when graspnet.enabled is off (``grasp_learning.demo_graspnet``)."""
    if not cfg.graspnet.enabled:
        return None
    from jaxgrasp.sim import grasp_trials as G

    objects = [G.TrialObject(o.shape, tuple(o.size), mass=o.mass) for o in cfg.objects]
    names = [o.name for o in cfg.objects]
    h = cfg.workspace_half_extent_m
    return L.demo_graspnet(cfg.graspnet, objects, names, h, out, seed=cfg.seeds[0],
                           progress=progress)  # fmt: skip


def perception_errors(o: LfdObject, seen: np.ndarray, true: np.ndarray) -> dict:
    """How well the camera located the object: the share found, the position error's median
    and 95th percentile [mm] and, for a box, the yaw error's [deg] (modulo its footprint's
    symmetry: pi, or pi / 2 for a square)."""
    ok = np.all(np.isfinite(seen), axis=1)
    out = {"located": float(ok.mean())}
    if not ok.any():
        return out
    e_mm = 1e3 * np.hypot(*(seen[ok, :2] - true[ok, :2]).T)
    out["position_error_mm"] = {"median": float(np.median(e_mm)),
                                "p95": float(np.percentile(e_mm, 95))}  # fmt: skip
    if o.shape == "box":
        period = np.pi / 2 if np.isclose(o.size[0], o.size[1]) else np.pi
        d = (seen[ok, 2] - true[ok, 2] + period / 2) % period - period / 2
        e_deg = np.degrees(np.abs(d))
        out["yaw_error_deg"] = {"median": float(np.median(e_deg)),
                                "p95": float(np.percentile(e_deg, 95))}  # fmt: skip
    return out


def perception_for(cfg: Config):
    """The ``TablePerception`` of perception.mode "learned" (None for "noise")."""
    if cfg.perception.mode != "learned":
        return None
    from jaxgrasp.experiments import learned_detector, table_perception

    detector = learned_detector.load(cfg.perception.detector, masks="grabcut",
                                     score_threshold=cfg.perception.score_threshold)  # fmt: skip
    return table_perception.TablePerception(detector, others=cfg.perception.others)


def media(cfg: Config, out: str | Path) -> list[str]:
    """A filmed trial of the first object: the perceived silhouette's top grasp at a random
    pose (the reproduction's first attempt on it)."""
    from jaxgrasp.sim import grasp_trials as G

    o = cfg.objects[0]
    obj = G.TrialObject(o.shape, tuple(o.size), mass=o.mass)
    rng = np.random.default_rng([cfg.seeds[0], 0, cfg.attempts[0]])
    eyes = perception_for(cfg)
    plan = plan_grasps(cfg, obj, rng, cfg.chunk, eyes, o.name)
    return film_trial(obj, plan.grasp[0], plan.pose[0], cfg.gripper.build(), cfg.friction,
                      Path(out), f"trial_{o.name}")  # fmt: skip


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    from jaxgrasp.sim import grasp_trials as G

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    gripper = cfg.gripper.build()
    rows, per_object = [], {}
    total = len(cfg.objects) * sum(-(-n // cfg.chunk) for n in cfg.attempts)
    bar = tqdm(total=total, desc="lfd-grasp trials (chunks)", disable=not progress)
    eyes = perception_for(cfg)
    net = graspnet_for(cfg, out, progress)
    for k, o in enumerate(cfg.objects):
        obj = G.TrialObject(o.shape, tuple(o.size), mass=o.mass)
        trials = G.GraspTrials(obj, gripper=gripper, friction=cfg.friction)
        per_object[o.name] = {}
        for n in cfg.attempts:
            rng = np.random.default_rng([cfg.seeds[0], k, n])
            succ, found, seen, true, learned = [], [], [], [], []
            for start in range(0, n, cfg.chunk):  # fixed-size chunks: one compiled rollout
                s, plan, s_net = attempt_batch(cfg, obj, trials, rng, cfg.chunk, eyes, o.name,
                                               None if net is None else (*net, k))  # fmt: skip
                take = min(cfg.chunk, n - start)
                for acc, v in ((succ, s), (found, plan.found), (seen, plan.seen),
                               (true, plan.pose), (learned, s_net)):  # fmt: skip
                    acc.append(None if v is None else v[:take])
                bar.update(1)
            succ, found = np.concatenate(succ), np.concatenate(found)
            per_object[o.name][n] = _tally(succ)
            per_object[o.name][n]["no_grasp_found"] = int((~found).sum())
            if eyes is not None:
                pe = perception_errors(o, np.concatenate(seen), np.concatenate(true))
                per_object[o.name][n]["perception"] = pe
                rows.append(common.row(f"{o.name}: located ({n} attempts)", "fraction", None,
                                       pe["located"]))  # fmt: skip
                if "position_error_mm" in pe:
                    median_mm = pe["position_error_mm"]["median"]
                    rows.append(common.row(f"{o.name}: position error, median ({n} attempts)",
                                           "mm", None, median_mm))  # fmt: skip
            rows += _success_rows(o, n, per_object[o.name][n], "")
            if net is not None:
                per_object[o.name][n]["graspnet"] = _tally(np.concatenate(learned))
                rows += _success_rows(o, n, per_object[o.name][n]["graspnet"], ", GraspNet")
    bar.close()
    if eyes is None:
        seen_how = f"noise {1e3 * cfg.noise.position_m:.1f} mm, {cfg.noise.yaw_deg} deg"
    else:
        eyes.close()
        seen_how = (f"located by the learned detector {cfg.perception.detector} on an overhead "
                    f"render with {cfg.perception.others} other objects, colours drawn "
                    "independently of the class")  # fmt: skip
    figures = [_figure(out, cfg, per_object)]
    scene = common.scene_media(media, cfg, out)
    setting = (
        "simulated: MJX trials of a free-floating parallel-jaw gripper (max opening "
        f"{cfg.gripper.max_opening} m), objects at random x, y in +-{cfg.workspace_half_extent_m}"
        " m and random yaw, grasps by jg.grasp.antipodal_grasps on the silhouette at the "
        f"perceived pose ({seen_how}), friction {cfg.friction}"
    )
    if net is not None:
        net[1].close()
        setting += (
            "; beside them on the same attempts, paper B's GraspNet trained here from scratch on "
            f"5 demonstrators x {cfg.graspnet.demos.per_demonstrator} demonstrated grasps per "
            f"object (top views {1e3 * cfg.graspnet.view.metres_per_px:g} mm / px centred at the "
            "perceived position; the best of its candidate crops, the gripper opened fully)"
        )
    result = common.results_document(
        "lfd-grasp",
        cfg,
        rows,
        setting=setting,
        extra={
            "per_object": per_object,
            "figures": figures,
            "media": scene,
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(out, result, title="Paper B, Table 5.4: grasp success per object")
    return result


def _figure(out: Path, cfg: Config, per_object: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(cfg.attempts)
    names = list(per_object)
    bars = {f"analytic scorer ({n} attempts, 95% CI)": [per_object[k][n] for k in names]}
    if all("graspnet" in per_object[k][n] for k in names):
        bars[f"GraspNet ({n} attempts, 95% CI)"] = [per_object[k][n]["graspnet"] for k in names]
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(names))
    w = 0.8 / (len(bars) + 1)
    for i, (label, t) in enumerate(bars.items()):
        rate = np.array([v["rate"] for v in t])
        err = np.array([[v["rate"] - v["ci95"][0], v["ci95"][1] - v["rate"]] for v in t]).T
        ax.bar(x + (i - len(bars) / 2) * w, rate, w, yerr=err, capsize=3, label=label)
    paper = [o.paper_success if o.paper_success is not None else np.nan for o in cfg.objects]
    ax.bar(x + len(bars) / 2 * w, paper, w, label="paper B (25 attempts, real robot)")
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("grasp success")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    return common.save_png(fig, out, "grasp_success.png")
