"""Reproduction of the papers' learned detectors in simulation: paper A's Table 4 (YOLOv3 on
SqueezeNet features, SGDM / Adam / RMSProp, parallel detectors), paper B's YOLOv2-style grid and
paper D's SSD, each trained from scratch on rendered scenes and scored with COCO metrics.

Simulated setting: MuJoCo renders of the paper's scene (``jaxgrasp.sim.detection_data``) with
every object's colour drawn independently of its class, so that the class must come from the
shape; lighting, background, camera pose, noise and blur randomised. Three rendered sets: train,
an in-distribution test set and a shifted test set (colours, lighting and backgrounds outside
the training ranges). No pretrained weights are reachable offline: every model starts from
random weights. Metrics: COCO mAP and mAP@0.5 (pycocotools) and paper A's Table 4 columns at
its confidence threshold 0.85 (``coco.table4_columns``).

Paper A's parallel detectors: one single-class detector per class, trained on the training
images that show its class; the time compared is that of finding one selected target (the
detector of that class) against the one ten-class detector.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common

PAPER_TABLE4_MEAN = {"conf": 0.89, "acc": 0.96, "prec": 0.98, "rec": 0.98, "ap": 0.92}  # SGDM
PAPER_A_PARALLEL_SPEEDUP = 1.34
PAPER_A_DETECTION_S = 0.16


@dataclasses.dataclass(frozen=True)
class DataConfig:
    scene: str = "tray"  # the rendered scene (detection_data.SCENES)
    train_images: int = 800
    test_images: int = 200
    shifted_images: int = 200
    seed: int = 0  # train; test seed + 1, shifted seed + 2
    max_boxes: int = 16
    workers: int = 2  # rendering processes (the data do not depend on it)


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    kind: str = "yolo"  # yolo | ssd
    backbone: str = "squeezenet"  # yolo only: squeezenet | mobilenet
    width: int = 16
    image_side: int = 227
    head_strides: list[int] = dataclasses.field(default_factory=lambda: [16, 8])  # yolo
    anchors_per_cell: int = 3  # yolo (paper B: 1); ssd: boxes per cell (paper D: 4)
    class_balanced: bool = True  # yolo: eq. 16's weights (paper A); false: plain cross entropy
    match_ratio: float | None = None  # yolo: None, one slot per object; r: YOLOv5's anchor rule
    aspect_ratios: list[float] = dataclasses.field(default_factory=lambda: [1.0, 2.0, 0.5])  # ssd

    def __post_init__(self):
        if self.kind not in ("yolo", "ssd"):
            raise ValueError(f"model.kind must be 'yolo' or 'ssd', got {self.kind!r}")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    epochs: int = 30
    batch_size: int = 16
    learning_rate: float = 1e-3
    optimisers: list[str] = dataclasses.field(default_factory=lambda: ["sgdm", "adam", "rmsprop"])
    checkpoint_every: int = 5
    schedule: str = "constant"  # or "cosine" (detector_train.DetectorSettings)
    flip_vertical: bool = False
    colour_jitter: bool = False  # photometric augmentation (learning.augment.ColourJitter)
    invert_probability: float = 0.0  # with colour_jitter: images inverted this often
    ground_relight: float = 0.0  # probability of learning.augment.GroundRelight per image


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    paper: str = "a"  # which paper's table the rows quote
    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    parallel: bool = False  # paper A's one-detector-per-class variant (first optimiser)
    confidence: float = 0.85  # paper A's Table 4 threshold
    timing_images: int = 20
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "detection":
            raise ValueError(f"experiment must be 'detection', got {self.experiment!r}")
        if self.paper not in ("a", "b", "d"):
            raise ValueError(f"paper must be 'a', 'b' or 'd', got {self.paper!r}")
        if not self.train.optimisers:
            raise ValueError("train.optimisers must name at least one optimiser")
        if not 0.0 <= self.train.ground_relight <= 1.0:
            raise ValueError(f"train.ground_relight must be in [0, 1], got "
                             f"{self.train.ground_relight}")  # fmt: skip


def _register_scenes() -> None:
    """Importing these modules adds their scenes to ``detection_data.SCENES``."""
    from jaxgrasp.experiments import assembly_data, eye_in_hand_data  # noqa: F401


def _render(cfg: Config, out: Path, progress: bool) -> dict[str, Path]:
    """The three datasets under out/data (kept: a rerun reuses complete ones)."""
    _register_scenes()
    from jaxgrasp.perception import coco
    from jaxgrasp.sim import detection_data as dd

    d, paths = cfg.data, {}
    sets = {"train": (d.train_images, d.seed, dd.TRAINING),
            "test": (d.test_images, d.seed + 1, dd.TRAINING),
            "shifted": (d.shifted_images, d.seed + 2, dd.SHIFTED)}  # fmt: skip
    for name, (n, seed, r) in sets.items():
        path = out / "data" / name / "annotations.json"
        if path.exists() and len(coco.load_dataset(path)["images"]) == n:
            paths[name] = path
            continue
        paths[name] = dd.write_dataset(path.parent, n, seed=seed, randomisation=r,
                                       scene=d.scene, progress=progress,
                                       workers=d.workers)  # fmt: skip
    return paths


def build_spec(m: ModelConfig, num_classes: int, train):
    """The detector spec of ``m`` for ``num_classes``; YOLO anchors and eq. 16's weights come
    from the training arrays ``train`` (``detector_train.Dataset``)."""
    from jaxgrasp.learning import ssd, yolo

    if m.kind == "ssd":
        return ssd.SSDSpec(ssd.SSD(num_classes, m.width, m.anchors_per_cell), m.image_side,
                           aspect_ratios=tuple(m.aspect_ratios))  # fmt: skip
    model = yolo.YOLO(num_classes, m.anchors_per_cell, tuple(m.head_strides), m.backbone,
                      m.width)  # fmt: skip
    v = train.valid.astype(bool)
    wh = (train.boxes[..., 2:] - train.boxes[..., :2])[v]
    anchors = yolo.anchor_shapes(wh, len(m.head_strides), m.anchors_per_cell)
    lam = yolo.class_weights(train.labels, v, num_classes) if m.class_balanced else None
    return yolo.YOLOSpec(model, m.image_side, anchors, class_weights=lam,
                         match_ratio=m.match_ratio)  # fmt: skip


def coco_detections(detector, dataset: dict, folder: Path, class_ids: list[int],
                    batch: int = 16) -> list[dict]:  # fmt: skip
    """COCO result dicts of ``detector`` on every image of ``dataset``."""
    import cv2

    out = []
    images = dataset["images"]
    for start in range(0, len(images), batch):
        chunk = images[start : start + batch]
        rgb = np.stack([cv2.cvtColor(cv2.imread(str(folder / im["file_name"])), cv2.COLOR_BGR2RGB)
                        for im in chunk])  # fmt: skip
        for im, dets in zip(chunk, detector.detect_batch(rgb), strict=True):
            for d in dets:
                cid = class_ids[detector.class_names.index(d.label)]
                out.append(dict(image_id=im["id"], category_id=cid, bbox=list(d.bbox),
                                score=d.confidence))  # fmt: skip
    return out


def _time_detection(detector, folder: Path, dataset: dict, n: int) -> float:
    """Median wall time [s] of ``detect`` on one camera image (after a warm-up call)."""
    import cv2

    ims = dataset["images"][: max(1, n)]
    rgbs = [cv2.cvtColor(cv2.imread(str(folder / im["file_name"])), cv2.COLOR_BGR2RGB)
            for im in ims]  # fmt: skip
    detector.detect(rgbs[0])
    times = []
    for rgb in rgbs:
        t = time.perf_counter()
        detector.detect(rgb)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _train(cfg, spec, data, optimiser, seed, ckpt: Path, progress: bool):
    from jaxgrasp.io import write_json_atomic
    from jaxgrasp.learning import augment, checkpoint
    from jaxgrasp.learning import detector_train as dt

    t = cfg.train
    jitter = (
        augment.ColourJitter(invert_probability=t.invert_probability) if t.colour_jitter else None
    )
    relight = augment.GroundRelight(t.ground_relight) if t.ground_relight > 0 else None
    settings = dt.DetectorSettings(epochs=t.epochs, batch_size=t.batch_size,
                                   learning_rate=t.learning_rate, optimiser=optimiser,
                                   checkpoint_every=t.checkpoint_every, schedule=t.schedule,
                                   flip_vertical=t.flip_vertical, colour_jitter=jitter,
                                   ground_relight=relight)  # fmt: skip
    # the training time of the epochs behind each checkpoint, so that a resumed run reports
    # the whole run's time, not the part after the resume
    clock = ckpt / "train_seconds.json"
    done = json.loads(clock.read_text()) if clock.is_file() else {}
    start = time.perf_counter()
    before = 0.0

    def tick(epoch: int) -> None:
        if (ckpt / str(epoch)).is_dir():  # a checkpoint of this epoch was written
            done[str(epoch)] = before + time.perf_counter() - start
            write_json_atomic(done, clock)

    trainer = dt.DetectorTrainer(spec, settings)
    folder = checkpoint.Checkpoints(ckpt)
    resumed = folder.latest_step()
    folder.close()
    before = float(done.get(str(resumed), 0.0)) if resumed is not None else 0.0
    variables, losses = trainer.fit(seed, data, checkpoint_dir=ckpt, progress=progress,
                                    on_epoch_end=tick)  # fmt: skip
    if resumed == settings.epochs:  # a finished run, only read back
        return variables, losses, before
    return variables, losses, before + time.perf_counter() - start


def _evaluate(cfg, sets: dict, detections_of) -> dict:
    """COCO scores and Table 4 columns on the test and shifted sets; ``detections_of(dataset,
    folder)`` gives the COCO result dicts of one set."""
    from jaxgrasp.perception import coco

    scores = {}
    for name in ("test", "shifted"):
        path = sets[name]
        dataset = coco.load_dataset(path)
        s = coco.evaluate(dataset, detections_of(dataset, path.parent), confidence=cfg.confidence)
        scores[name] = {"map": s.map, "map50": s.map50, "per_class": s.per_class}
    return scores


def _draw(rgb: np.ndarray, boxes_labels, colour=(255, 255, 255)) -> np.ndarray:
    import cv2

    im = np.ascontiguousarray(rgb).copy()
    for (x, y, w, h), label in boxes_labels:
        cv2.rectangle(im, (x, y), (x + w, y + h), colour, 2)
        cv2.putText(im, label, (x, max(12, y - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1)
    return im


def media(cfg: Config, out: str | Path) -> list[str]:
    """Three training renders and two shifted ones of the scene with their annotated boxes."""
    from jaxgrasp.sim import detection_data as dd
    from jaxgrasp.sim import media as media_lib

    _register_scenes()

    renderer = dd.SCENES[cfg.data.scene]()
    rng = np.random.default_rng(cfg.data.seed + 100)
    try:
        views = [_draw(rgb, [(a["bbox"], a["category"]) for a in anns])
                 for rgb, anns in (renderer.sample(rng, r)
                                   for r in (dd.TRAINING,) * 3 + (dd.SHIFTED,) * 2)]  # fmt: skip
    finally:
        renderer.close()
    return [media_lib.save_png(Path(out) / "samples.png", media_lib.side_by_side(*views))]


def _detections_figure(out: Path, detector, path: Path, n: int = 3) -> str:
    """The detector's confident detections on the first n test images."""
    import cv2

    from jaxgrasp.perception import coco
    from jaxgrasp.sim import media as media_lib

    ims = coco.load_dataset(path)["images"][:n]
    rgbs = [cv2.cvtColor(cv2.imread(str(path.parent / im["file_name"])), cv2.COLOR_BGR2RGB)
            for im in ims]  # fmt: skip
    found = detector.detect_batch(np.stack(rgbs))
    views = [_draw(rgb, [(d.bbox, f"{d.label} {d.confidence:.2f}") for d in dets], (255, 255, 0))
             for rgb, dets in zip(rgbs, found, strict=True)]  # fmt: skip
    return media_lib.save_png(out / "detections.png", media_lib.side_by_side(*views))


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    from jaxgrasp.experiments import learned_detector as ld
    from jaxgrasp.perception import coco

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sets = _render(cfg, out, progress)
    render_s = time.perf_counter() - t0
    m = cfg.model
    train, names = ld.load_training_arrays(sets["train"], m.image_side, cfg.data.max_boxes,
                                           foreground=cfg.train.ground_relight > 0)  # fmt: skip
    cats = sorted(coco.load_dataset(sets["train"])["categories"], key=lambda c: c["id"])
    class_ids = [c["id"] for c in cats]
    test_set = coco.load_dataset(sets["test"])
    seed = cfg.seeds[0]
    models, curves = {}, {}
    for optimiser in cfg.train.optimisers:
        spec = build_spec(m, len(names), train)
        variables, losses, train_s = _train(cfg, spec, train, optimiser, seed,
                                            out / "checkpoints" / optimiser, progress)  # fmt: skip
        # the trained network, for the cells' `detector: learned` (``learned_detector.load``)
        ld.save(out / "detectors" / optimiser, spec, variables, names)
        detector = ld.LearnedDetector(spec, variables, names, score_threshold=0.01, max_out=100)
        scores = _evaluate(
            cfg, sets, lambda d, f, det=detector: coco_detections(det, d, f, class_ids)
        )
        timing = ld.LearnedDetector(spec, variables, names, score_threshold=cfg.confidence)
        det_s = _time_detection(timing, sets["test"].parent, test_set, cfg.timing_images)
        models[optimiser] = {"train_s": train_s, "detect_s": det_s, **scores}
        curves[optimiser] = losses
        if optimiser == cfg.train.optimisers[0]:
            shown = _detections_figure(out, timing, sets["test"])
    parallel = None
    if cfg.parallel:
        parallel = _parallel(cfg, train, names, class_ids, sets, out, progress)
    rows = _rows(cfg, models, parallel)
    figures = [*_figures(out, cfg, curves, models, names), shown]
    scene = common.scene_media(media, cfg, out)
    # the paper's detection scene, or (eye-in-hand) the scene of its Table 5 localisation
    name, title = _NAMES.get(cfg.data.scene, (f"detection-{cfg.paper}", _TITLES[cfg.paper]))
    result = common.results_document(
        name, cfg, rows,
        setting=(f"simulated: MuJoCo renders of the {cfg.data.scene} scene, object colours drawn "
                 "independently of the class, randomised lighting / background / camera / "
                 f"noise; {cfg.data.train_images} training images, {cfg.data.test_images} test "
                 f"and {cfg.data.shifted_images} shifted test images; models trained from "
                 f"scratch at {m.image_side} px"),
        extra={"models": models, "parallel": parallel, "classes": names,
               "render_s": render_s, "figures": figures, "media": scene},
    )  # fmt: skip
    common.write_results(out, result, title=title, sections=_tables(cfg, models))
    return result


