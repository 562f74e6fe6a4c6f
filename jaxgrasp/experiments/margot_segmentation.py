"""Reproduction of paper C's segmentation (MARGOT, Secs. 3.1.2-3.1.3, Table 3), in simulation,
with networks trained here from scratch (no pretrained weights are reachable offline).

Simulated setting: the PRBT 6's 640 x 480 C270-like camera (DFoV 55 deg) looking down from 25-45
cm on two to four objects (``jaxgrasp.sim.salient_data``); each object wholly in view is the
salient object of a square crop around its box (the region of interest a tracker gives paper
C's segmenter), resized to the network's side. The "generic" set has coloured matte and plain
objects on the wooden table or plain mats (the analogue of DUTS-TR); the "metallic" set has
metallic, brushed and low-contrast grey parts on metallic or grey mats (paper C's own set).

Table 3's two configurations, as analogues: (1) a U2Net trained on the generic set without
augmentation (paper C: the original pretrained U2-Net); (2) that model fine-tuned on the generic
and metallic training sets with paper C's augmentation (``augment.MaskAugment``; paper C:
DUTS-TR and its own metallic set, augmented). Beside them the classical baseline of paper C's
Table 1 (Otsu threshold, opening and closing). Every frame goes through CLAHE first (paper C's
preprocessing), for training and test alike. All three are scored on held-out metallic
frames (other seeds), by IoU = TP / (TP + FP + FN) of the post-processed mask against MuJoCo's
segmentation, in the full 640 x 480 frame; the ROI is the one around the object's true box
moved and resized by up to 10% (a tracker's box is not exact). Timing: one ROI per 640 x 480
frame, crop + network + post-processing, median over the test set on this machine.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.experiments.margot_depth import CameraConfig, TableConfig

PAPER_TABLE3 = {"generic": (0.511, 0.245), "finetuned": (0.814, 0.182)}
PAPER_SEGMENTATION_MS = 80.0  # Table 6, GTX 1650


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    steps: int = 500
    batch_size: int = 8
    learning_rate: float = 2e-3
    checkpoint_every: int = 50


@dataclasses.dataclass(frozen=True)
class FramesConfig:
    """Rendered frames per set (each gives one crop per object wholly in view)."""

    generic_train: int = 400
    metallic_train: int = 300
    metallic_test: int = 120


@dataclasses.dataclass(frozen=True)
class WidthConfig:
    """U2Net's channel widths: mid 16 / out 64 is U2NETP (1.13 M parameters)."""

    mid: int = 8
    out: int = 32


@dataclasses.dataclass(frozen=True)
class PostConfig:
    roi_scale: float = 1.4
    open_px: int = 5
    close_px: int = 5
    blur_sigma_px: float = 1.5


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    robot: str = "prbt6"
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    table: TableConfig = dataclasses.field(default_factory=TableConfig)
    side: int = 96
    width: WidthConfig = dataclasses.field(default_factory=WidthConfig)
    frames: FramesConfig = dataclasses.field(default_factory=FramesConfig)
    generic: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    finetune: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(600, 8, 1e-3))
    post: PostConfig = dataclasses.field(default_factory=PostConfig)
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "margot-segmentation":
            raise ValueError(f"experiment must be 'margot-segmentation', got {self.experiment!r}")
        if self.side < 32 or self.side % 32:
            raise ValueError(f"side must be a positive multiple of 32, got {self.side}")
        for k, v in dataclasses.asdict(self.frames).items():
            if v < 1:
                raise ValueError(f"frames.{k} must be >= 1, got {v}")


def _renderer(cfg: Config, kind: str):
    import jaxgrasp as jg
    from jaxgrasp.sim import salient_data, scene

    chain = jg.robots.load(cfg.robot)
    cam = jg.perception.PinholeCamera.from_dfov(
        cfg.camera.width, cfg.camera.height, cfg.camera.dfov_deg
    )
    T_fc = np.eye(4)
    T_fc[2, 3] = cfg.camera.flange_offset_m
    table = scene.Table(tuple(cfg.table.center), tuple(cfg.table.half_extents), cfg.table.height)
    return salient_data.SalientRenderer(kind, chain, cam, T_fc, table)


# frame seeds of the three sets: disjoint ranges, so that no test frame is a training frame
_SEED_BASE = {"generic_train": 0, "metallic_train": 1_000_000, "metallic_test": 2_000_000}


