"""Paper B's GraspNet (thesis Sec. 4.2.3), trained here from scratch, against the analytic scorer
and a GG-CNN-style dense network: top-1 grasp success in MJX trials, in simulation.

Simulated setting: one object at a random pose on the table, seen from above by an
orthographic camera (``jaxgrasp.sim.grasp_views``: 2 mm / px, colours and light drawn per
view) centred at the *perceived* position (the true one plus Gaussian noise); the chosen grasp
is executed by the free-floating parallel-jaw gripper of ``jaxgrasp.sim.grasp_trials``
(approach 100 mm above, descend, close, lift, shake, hold).

The grasp choosers, each given the same attempts:

* ``analytic``: ``jg.grasp.antipodal_grasps`` on the silhouette at the perceived pose (the
  ``lfd-grasp`` reproduction's policy);
* ``graspnet_demos``: GraspNet trained as paper B trains it, from demonstrations: 5
  demonstrators x 20 grasps per object (``demo_scripts.demonstrated_grasps``: the hand closes
  across the narrow side) give the positives (Q = 1, their closing direction), crops moved off
  the demonstrated point the negatives (Q = 0). Only paper B's four objects are demonstrated;
  the others are shapes it never saw;
* ``graspnet_trials``: the same network trained from MJX trial outcomes (beyond the paper):
  at training poses of every object, a few candidate centres x K closing directions are tried
  in physics; Q's target is whether any direction held the object, the angle's the nearest
  direction that did;
* ``ggcnn_trials``: the dense GG-CNN-style network on the same trials (each successful grasp
  paints its quality, angle and opening into the maps).

GraspNet scores a grid of candidate centres about the perceived position (a crop centred on
each) and takes the one of highest Q with its angle (eq. 4-1); GG-CNN takes its quality map's
maximum. Both open the gripper fully. The test poses are drawn apart from the training ones.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments import grasp_learning as L
from jaxgrasp.experiments.grasp_learning import DemoConfig, ViewConfig
from jaxgrasp.experiments.grasp_setup import (
    GripperConfig,
    NoiseConfig,
    ScorerConfig,
    scorer_grasps,
)
from jaxgrasp.learning.graspnet import GraspTrainSettings
from jaxgrasp.stats import wilson_interval

METHODS = ("analytic", "graspnet_demos", "graspnet_trials", "ggcnn_trials")


@dataclasses.dataclass(frozen=True)
class GraspObject:
    """An object of the comparison (shape and size as ``grasp_trials.TrialObject``);
    ``demonstrated``: one of paper B's four, which the demonstrations show."""

    name: str
    shape: str
    size: list[float]
    sides: int = 3
    vertices: list | None = None
    mass: float = 0.1
    demonstrated: bool = False

    def trial_object(self):
        from jaxgrasp.sim.grasp_trials import TrialObject

        v = None if self.vertices is None else tuple(map(tuple, self.vertices))
        return TrialObject(
            self.shape, tuple(self.size), mass=self.mass, sides=self.sides, vertices=v
        )


@dataclasses.dataclass(frozen=True)
class TrialData:
    """Training trials per object: poses, candidate centres per pose (the first at the perceived
    position, the rest within offset_m of it), closing directions per centre."""

    poses: int = 40
    centres: int = 3
    angles: int = 6
    offset_m: float = 0.016


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    objects: list[GraspObject] = dataclasses.field(default_factory=list)
    view: ViewConfig = dataclasses.field(default_factory=ViewConfig)
    demos: DemoConfig = dataclasses.field(default_factory=DemoConfig)
    trials: TrialData = dataclasses.field(default_factory=TrialData)
    attempts: int = 100  # test attempts per object
    workspace_half_extent_m: float = 0.1
    noise: NoiseConfig = dataclasses.field(default_factory=NoiseConfig)
    scorer: ScorerConfig = dataclasses.field(default_factory=ScorerConfig)
    gripper: GripperConfig = dataclasses.field(default_factory=GripperConfig)
    friction: float = 0.5
    graspnet_demos: GraspTrainSettings = GraspTrainSettings(group="klein")
    graspnet_trials: GraspTrainSettings = GraspTrainSettings()
    ggcnn_trials: GraspTrainSettings = GraspTrainSettings(batch_size=16, learning_rate=1e-3)
    chunk: int = 64  # environments per MJX rollout (one compiled shape per object)
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "lfd-graspnet":
            raise ValueError(f"experiment must be 'lfd-graspnet', got {self.experiment!r}")
        if not self.objects:
            raise ValueError("objects must list at least one object")
        if not any(o.demonstrated for o in self.objects):
            raise ValueError("at least one object must be demonstrated (paper B's four are)")
        if self.view.reach_px(self.demos.negative_offset_m[1], self.trials.offset_m) > (
            self.view.side_px // 2
        ):
            raise ValueError(
                "view.side_px must hold the crops at the candidates', negatives' "
                "and training trials' offsets"
            )
        if self.attempts < 1 or self.chunk < 1:
            raise ValueError("attempts and chunk must be >= 1")