_TITLES = {
    "a": "Paper A, Table 4: YOLOv3-style detector on SqueezeNet features (simulated)",
    "b": "Paper B: YOLOv2-style grid detector (simulated)",
    "d": "Paper D: SSD on a depthwise-separable backbone (simulated)",
}
_NAMES = {  # scenes whose reproduction is not their paper's detection table
    "eye-in-hand": ("detection-eye-in-hand", "Paper A, Table 5's scene: a grid detector for the "
                    "eye-in-hand localisation targets (simulated)"),
    "assembly-d": ("detection-assembly", "Paper D's cell: SSD on the assembly cell's own camera "
                   "(simulated)"),
    "assembly-d-distractors": ("detection-assembly", "Paper D's cell: SSD on the assembly "
                               "cell's own camera, distractors unlabelled (simulated)"),
}  # fmt: skip


def _parallel(cfg, train, names, class_ids, sets, out: Path, progress: bool) -> dict:
    """One single-class detector per class (paper A's parallel detectors)."""
    from jaxgrasp.experiments import learned_detector as ld
    from jaxgrasp.learning import detector_train as dt
    from jaxgrasp.perception import coco

    optimiser, seed = cfg.train.optimisers[0], cfg.seeds[0]
    detectors, train_s = [], 0.0
    for k, name in enumerate(names):
        has = np.any(train.valid & (train.labels == k), 1)
        mine = train.valid & (train.labels == k)
        fg = None if train.foreground is None else train.foreground[has]
        data = dt.Dataset(train.images[has], train.boxes[has], np.zeros_like(train.labels[has]),
                          mine[has], fg)  # fmt: skip
        spec = build_spec(cfg.model, 1, data)
        variables, _, s = _train(cfg, spec, data, optimiser, seed,
                                 out / "checkpoints" / f"parallel_{name}", progress)  # fmt: skip
        train_s += s
        detectors.append((spec, variables, name))
    singles = [ld.LearnedDetector(spec, variables, [name], score_threshold=0.01, max_out=100)
               for spec, variables, name in detectors]  # fmt: skip

    def detections_of(dataset, folder):
        return [d for k, one in enumerate(singles)
                for d in coco_detections(one, dataset, folder, [class_ids[k]])]  # fmt: skip

    scores = _evaluate(cfg, sets, detections_of)
    test_set = coco.load_dataset(sets["test"])
    spec, variables, name = detectors[0]
    timing = ld.LearnedDetector(spec, variables, [name], score_threshold=cfg.confidence)
    det_s = _time_detection(timing, sets["test"].parent, test_set, cfg.timing_images)
    return {"optimiser": optimiser, "train_s": train_s, "detect_one_target_s": det_s, **scores}


