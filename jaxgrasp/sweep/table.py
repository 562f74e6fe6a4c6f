"""A sweep's results: the table (CSV + JSON) and a plot of the metric against each swept key."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from jaxgrasp.sweep.spec import SweepSpec


def best_trial(spec: SweepSpec, records: list[dict]) -> dict | None:
    """The record with the best finite value (``spec.mode``), None if there is none."""
    scored = [r for r in records if r["value"] is not None and math.isfinite(r["value"])]
    if not scored:
        return None
    return (max if spec.mode == "max" else min)(scored, key=lambda r: r["value"])


def csv_text(spec: SweepSpec, records: list[dict]) -> str:
    """One row per trial: its id, each swept key's value, the metric, its unit, wall seconds."""
    keys = [a.key for a in spec.axes]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["trial", *keys, "value", "unit", "wall_seconds"])
    for r in records:
        value = "" if r["value"] is None else repr(r["value"])
        w.writerow([r["trial"], *(r["overrides"][k] for k in keys), value, r["unit"],
                    f"{r['wall_seconds']:.1f}"])  # fmt: skip
    return buf.getvalue()


def plot(spec: SweepSpec, records: list[dict], path: str | Path) -> None:
    """sweep.png: per swept key, every trial's metric at its value (dots) and the mean of the
    trials at each value (line); the best trial starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from jaxgrasp.io import atomic_path

    n = len(spec.axes)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4), sharey=True, squeeze=False)
    best = best_trial(spec, records)
    scored = [r for r in records if r["value"] is not None]
    metric = scored[0]["metric"] if scored else (spec.metric or "metric")
    unit = scored[0]["unit"] if scored else ""
    for ax, axis in zip(axes[0], spec.axes, strict=True):
        if axis.choices is not None:
            pos = {c: i for i, c in enumerate(axis.choices)}
            x = [pos[r["overrides"][axis.key]] for r in scored]
            means = [
                (i, sum(vs) / len(vs))
                for i, c in enumerate(axis.choices)
                if (vs := [r["value"] for r in scored if r["overrides"][axis.key] == c])
            ]
            labels = [c if len(c) <= 24 else c[:9] + "..." + c[-12:] for c in axis.choices]
            ax.set_xticks(range(len(axis.choices)), labels, rotation=20, fontsize=8)
            ax.set_xlim(-0.5, len(axis.choices) - 0.5)
            if means:
                ax.plot(*zip(*means, strict=True), "-", color="0.5", label="mean")
        else:
            x = [float(r["overrides"][axis.key]) for r in scored]
            if axis.log:
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xlim(axis.low, axis.high)
        ax.plot(x, [r["value"] for r in scored], "o", alpha=0.7, label="trial")
        if best is not None:
            bx = best["overrides"][axis.key]
            bx = axis.choices.index(bx) if axis.choices is not None else float(bx)
            ax.plot([bx], [best["value"]], "*", ms=14, color="C3", label="best")
        ax.set_xlabel(axis.key)
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"{spec.mode} is better" + (f" [{unit}]" if unit else ""))
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{spec.reproduction}, {spec.search} sweep of {len(scored)} trials: {metric}",
                 fontsize=9)  # fmt: skip
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def write(spec: SweepSpec, out: Path, records: list[dict], errors: list[dict], backend: str):
    """sweep.csv, sweep.json and sweep.png in ``out`` (atomically); returns the JSON's dict."""
    from jaxgrasp.io import write_json_atomic, write_text_atomic

    best = best_trial(spec, records)
    table = {
        "reproduction": spec.reproduction,
        "search": spec.search,
        "backend": backend,
        "metric": records[0]["metric"] if records else spec.metric,
        "mode": spec.mode,
        "spec": spec.to_dict(),
        "trials": records,
        "best": best,
        "errors": errors,
    }
    write_text_atomic(out / "sweep.csv", csv_text(spec, records))
    write_json_atomic(table, out / "sweep.json")
    plot(spec, records, out / "sweep.png")
    return table