def render_sets(cfg: Config, cache: Path, progress: bool = True) -> dict:
    """The three SalientSets (rendered, or read back from ``cache``: npz files of an earlier
    run with the same config)."""
    from tqdm.auto import tqdm

    from jaxgrasp.sim.salient_data import SalientSet

    sets = {}
    total = sum(dataclasses.asdict(cfg.frames).values())
    bar = tqdm(total=total, desc="render segmentation sets", disable=not progress)
    for name, n in dataclasses.asdict(cfg.frames).items():
        path = cache / f"{name}.npz"
        stamp = f"{name}:{n}:{cfg.side}:{cfg.seeds[0]}:{cfg.camera}:{cfg.table}"
        if path.exists():
            with np.load(path, allow_pickle=False) as z:
                if str(z["stamp"]) == stamp:
                    sets[name] = SalientSet(*(z[f.name] for f in dataclasses.fields(SalientSet)))
                    bar.update(n)
                    continue
        r = _renderer(cfg, "generic" if name.startswith("generic") else "metallic")
        try:
            base = _SEED_BASE[name] + 10_000 * cfg.seeds[0]
            s = r.render_set(range(base, base + n), cfg.side, progress=bar)
        finally:
            r.close()
        from jaxgrasp.io import atomic_path

        with atomic_path(path, suffix=".npz") as tmp:
            np.savez(tmp, stamp=stamp, **dataclasses.asdict(s))
        sets[name] = s
    bar.close()
    return sets


def preprocessed(s, side: int):
    """The set as paper C's segmenter sees it: every frame through CLAHE (its L channel, the
    preprocessing module), the crops cut again from the CLAHE frames at the same ROIs."""
    import cv2

    import jaxgrasp as jg

    frames = np.stack([jg.perception.clahe(f, color_order="rgb") for f in s.frames])
    images = np.stack(
        [
            cv2.resize(frames[f][y : y + h, x : x + w], (side, side), interpolation=cv2.INTER_AREA)
            for f, (x, y, w, h) in zip(s.frame, s.roi, strict=True)
        ]
    )
    return dataclasses.replace(s, images=images, frames=frames)


def otsu_baseline(rgb: np.ndarray, box, roi_scale: float) -> np.ndarray:
    """Paper C's Table 1 thresholding on the ROI of a preprocessed (CLAHE) frame: Otsu on grey;
    the side of the threshold that touches the ROI's border less is the object; opening and
    closing; the largest region. Returns the (H, W) bool mask in the frame."""
    import cv2

    import jaxgrasp as jg

    H, W = rgb.shape[:2]
    x0, y0, s = jg.perception.square_roi(box, (W, H), scale=roi_scale)
    grey = cv2.cvtColor(np.ascontiguousarray(rgb[y0 : y0 + s, x0 : x0 + s]), cv2.COLOR_RGB2GRAY)
    m = jg.perception.otsu_mask(grey) > 0
    border = np.r_[m[0], m[-1], m[:, 0], m[:, -1]]
    if border.mean() > 0.5:
        m = ~m
    out = np.zeros((H, W), bool)
    if not m.any():
        return out
    m = jg.perception.clean_mask(m.astype(np.uint8) * 255) > 0
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m.astype(np.uint8), connectivity=8)
    if n >= 2:
        out[y0 : y0 + s, x0 : x0 + s] = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return out


def roi_boxes(test, seed: int) -> np.ndarray:
    """(N, 4) the ROI boxes of the test crops: each object's true box, its centre moved by up
    to 10% of its size and its sides scaled by 0.9-1.1 (what a tracker's box might be)."""
    rng = np.random.default_rng([seed, 31_337])
    boxes = []
    for i in range(len(test.images)):
        ys, xs = np.nonzero(test.full_mask(i))
        w, h = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
        cx, cy = xs.min() + w / 2, ys.min() + h / 2
        cx, cy = cx + rng.uniform(-0.1, 0.1) * w, cy + rng.uniform(-0.1, 0.1) * h
        w, h = w * rng.uniform(0.9, 1.1), h * rng.uniform(0.9, 1.1)
        boxes.append((cx - w / 2, cy - h / 2, w, h))
    return np.asarray(boxes)