def _mean(per_class: dict, key: str) -> float:
    vals = [c[key] for c in per_class.values() if np.isfinite(c[key])]
    return float(np.mean(vals)) if vals else float("nan")


def _rows(cfg: Config, models: dict, parallel: dict | None) -> list[dict]:
    rows = []
    first = cfg.train.optimisers[0]
    for opt, r in models.items():
        pc = r["test"]["per_class"]
        paper = PAPER_TABLE4_MEAN if (cfg.paper == "a" and opt == "sgdm") else {}
        rows.append(common.row(f"{opt}: mAP@0.5, test", "", paper.get("ap"), r["test"]["map50"]))
        rows.append(common.row(f"{opt}: mAP@0.5, shifted test", "", None, r["shifted"]["map50"]))
        rows.append(common.row(f"{opt}: mAP@0.5:0.95, test", "", None, r["test"]["map"]))
        for key in ("conf", "acc", "prec", "rec", "f1"):
            v = _mean(pc, key)
            if np.isfinite(v):
                rows.append(common.row(f"{opt}: mean {key} at {cfg.confidence:g}", "",
                                       paper.get(key), v))  # fmt: skip
        rows.append(common.row(f"{opt}: training time", "s", None, r["train_s"]))
        if opt == first:
            paper_s = PAPER_A_DETECTION_S if cfg.paper == "a" else None
            rows.append(common.row("detection time per image", "s", paper_s, r["detect_s"]))
    if parallel is not None:
        rows.append(common.row("parallel detectors: mAP@0.5, test", "", None,
                               parallel["test"]["map50"]))  # fmt: skip
        speedup = models[first]["detect_s"] / parallel["detect_one_target_s"]
        rows.append(common.row("parallel: speed-up finding one target", "x",
                               PAPER_A_PARALLEL_SPEEDUP, speedup))  # fmt: skip
    return rows


