"""The learned grasp choosers' shared parts (paper B's GraspNet and the GG-CNN-style network):
the top views they read and their scale, GraspNet's demonstrations as training data, the grasp
each chooser picks on a view, MJX trials in fixed-size chunks, and training with its resume.
Used by ``lfd-graspnet`` (the comparison) and ``lfd-grasp`` (Table 5.4 with GraspNet).

View offsets are whole pixels (columns rightwards, rows downwards); table offsets are metres
(x, y), as ``jaxgrasp.sim.grasp_views`` draws them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxgrasp.experiments.grasp_setup import GripperConfig
from jaxgrasp.learning.graspnet import GraspTrainSettings


@dataclasses.dataclass(frozen=True)
class ViewConfig:
    """The top views and how the learned choosers read them: the view's side [px] and scale
    [m / px], GraspNet's crop and GG-CNN's input [px], GraspNet's candidates (grid x grid
    centres ``candidate_spacing_m`` apart about the perceived position)."""

    side_px: int = 128
    metres_per_px: float = 0.002
    crop_px: int = 64
    ggcnn_px: int = 96
    candidate_grid: int = 3
    candidate_spacing_m: float = 0.008

    def __post_init__(self):
        if self.ggcnn_px > self.side_px or self.ggcnn_px % 12:
            raise ValueError("view.ggcnn_px must be a multiple of 12 no larger than side_px")
        if self.candidate_grid < 1 or not self.metres_per_px > 0:
            raise ValueError("view.candidate_grid must be >= 1 and metres_per_px > 0")

    def reach_px(self, *offsets_m: float) -> int:
        """Half a crop plus the farthest of the candidates and ``offsets_m`` [px]."""
        grid = (self.candidate_grid - 1) / 2 * self.candidate_spacing_m * np.sqrt(2)
        return self.crop_px // 2 + int(np.ceil(max(grid, *offsets_m) / self.metres_per_px)) + 1


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """GraspNet's demonstrations: grasps per demonstrator and object (paper B: 20), crops moved
    off each demonstrated point (Q = 0) and how far [m]."""

    per_demonstrator: int = 20
    negatives: int = 2
    negative_offset_m: list[float] = dataclasses.field(default_factory=lambda: [0.016, 0.03])

    def __post_init__(self):
        if self.per_demonstrator < 1 or self.negatives < 0:
            raise ValueError("demos.per_demonstrator must be >= 1 and negatives >= 0")


@dataclasses.dataclass(frozen=True)
class GraspNetConfig:
    """Paper B's GraspNet as the reproductions train it in their run: from the demonstrations
    (5 demonstrators x ``demos.per_demonstrator`` grasps per object), its views ``view``;
    ``enabled`` off: not used (lfd-grasp: the analytic scorer alone)."""

    enabled: bool = True
    view: ViewConfig = dataclasses.field(default_factory=ViewConfig)
    demos: DemoConfig = dataclasses.field(default_factory=DemoConfig)
    train: GraspTrainSettings = GraspTrainSettings(group="klein")


def to_px(metres, view: ViewConfig) -> np.ndarray:
    """Table offsets [m] (x, y) -> whole-pixel offsets (columns, rows) in a view."""
    m = np.asarray(metres, np.float64)
    return np.stack(
        [np.round(m[..., 0] / view.metres_per_px), np.round(-m[..., 1] / view.metres_per_px)],
        axis=-1,
    ).astype(int)


def to_metres(offsets_px, view: ViewConfig) -> np.ndarray:
    o = np.asarray(offsets_px, np.float64) * view.metres_per_px
    return np.stack([o[..., 0], -o[..., 1]], axis=-1)


def demo_samples(
    names: list[str],
    views,
    rng: np.random.Generator,
    view: ViewConfig,
    demos: DemoConfig,
    half_extent_m: float,
):
    """GraspNet's training set from the demonstrations (see the module docstring) of the
    objects ``names`` (object k of ``views`` is names[k]; None: not demonstrated)."""
    from jaxgrasp.learning.graspnet import GraspSamples
    from jaxgrasp.sim import demo_scripts as D
    from jaxgrasp.sim import grasp_views as V

    by_name = {o.name: o for o in D.PAPER_B_OBJECTS}
    crops, quality, angles = [], [], []
    P = view.crop_px
    for k, name in enumerate(names):
        if name is None:
            continue
        if name not in by_name:
            raise ValueError(f"objects: {name!r} is not one of paper B's {sorted(by_name)}, "
                             "which the demonstrations show")  # fmt: skip
        for person in range(len(D.DEMONSTRATORS)):
            g = D.demonstrated_grasps(
                rng, person, by_name[name], demos.per_demonstrator, half_extent_m=half_extent_m
            )
            im = views.views(k, g.object_pose, g.centre, rng)  # centred on the grasp point
            n, m = len(im), demos.negatives
            r = rng.uniform(*demos.negative_offset_m, (n, m))
            a = rng.uniform(-np.pi, np.pi, (n, m))
            away = to_px(np.stack([r * np.cos(a), r * np.sin(a)], -1), view)
            off = np.concatenate([np.zeros((n, 1, 2), int), away], 1)
            crops.append(V.crops(im, off, P).reshape(-1, P, P, 3))
            q = np.zeros((n, 1 + m), np.float32)
            q[:, 0] = 1.0
            quality.append(q.ravel())
            angles.append(np.repeat(g.closing_yaw, 1 + m))
    a = np.concatenate(angles)[:, None].astype(np.float32)
    q = np.concatenate(quality)
    return GraspSamples(np.concatenate(crops), q, a, (q > 0.5)[:, None])


def opening(gripper: GripperConfig) -> float:
    """The learned choosers' opening [m]: the fingers open fully (the trials add 5 mm a side)."""
    return gripper.max_opening - 0.01


