"""The assembly-handover reproduction's report: rows, tables, figures and the video of one
request, from the per-request records of ``assembly_handover.record`` (metres, radians)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common

VARIANT_TITLES = {"mlp": "MLP alone", "refined": "MLP + refinement"}
PAPER_POS = {"mlp": 15.0, "refined": None}  # paper D, Sec. 4.2: the MLP on the real e.DO [mm]
PAPER_ROT = {"mlp": 1.5, "refined": None}  # [deg]


def _rate(flags) -> tuple[float, int, int]:
    flags = [bool(f) for f in flags]
    return (float(np.mean(flags)) if flags else float("nan")), int(sum(flags)), len(flags)


def _values(recs: list, variant: str, key: str) -> np.ndarray:
    v = np.array([r[variant][key] for r in recs if r[variant]["found"]], np.float64)
    return v[np.isfinite(v)]


def descent_accuracy(recs: list, bins_m) -> list[dict]:
    """Detection during the descent (the frames of both variants' records; the reproduction
    detects in the refined execution's descent only) per TCP-height bin [m]: the
    fraction of frames in which the requested part was found, and with every chosen box on it."""
    frames = np.array([f for r in recs for v in ("mlp", "refined") for f in r[v]["descent"]],
                      np.float64).reshape(-1, 3)  # fmt: skip
    out = []
    for lo, hi in zip(bins_m[:-1], bins_m[1:], strict=True):
        sel = (frames[:, 0] >= lo) & (frames[:, 0] < hi)
        n = int(sel.sum())
        out.append({"lo_m": float(lo), "hi_m": float(hi), "frames": n,
                    "found": float(frames[sel, 1].mean()) if n else float("nan"),
                    "right_part": float(frames[sel, 2].mean()) if n else float("nan")})  # fmt: skip
    return out


def summarise(cfg, recs: list) -> dict:
    """Rates with Wilson 95% intervals, error statistics and per-part counts."""
    from jaxgrasp.sim.assembly_cell import PART_NAMES
    from jaxgrasp.stats import wilson_interval

    def rate(flags):
        p, k, n = _rate(flags)
        lo, hi = wilson_interval(k, n) if n else (float("nan"), float("nan"))
        return {"rate": p, "k": k, "n": n, "ci95": [lo, hi]}

    s: dict = {"requests": len(recs)}
    first = [r["mlp"] for r in recs]  # the standby detection is the same in both variants
    s["right_part"] = rate(r["right_part"] for r in first)
    s["not_found"] = rate(not r["found"] for r in first)
    s["distractor_taken"] = int(sum(r[v]["distractor_taken"] for r in recs for v in VARIANT_TITLES))
    for v in ("mlp", "refined"):
        s[v] = {
            "grasp": rate(r[v]["lifted"] for r in recs),
            "handover": rate(r[v]["handed_over"] for r in recs),
            "handover_of_executed": rate(r[v]["handed_over"] for r in recs if r[v]["executed"]),
        }
        for key in ("tcp_pos_err_m", "tcp_true_err_m", "grasp_error_m", "tcp_rot_err_rad"):
            x = _values(recs, v, key)
            s[v][key] = ({"mean": float(x.mean()), "median": float(np.median(x)),
                          "p95": float(np.percentile(x, 95)), "max": float(x.max()), "n": len(x)}
                         if len(x) else None)  # fmt: skip
    s["per_part"] = {
        p: {"requests": sum(r["part"] == p for r in recs),
            "right_part": sum(r["mlp"]["right_part"] for r in recs if r["part"] == p),
            **{f"{v}_{k}": sum(r[v][k] for r in recs if r["part"] == p)
               for v in ("mlp", "refined") for k in ("lifted", "handed_over")}}
        for p in PART_NAMES
    }  # fmt: skip
    s["descent"] = descent_accuracy(recs, cfg.height_bins_m)
    return s


def rows(cfg, recs: list) -> tuple[list[dict], dict]:
    s = summarise(cfg, recs)
    out = [common.row("requests", "", None, s["requests"]),
           common.row("standby detection: the requested part's boxes, all on it", "rate", None,
                      s["right_part"]["rate"]),
           common.row("standby detection: requested part not found", "rate", None,
                      s["not_found"]["rate"]),
           common.row("distractors taken (both variants; target 0)", "count", 0,
                      s["distractor_taken"])]  # fmt: skip
    for v, title in VARIANT_TITLES.items():
        e = s[v]
        out.append(common.row(f"{title}: grasp success (lifted)", "rate", None, e["grasp"]["rate"]))
        out.append(common.row(f"{title}: handover success", "rate", None, e["handover"]["rate"]))
        for key, label, unit, scale, paper in (
            ("tcp_pos_err_m", "TCP position error at the grasp (IK), mean", "mm", 1e3,
             PAPER_POS[v]),
            ("tcp_rot_err_rad", "TCP orientation error at the grasp (IK), mean", "deg",
             np.degrees(1.0), PAPER_ROT[v]),
            ("tcp_true_err_m", "TCP from the part's true grasp, mean", "mm", 1e3, None),
        ):  # fmt: skip
            if e[key] is not None:
                out.append(common.row(f"{title}: {label}", unit, paper, scale * e[key]["mean"]))
    g = s["refined"]["grasp_error_m"]
    if g is not None:
        out.append(common.row("grasp planned from the boxes: distance from the true grasp, mean",
                              "mm", None, 1e3 * g["mean"]))  # fmt: skip
    for b in s["descent"]:
        if b["frames"]:
            out.append(common.row(f"descent detection, TCP {100 * b['lo_m']:g}-{100 * b['hi_m']:g} "
                                  "cm above the table: right part", "rate", None,
                                  b["right_part"]))  # fmt: skip
    return out, s


def tables(s: dict) -> str:
    """Markdown: per part, and detection against the TCP's height."""
    lines = ["", "## Per part", "",
             "| part | requests | right part detected | grasped (MLP / refined) | "
             "handed over (MLP / refined) |", "|---|---:|---:|---:|---:|"]  # fmt: skip
    for p, c in s["per_part"].items():
        lines.append(f"| {p} | {c['requests']} | {c['right_part']} | {c['mlp_lifted']} / "
                     f"{c['refined_lifted']} | {c['mlp_handed_over']} / "
                     f"{c['refined_handed_over']} |")  # fmt: skip
    lines += ["", "Handover success with 95% Wilson intervals: "
              + "; ".join(f"{VARIANT_TITLES[v]} {s[v]['handover']['k']}/{s[v]['handover']['n']} "
                          f"[{s[v]['handover']['ci95'][0]:.3f}, {s[v]['handover']['ci95'][1]:.3f}]"
                          for v in VARIANT_TITLES) + ".",
              "", "## Detection during the descent (paper D, Fig. 12)", "",
              "| TCP height above the table [cm] | frames | part found | right part |",
              "|---|---:|---:|---:|"]  # fmt: skip
    for b in s["descent"]:
        f = "" if not b["frames"] else f"{b['found']:.3f} | {b['right_part']:.3f}"
        lines.append(f"| {100 * b['lo_m']:g}-{100 * b['hi_m']:g} | {b['frames']} | {f or ' | '} |")
    return "\n".join(lines) + "\n"


def figures(cfg, out: Path, recs: list) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxgrasp.sim.assembly_cell import PART_NAMES

    s = summarise(cfg, recs)
    names = []
    fig, ax = plt.subplots(figsize=(7, 3.2))
    x = np.arange(len(PART_NAMES) + 1)
    for k, v in enumerate(VARIANT_TITLES):
        rates = [s["per_part"][p][f"{v}_handed_over"] / max(1, s["per_part"][p]["requests"])
                 for p in PART_NAMES] + [s[v]["handover"]["rate"]]  # fmt: skip
        ax.bar(x + (k - 0.5) * 0.38, rates, 0.38, label=VARIANT_TITLES[v])
    ax.set_xticks(x, [*PART_NAMES, "all"])
    ax.set_ylabel("handover success")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="lower right")
    names.append(common.save_png(fig, out, "handover_success.png"))

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    for v, title in VARIANT_TITLES.items():
        for a, key in zip(axes, ("tcp_pos_err_m", "tcp_true_err_m"), strict=True):
            e = 1e3 * _values(recs, v, key)
            if len(e):
                a.hist(np.log10(np.maximum(e, 1e-4)), bins=30, alpha=0.6, label=title)
    axes[0].set_xlabel("log10 TCP error from the planned grasp [mm]")
    axes[1].set_xlabel("log10 TCP error from the true grasp [mm]")
    for a in axes:
        a.set_ylabel("requests")
        a.legend()
    names.append(common.save_png(fig, out, "tcp_error.png"))

    fig, ax = plt.subplots(figsize=(5, 3.2))
    b = s["descent"]
    mid = [50 * (d["lo_m"] + d["hi_m"]) for d in b]
    ax.plot(mid, [d["found"] for d in b], "o-", label="requested part found")
    ax.plot(mid, [d["right_part"] for d in b], "s-", label="and every chosen box on it")
    ax.set_xlabel("TCP height above the table [cm]")
    ax.set_ylabel("fraction of descent frames")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="lower right")
    names.append(common.save_png(fig, out, "detection_vs_height.png"))
    return names