def _train(
    cfg: Config,
    name: str,
    tc: TrainConfig,
    images,
    masks,
    out: Path,
    *,
    init=None,
    augment=None,
    progress=True,
):
    from jaxgrasp.experiments import salient_segmenter
    from jaxgrasp.learning import salient, u2net

    model = u2net.U2Net(mid=cfg.width.mid, out=cfg.width.out)
    settings = salient.SalientSettings(
        tc.steps, tc.batch_size, tc.learning_rate, tc.checkpoint_every, augment
    )
    trainer = salient.SalientTrainer(model, settings)
    t0 = time.perf_counter()
    variables, losses = trainer.fit(
        cfg.seeds[0],
        images,
        masks,
        init=init,
        checkpoint_dir=out / "checkpoints" / name,
        progress=progress,
        desc=f"train {name}",
    )
    post = salient_segmenter.PostProcess(**dataclasses.asdict(cfg.post))
    seg = salient_segmenter.SalientSegmenter(model, variables, cfg.side, post)
    salient_segmenter.save(out / "segmenters" / name, seg)
    return seg, losses, time.perf_counter() - t0


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from tqdm.auto import tqdm

    import jaxgrasp as jg
    from jaxgrasp.learning.augment import MaskAugment

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    sets = {
        k: preprocessed(v, cfg.side) for k, v in render_sets(cfg, out / "cache", progress).items()
    }
    gen, met, test = sets["generic_train"], sets["metallic_train"], sets["metallic_test"]
    seg_g, loss_g, sec_g = _train(
        cfg, "generic", cfg.generic, gen.images, gen.masks, out, progress=progress
    )
    both_im = np.concatenate([gen.images, met.images])
    both_mk = np.concatenate([gen.masks, met.masks])
    seg_f, loss_f, sec_f = _train(
        cfg,
        "finetuned",
        cfg.finetune,
        both_im,
        both_mk,
        out,
        init=seg_g.variables,
        augment=MaskAugment(),
        progress=progress,
    )
    boxes = roi_boxes(test, cfg.seeds[0])
    ious = {"generic": [], "generic_raw": [], "finetuned": [], "finetuned_raw": [], "otsu": []}
    ms = []
    for seg in (seg_g, seg_f):  # compile before timing
        seg.segment(test.frames[test.frame[0]], tuple(boxes[0]))
    for i in tqdm(range(len(test.images)), desc="score test crops", disable=not progress):
        frame, truth, box = test.frames[test.frame[i]], test.full_mask(i), tuple(boxes[i])
        for key, seg in (("generic", seg_g), ("finetuned", seg_f)):
            t0 = time.perf_counter()
            r = seg.segment(frame, box)
            if key == "finetuned":
                ms.append(1e3 * (time.perf_counter() - t0))
            ious[key].append(jg.perception.mask_iou(r.mask, truth))
            ious[f"{key}_raw"].append(_raw_iou(r, truth))
        ious["otsu"].append(
            jg.perception.mask_iou(otsu_baseline(frame, box, cfg.post.roi_scale), truth)
        )
    ious = {k: np.asarray(v) for k, v in ious.items()}
    rows = _rows(ious, test.material, float(np.median(ms)))
    figures = [
        _figure_iou(out, ious),
        _figure_loss(out, loss_g, loss_f),
        _figure_examples(out, test, boxes, seg_g, seg_f, cfg),
    ]
    n_params = sum(int(np.size(a)) for a in _leaves(seg_f.variables["params"]))
    setting = (
        f"simulated: MuJoCo renders of a {cfg.camera.width}x{cfg.camera.height} camera (DFoV "
        f"{cfg.camera.dfov_deg} deg) on the {cfg.robot} flange looking down from 25-45 cm; "
        f"square ROI crops around each object resized to {cfg.side} px; U2Net (mid "
        f"{cfg.width.mid}, out {cfg.width.out}: {n_params} parameters) trained from scratch "
        f"here: generic {cfg.generic.steps} steps on {len(gen.images)} generic crops, then "
        f"fine-tuned {cfg.finetune.steps} steps on {len(both_im)} generic + metallic crops "
        f"with paper C's augmentation; scored on {len(test.images)} crops of "
        f"{cfg.frames.metallic_test} held-out metallic frames at 640 x 480"
    )
    result = common.results_document(
        "margot-segmentation",
        cfg,
        rows,
        setting=setting,
        extra={
            "iou": {k: v.tolist() for k, v in ious.items()},
            "test_materials": test.material.tolist(),
            "crops": {k: int(len(s.images)) for k, s in sets.items()},
            "parameters": n_params,
            "training_seconds": {"generic": sec_g, "finetuned": sec_f},
            "segmentation_ms": ms,
            "figures": figures,
            "wall_seconds": time.perf_counter() - t_start,
        },
    )
    common.write_results(
        out, result, title="Paper C, Table 3: salient-object segmentation", sections=_table_md(ious)
    )
    return result


def _leaves(tree):
    import jax

    return jax.tree.leaves(tree)