def run_trials(trials, object_pose, grasp, chunk: int) -> np.ndarray:
    """``trials.run`` in fixed-size chunks (one compiled shape; the last one padded)."""
    n = len(grasp)
    out = np.zeros(n, bool)
    for s in range(0, n, chunk):
        p, g = object_pose[s : s + chunk], grasp[s : s + chunk]
        pad = chunk - len(p)
        p = np.concatenate([p, np.repeat(p[-1:], pad, 0)])
        g = np.concatenate([g, np.repeat(g[-1:], pad, 0)])
        out[s : s + chunk] = np.asarray(trials.run(p, g)["success"])[: chunk - pad]
    return out


def candidate_offsets(view: ViewConfig) -> np.ndarray:
    """GraspNet's candidate centres: (grid * grid, 2) whole-pixel offsets in a view."""
    h = (view.candidate_grid - 1) / 2
    g = (np.arange(view.candidate_grid) - h) * view.candidate_spacing_m
    xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    return to_px(xy, view)


def choose_grasps(view: ViewConfig, net, views_im, seen, opening_m: float) -> np.ndarray:
    """A learned chooser's world grasps (n, 4) (x, y [m], gripper yaw [rad], opening [m]) on
    views (n, S, S, 3) centred at the perceived poses ``seen`` (n, 3); ``net`` a
    ``graspnet.SavedNetwork`` (GraspNet: the best of the candidate crops; GG-CNN: the best
    pixel of the central ``view.ggcnn_px``)."""
    from jaxgrasp.learning import graspnet as N
    from jaxgrasp.sim import grasp_views as V

    n = len(seen)
    if isinstance(net.model, N.GraspNet):
        off = candidate_offsets(view)
        crops = V.crops(views_im, np.broadcast_to(off, (n,) + off.shape), view.crop_px)
        choice = N.graspnet_choose(net.model, net.params, crops)
        centre_px = off[np.asarray(choice.index)]
    else:
        lo, G = (view.side_px - view.ggcnn_px) // 2, view.ggcnn_px
        choice = N.ggcnn_choose(net.model, net.params, views_im[:, lo : lo + G, lo : lo + G])
        centre_px = np.asarray(choice.pixel) - (G - 1) / 2
    centre = seen[:, :2] + to_metres(centre_px, view)
    return np.c_[centre, np.asarray(choice.angle) - 0.5 * np.pi, np.full(n, opening_m)]


def train_or_load(name: str, s: GraspTrainSettings, data, out: Path, view: ViewConfig, *,
                  seed: int, progress: bool = True):  # fmt: skip
    """The network ``name`` ("graspnet_..." or "ggcnn_...") trained on ``data`` (GraspSamples
    or GraspMaps) by ``s``, checkpointed in out/checkpoints/name and saved in out/models/name,
    or loaded from there when an earlier run saved it. Returns (SavedNetwork, losses)."""
    from jaxgrasp import io
    from jaxgrasp.learning import graspnet as N

    folder = out / "models" / name
    if (folder / "network.json").exists():  # trained by an earlier (interrupted) run
        return N.load(folder), io.load_npz(folder / "losses.npz")["losses"]
    ckpt = out / "checkpoints" / name
    if name.startswith("ggcnn"):
        model, side, train = N.GGCNN(), view.ggcnn_px, N.train_ggcnn
    else:
        model, side, train = N.GraspNet(), view.crop_px, N.train_graspnet
    params, losses = train(model, s, data, seed=seed, checkpoint_dir=ckpt, progress=progress)
    meta = {"trained_on": name.split("_", 1)[1], "metres_per_px": view.metres_per_px}
    N.save(folder, model, params, side_px=side, meta=meta)
    io.save_npz_atomic(folder / "losses.npz", losses=losses)
    return N.load(folder), losses


def demo_graspnet(g: GraspNetConfig, objects, names, half_extent_m: float, out: Path, *,
                  seed: int, progress: bool = True):  # fmt: skip
    """(GraspNet trained on the demonstrations of ``objects`` (TrialObjects named ``names``,
    paper B's), the ``GraspViews`` of those objects). Saved in out/models/graspnet_demos: a run
    started again loads it."""
    from jaxgrasp.sim import grasp_views as V

    views = V.GraspViews(objects, side_px=g.view.side_px, metres_per_px=g.view.metres_per_px)
    rng = np.random.default_rng([seed, 104_723])
    data = demo_samples(list(names), views, rng, g.view, g.demos, half_extent_m)
    saved, _ = train_or_load("graspnet_demos", g.train, data, out, g.view, seed=seed,
                             progress=progress)  # fmt: skip
    return saved, views