class _Recording:
    """A Detector that keeps every image it is given and what it found."""

    def __init__(self, detector):
        self.detector, self.seen = detector, []

    def detect(self, rgb):
        found = self.detector.detect(rgb)
        self.seen.append((np.asarray(rgb), found))
        return found


def _boxes(rgb: np.ndarray, detections) -> np.ndarray:
    import cv2

    im = np.ascontiguousarray(rgb).copy()
    for d in detections:
        if d.confidence < 0.2:  # what the pipeline's choice can take, not every candidate
            continue
        x, y, w, h = (int(v) for v in d.bbox)
        cv2.rectangle(im, (x, y), (x + w, y + h), (255, 255, 0), 3)
        cv2.putText(im, f"{d.label} {d.confidence:.2f}", (x, max(18, y - 6)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 0), 2)  # fmt: skip
    return im


def video(cfg, out: Path, cell, detector, H, net, recs: list, choice) -> list[str]:
    """The first request the refined variant handed over, again: the cell camera's view every
    1 / video_fps s (handover.gif) and the detector's boxes at standby and in the descent
    (descent.png, paper D's Fig. 11)."""
    from jaxgrasp.experiments import assembly_pipeline as ap
    from jaxgrasp.sim import media as media_lib

    shown = next((r for r in recs if r["refined"]["handed_over"]), None)
    if shown is None:
        return []
    frames, every = [], max(1, round(1.0 / (cfg.video_fps * cell.model.opt.timestep)))
    count = [0]

    def watch(_phase, _t):
        count[0] += 1
        if count[0] % every == 0:
            frames.append(media_lib.side_by_side(cell.render(), height=360))

    seen = _Recording(detector)
    cell.place({k: tuple(v) for k, v in shown["poses"].items()})
    ap.serve_request(cell, seen, H, shown["part"], net, refine_steps=cfg.refine_steps,
                     descent_frames=cfg.descent_frames, choice=choice, watch=watch)  # fmt: skip
    pick = np.unique(np.linspace(0, len(seen.seen) - 1, 4).astype(int))
    views = [_boxes(*seen.seen[k]) for k in pick]
    return [
        media_lib.save_gif(out / "handover.gif", frames, fps=cfg.video_fps, max_frames=80),
        media_lib.save_png(out / "descent.png", media_lib.side_by_side(*views, height=300)),
    ]