# ------------------------------------------------------------------------------ the data


def _random_pose(rng, cfg: Config, n: int):
    h = cfg.workspace_half_extent_m
    pose = np.c_[rng.uniform(-h, h, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    seen = (
        pose
        + np.c_[
            rng.normal(0, cfg.noise.position_m, (n, 2)),
            rng.normal(0, np.deg2rad(cfg.noise.yaw_deg), n),
        ]
    )
    return pose, seen


def trial_samples(cfg: Config, views, trials: dict, rng: np.random.Generator, progress=True):
    """GraspNet's and GG-CNN's training sets from MJX trials at training poses of every
    object: (GraspSamples, GraspMaps, the share of successful trials per object)."""
    from tqdm.auto import tqdm

    from jaxgrasp.learning import graspnet as N
    from jaxgrasp.sim import grasp_views as V

    t, view = cfg.trials, cfg.view
    P, G = view.crop_px, view.ggcnn_px
    crops, q, ang, ok, images, maps, rate = [], [], [], [], [], [], {}
    bar = tqdm(cfg.objects, desc="lfd-graspnet training trials (objects)", disable=not progress)
    for k, o in enumerate(bar):
        pose, seen = _random_pose(rng, cfg, t.poses)
        im = views.views(k, pose, seen[:, :2], rng)
        r = t.offset_m * np.sqrt(rng.uniform(0, 1, (t.poses, t.centres)))
        a = rng.uniform(-np.pi, np.pi, (t.poses, t.centres))
        off = L.to_px(np.stack([r * np.cos(a), r * np.sin(a)], -1), view)
        off[:, 0] = 0  # the first candidate at the perceived position
        phi = (
            rng.uniform(0, np.pi, (t.poses, t.centres, 1)) + np.pi * np.arange(t.angles) / t.angles
        )
        centre = seen[:, None, :2] + L.to_metres(off, view)  # (P, C, 2) world
        grasp = np.zeros(phi.shape + (4,))  # (P, C, K, 4) x, y, gripper yaw, opening
        grasp[..., :2] = centre[:, :, None]
        grasp[..., 2] = phi - 0.5 * np.pi  # the jaws close along the gripper's y axis
        grasp[..., 3] = L.opening(cfg.gripper)
        obj_pose = np.broadcast_to(pose[:, None, None], grasp.shape[:3] + (3,))
        success = L.run_trials(
            trials[o.name], obj_pose.reshape(-1, 3), grasp.reshape(-1, 4), cfg.chunk
        ).reshape(phi.shape)
        rate[o.name] = float(success.mean())
        crops.append(V.crops(im, off, P).reshape(-1, P, P, 3))
        q.append(success.any(-1).ravel().astype(np.float32))
        ang.append(phi.reshape(-1, t.angles))
        ok.append(success.reshape(-1, t.angles))
        # GG-CNN: the central ggcnn_px of each view, every good trial painted at its centre
        lo = (view.side_px - G) // 2
        images.append(im[:, lo : lo + G, lo : lo + G])
        pix = np.repeat(off[:, :, None] + (G - 1) / 2, t.angles, 2)
        maps.append(
            N.grasp_maps(
                G,
                pix.reshape(t.poses, -1, 2),
                phi.reshape(t.poses, -1) % np.pi,
                success.reshape(t.poses, -1),
                np.full((t.poses, t.centres * t.angles), L.opening(cfg.gripper)),
            )
        )
    samples = N.GraspSamples(
        np.concatenate(crops),
        np.concatenate(q),
        np.concatenate(ang).astype(np.float32),
        np.concatenate(ok),
    )
    grasp_maps = N.GraspMaps(
        np.concatenate(images), *(np.concatenate(m) for m in zip(*maps, strict=True))
    )
    return samples, grasp_maps, rate


# ------------------------------------------------------------------------------ choosing


# ------------------------------------------------------------------------------ the run


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    from jaxgrasp import io
    from jaxgrasp.learning import graspnet as N
    from jaxgrasp.sim import grasp_trials as G
    from jaxgrasp.sim import grasp_views as V

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    objects = [o.trial_object() for o in cfg.objects]
    views = V.GraspViews(objects, side_px=cfg.view.side_px, metres_per_px=cfg.view.metres_per_px)
    trials = {
        o.name: G.GraspTrials(t, gripper=cfg.gripper.build(), friction=cfg.friction)
        for o, t in zip(cfg.objects, objects, strict=True)
    }
    seed = cfg.seeds[0]
    cache = out / "cache" / "training_data.npz"
    if cache.exists():
        data = io.load_npz(cache)
        demos = N.GraspSamples(*(data[f"demos_{f}"] for f in N.GraspSamples._fields))
        tsamp = N.GraspSamples(*(data[f"trials_{f}"] for f in N.GraspSamples._fields))
        tmaps = N.GraspMaps(*(data[f"maps_{f}"] for f in N.GraspMaps._fields))
        train_rate = {k: float(v) for k, v in zip(data["rate_names"], data["rate"], strict=True)}
    else:
        names = [o.name if o.demonstrated else None for o in cfg.objects]
        demos = L.demo_samples(names, views, np.random.default_rng([seed, 1]), cfg.view,
                             cfg.demos, cfg.workspace_half_extent_m)  # fmt: skip
        tsamp, tmaps, train_rate = trial_samples(
            cfg, views, trials, np.random.default_rng([seed, 2]), progress
        )
        io.save_npz_atomic(
            cache,
            **{f"demos_{f}": v for f, v in demos._asdict().items()},
            **{f"trials_{f}": v for f, v in tsamp._asdict().items()},
            **{f"maps_{f}": v for f, v in tmaps._asdict().items()},
            rate_names=np.array(list(train_rate)),
            rate=np.array(list(train_rate.values())),
        )
    nets, losses = {}, {}
    for name, data in (
        ("graspnet_demos", demos),
        ("graspnet_trials", tsamp),
        ("ggcnn_trials", tmaps),
    ):
        nets[name], losses[name] = L.train_or_load(
            name, getattr(cfg, name), data, out, cfg.view, seed=seed, progress=progress
        )
    rng = np.random.default_rng([seed, 3])  # test poses: apart from the training draws
    results = {}
    bar = tqdm(total=len(cfg.objects), desc="lfd-graspnet test attempts", disable=not progress)
    for k, (o, obj) in enumerate(zip(cfg.objects, objects, strict=True)):
        pose, seen = _random_pose(rng, cfg, cfg.attempts)
        im = views.views(k, pose, seen[:, :2], rng)
        grasps = {"analytic": scorer_grasps(obj, seen, cfg.scorer, cfg.gripper)[0]}
        for m in METHODS[1:]:
            grasps[m] = L.choose_grasps(cfg.view, nets[m], im, seen, L.opening(cfg.gripper))
        every = np.concatenate(list(grasps.values()))
        ok = L.run_trials(trials[o.name], np.tile(pose, (len(METHODS), 1)), every, cfg.chunk)
        results[o.name] = {}
        for m, s in zip(METHODS, ok.reshape(len(METHODS), -1), strict=True):
            lo, hi = wilson_interval(int(s.sum()), len(s))
            results[o.name][m] = {
                "successes": int(s.sum()),
                "attempts": len(s),
                "rate": float(s.mean()),
                "ci95": [lo, hi],
            }
        bar.update(1)
    bar.close()
    views.close()
    rows = _rows(cfg, results)
    for name, net in nets.items():
        rows.append(common.row(f"{name}: parameters", "count", None, N.parameter_count(net.params)))
    figures = [_figure(out, cfg, results)]
    figures.append(_figure_losses(out, losses))
    setting = (
        f"simulated: MJX trials of a free-floating parallel-jaw gripper (max opening "
        f"{cfg.gripper.max_opening} m, pad friction {cfg.gripper.friction}, object friction "
        f"{cfg.friction}); objects at random x, y in +-{cfg.workspace_half_extent_m} m and yaw; "
        f"top views {cfg.view.side_px} px at {1e3 * cfg.view.metres_per_px:g} mm / px centred at "
        "the "
        f"perceived position (noise {1e3 * cfg.noise.position_m:g} mm, {cfg.noise.yaw_deg} deg); "
        "networks trained here from scratch on these renders and trials"
    )
    extra = {
        "per_object": results,
        "training_trial_success": train_rate,
        "training_samples": {
            "demos": len(demos.crops),
            "trial_crops": len(tsamp.crops),
            "trial_views": len(tmaps.images),
        },
        "figures": figures,
        "wall_seconds": time.perf_counter() - t_start,
    }
    result = common.results_document("lfd-graspnet", cfg, rows, setting=setting, extra=extra)
    common.write_results(
        out,
        result,
        title="Paper B's GraspNet against the analytic scorer and GG-CNN: top-1 grasp success",
        sections=_table_md(cfg, results),
    )
    return result


def _rows(cfg: Config, results: dict) -> list[dict]:
    rows = []
    for o in cfg.objects:
        for m in METHODS:
            r = results[o.name][m]
            rows.append(
                common.row(
                    f"{o.name}: top-1 success, {m} (n = {r['attempts']})",
                    "fraction",
                    None,
                    r["rate"],
                )
            )
    for group, members in (
        ("paper B's objects", [o for o in cfg.objects if o.demonstrated]),
        ("other shapes", [o for o in cfg.objects if not o.demonstrated]),
    ):
        if not members:
            continue
        for m in METHODS:
            s = sum(results[o.name][m]["successes"] for o in members)
            n = sum(results[o.name][m]["attempts"] for o in members)
            rows.append(
                common.row(f"{group}: top-1 success, {m} (n = {n})", "fraction", None, s / n)
            )
    return rows


def _table_md(cfg: Config, results: dict) -> str:
    head = "| object | " + " | ".join(METHODS) + " |\n|---|" + "---:|" * len(METHODS)
    lines = ["## Top-1 success per object (95% Wilson interval)", "", head]
    for o in cfg.objects:
        cells = [
            f"{r['rate']:.2f} ({r['ci95'][0]:.2f}-{r['ci95'][1]:.2f})"
            for r in (results[o.name][m] for m in METHODS)
        ]
        seen = "" if o.demonstrated else " (not demonstrated)"
        lines.append(f"| {o.name}{seen} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _figure(out: Path, cfg: Config, results: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [o.name for o in cfg.objects]
    fig, ax = plt.subplots(figsize=(8, 4))
    x = np.arange(len(names))
    w = 0.8 / len(METHODS)
    for i, m in enumerate(METHODS):
        r = [results[k][m] for k in names]
        rate = np.array([v["rate"] for v in r])
        err = np.array([[v["rate"] - v["ci95"][0], v["ci95"][1] - v["rate"]] for v in r]).T
        ax.bar(x + (i - (len(METHODS) - 1) / 2) * w, rate, w, yerr=err, capsize=2, label=m)
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("top-1 grasp success")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    return common.save_png(fig, out, "top1_success.png")


def _figure_losses(out: Path, losses: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, v in losses.items():
        w = max(1, len(v) // 50)  # a running mean: minibatch losses are noisy
        ax.plot(np.convolve(v, np.ones(w) / w, mode="valid"), label=name)
    ax.set_xlabel("step")
    ax.set_ylabel("training loss")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return common.save_png(fig, out, "training_loss.png")