def _tables(cfg: Config, models: dict) -> str:
    """Paper A's Table 4 per optimiser (test set) and per-class AP@0.5 on both sets."""
    lines = []
    for opt, r in models.items():
        lines += ["", f"## Table 4, {opt} (test set, confidence {cfg.confidence:g})", "",
                  "| class | Conf | Acc | Prec | Rec | F1 | AP@0.5 | AP@0.5 shifted |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
        pc, ps = r["test"]["per_class"], r["shifted"]["per_class"]
        for name, c in pc.items():
            cols = [c[k] for k in ("conf", "acc", "prec", "rec", "f1", "ap50")]
            cols.append(ps[name]["ap50"])
            lines.append(f"| {name} | " + " | ".join(f"{v:.2f}" for v in cols) + " |")
        mean = [_mean(pc, k) for k in ("conf", "acc", "prec", "rec", "f1", "ap50")]
        mean.append(_mean(ps, "ap50"))
        lines.append("| mean | " + " | ".join(f"{v:.2f}" for v in mean) + " |")
    return "\n".join(lines) + "\n"


def _figures(out: Path, cfg: Config, curves: dict, models: dict, names: list[str]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for opt, losses in curves.items():
        ax.plot(np.arange(1, len(losses) + 1), losses, label=opt)
    ax.set_xlabel("epoch")
    ax.set_ylabel("training loss")
    ax.set_yscale("log")
    ax.set_title("Training loss per optimiser (cf. paper A Fig. 10)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    figs.append(common.save_png(fig, out, "training_loss.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(names))
    width = 0.8 / (2 * len(models))
    for j, (opt, r) in enumerate(models.items()):
        for i, (set_name, hatch) in enumerate((("test", ""), ("shifted", "//"))):
            ap = [r[set_name]["per_class"][n]["ap50"] for n in names]
            ax.bar(x + (2 * j + i) * width, ap, width, hatch=hatch, label=f"{opt}, {set_name}")
    ax.set_xticks(x + 0.4 - width / 2, names, rotation=45, ha="right")
    ax.set_ylabel("AP@0.5")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, ncol=2)
    figs.append(common.save_png(fig, out, "ap_per_class.png"))
    return figs
