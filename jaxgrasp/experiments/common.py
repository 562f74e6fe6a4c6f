"""What every reproduction writes: results.json (rows of metric / unit / paper / ours, the resolved
config, seeds, versions, device, the simulated setting), report.md and PNG figures."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import jax
import numpy as np

from jaxgrasp.io import atomic_path, write_text_atomic


def row(metric: str, unit: str, paper: float | None, ours: float) -> dict:
    if not np.isfinite(ours):
        raise FloatingPointError(f"measured value of {metric!r} is not finite: {ours}")
    return {"metric": metric, "unit": unit, "paper": paper, "ours": float(ours)}


def plain(x):
    """``x`` with NumPy arrays and scalars turned into lists and Python numbers (JSON-able)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.floating | np.integer):
        return x.item()
    return x


def results_document(name: str, cfg, rows: list[dict], *, setting: str, extra: dict) -> dict:
    from jaxgrasp.io import versions

    d = jax.devices()[0]
    return plain(
        {
            "reproduction": name,
            "setting": setting,
            "rows": rows,
            "config": dataclasses.asdict(cfg),
            "seeds": list(getattr(cfg, "seeds", [])),
            "versions": versions(),
            "device": f"{d.platform}: {getattr(d, 'device_kind', '')}",
            **extra,
        }
    )


def write_results(out: Path, result: dict, *, title: str, sections: str = "") -> None:
    """results.json and report.md, each written atomically; ``sections``: more Markdown for the
    report (tables), after the rows and figures."""
    write_text_atomic(out / "results.json", json.dumps(result, indent=2))
    lines = [
        f"# {title}",
        "",
        f"Setting: {result['setting']}.",
        "",
        f"Device: {result['device']}; seeds {result['seeds']}.",
        "",
        "| metric | unit | paper | ours |",
        "|---|---|---:|---:|",
    ]
    for r in result["rows"]:
        paper = "" if r["paper"] is None else f"{r['paper']:g}"
        lines.append(f"| {r['metric']} | {r['unit']} | {paper} | {r['ours']:.4g} |")
    for fig in result.get("figures", []):
        lines += ["", f"![{fig}]({fig})"]
    body = "\n".join(lines) + "\n" + sections
    write_text_atomic(out / "report.md", body + _scene_section(result))


_SCENE = "\n## The scene\n"


def _scene_section(result: dict) -> str:
    names = result.get("media", [])
    return _SCENE + "\n" + "\n\n".join(f"![{n}]({n})" for n in names) + "\n" if names else ""


def scene_media(make, cfg, out: Path) -> list[str]:
    """The pictures of a run's scene (``make(cfg, out)``: a reproduction's ``media``). They are
    not results: where they cannot be made (no offscreen OpenGL, say) the run says so and goes
    on without them."""
    try:
        return list(make(cfg, out))
    except Exception as err:  # noqa: BLE001 (pictures only; the run's numbers stand)
        print(f"warning: no pictures of the scene: {type(err).__name__}: {err}", file=sys.stderr)
        return []


def add_media(out: Path, names: list[str]) -> None:
    """Name pictures made after a run in its results.json (``media``) and report.md (a section
    "The scene", replaced if there is one). A folder without those files is left as it is."""
    res, rep = out / "results.json", out / "report.md"
    if res.exists():
        result = json.loads(res.read_text())
        result["media"] = list(names)
        write_text_atomic(res, json.dumps(result, indent=2))
    if rep.exists():
        body = rep.read_text().split(_SCENE)[0].rstrip("\n") + "\n"
        write_text_atomic(rep, body + _scene_section({"media": list(names)}))


def plot_curves(out: Path, curves: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """Fig. 10 style: training loss and test position error per epoch, one line per model
    (mean over seeds, band = min..max). Returns the PNG file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for key, ylabel, fname in (
        ("train_loss", "training loss (eq. 5)", "fig10_loss.png"),
        ("test_pos_mm", "test position error [mm]", "test_position_error.png"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4))
        for model, c in curves.items():
            y = c[key]
            epochs = np.arange(1, y.shape[1] + 1)
            ax.plot(epochs, y.mean(0), label=model)
            ax.fill_between(epochs, y.min(0), y.max(0), alpha=0.2)
        ax.set_xlabel("epoch")
        ax.set_ylabel(ylabel)
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend()
        names.append(save_png(fig, out, fname))
    return names


def save_png(fig, out: Path, name: str) -> str:
    """Write a matplotlib figure as out/name atomically (tight layout, 120 dpi), close it, and
    return the name (for the document's ``figures``)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(out / name) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return name