def _raw_iou(r, truth: np.ndarray) -> float:
    """IoU of the network's map thresholded at 0.5 (no post-processing), in the frame."""
    import cv2

    import jaxgrasp as jg

    x0, y0, s = r.roi
    m = np.zeros_like(truth)
    m[y0 : y0 + s, x0 : x0 + s] = cv2.resize(r.probability, (s, s)) > 0.5
    return jg.perception.mask_iou(m, truth)


def _rows(ious: dict, materials: np.ndarray, ms: float) -> list[dict]:
    rows = []
    labels = {
        "generic": "(1) generic renders, no augmentation",
        "finetuned": "(2) fine-tuned on metallic renders, augmented",
        "otsu": "classical: Otsu + opening/closing",
    }
    for key, label in labels.items():
        paper = PAPER_TABLE3.get(key, (None, None))
        rows.append(common.row(f"{label}: IoU mean", "", paper[0], ious[key].mean()))
        rows.append(common.row(f"{label}: IoU sd", "", paper[1], ious[key].std()))
    for key in ("generic", "finetuned"):
        rows.append(
            common.row(
                f"{labels[key]}: IoU mean before post-processing",
                "",
                None,
                ious[f"{key}_raw"].mean(),
            )
        )
    for mat in sorted(set(materials.tolist())):
        sel = materials == mat
        rows.append(
            common.row(
                f"(2) on {mat} parts ({int(sel.sum())} crops): IoU mean",
                "",
                None,
                ious["finetuned"][sel].mean(),
            )
        )
    rows.append(
        common.row(
            "segmentation per 640x480 frame (ROI crop + network + post-processing), median",
            "ms",
            PAPER_SEGMENTATION_MS,
            ms,
        )
    )
    return rows


def _table_md(ious: dict) -> str:
    lines = [
        "",
        "## Table 3, analogue (held-out metallic test crops)",
        "",
        "| configuration | IoU mean | IoU sd | paper mean | paper sd |",
        "|---|---|---|---|---|",
    ]
    for key, label in (
        ("generic", "1: generic, no augmentation"),
        ("finetuned", "2: + metallic, augmented"),
        ("otsu", "classical Otsu"),
    ):
        pm, ps = PAPER_TABLE3.get(key, (None, None))
        paper = f"{pm} | {ps}" if pm is not None else "- | -"
        lines.append(f"| {label} | {ious[key].mean():.3f} | {ious[key].std():.3f} | {paper} |")
    return "\n".join(lines) + "\n"


def _figure_iou(out: Path, ious: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    keys = ["generic", "finetuned", "otsu"]
    ax.boxplot([ious[k] for k in keys], tick_labels=["(1) generic", "(2) fine-tuned", "Otsu"])
    ax.set_ylabel("IoU on held-out metallic crops")
    ax.set_ylim(0, 1)
    ax.grid(True, alpha=0.3)
    return common.save_png(fig, out, "table3_iou.png")


def _figure_loss(out: Path, loss_g: np.ndarray, loss_f: np.ndarray) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    smooth = lambda v: np.convolve(v, np.ones(10) / 10, mode="valid")  # noqa: E731
    ax.plot(smooth(loss_g), label="(1) generic")
    ax.plot(np.arange(len(smooth(loss_f))) + len(loss_g), smooth(loss_f), label="(2) fine-tune")
    ax.set_xlabel("step")
    ax.set_ylabel("deep-supervision loss (10-step mean)")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return common.save_png(fig, out, "training_loss.png")


def _figure_examples(out: Path, test, boxes, seg_g, seg_f, cfg: Config, n: int = 6) -> str:
    """Rows: the ROI, truth, (1), (2), Otsu, for ``n`` test crops."""
    import cv2
    from PIL import Image

    import jaxgrasp as jg

    tiles = []
    for i in np.linspace(0, len(test.images) - 1, n).astype(int):
        frame, box = test.frames[test.frame[i]], tuple(boxes[i])
        x0, y0, s = jg.perception.square_roi(box, frame.shape[1::-1], scale=cfg.post.roi_scale)
        masks = [
            test.full_mask(i),
            seg_g.segment(frame, box).mask,
            seg_f.segment(frame, box).mask,
            otsu_baseline(frame, box, cfg.post.roi_scale),
        ]
        row = [cv2.resize(frame[y0 : y0 + s, x0 : x0 + s], (128, 128))]
        for m in masks:
            crop = (m[y0 : y0 + s, x0 : x0 + s] * 255).astype(np.uint8)
            row.append(np.repeat(cv2.resize(crop, (128, 128))[..., None], 3, -1))
        tiles.append(np.concatenate(row, 1))
    Image.fromarray(np.concatenate(tiles, 0)).save(out / "examples.png")
    return "examples.png"
