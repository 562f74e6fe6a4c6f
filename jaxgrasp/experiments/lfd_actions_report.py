"""lfd-actions' report: Table 5.5's confusion matrices, the rows of results.json, the Markdown
tables and the PNG figures, from the pooled per-frame predictions of the folds
(``lfd_actions.run``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common

# Table 5.5 (rows: truth idle, MoveJ, MoveL, pick, place; columns: recognised)
PAPER_TABLE55 = np.array(
    [[50, 0, 0, 0, 0], [0, 45, 5, 0, 0], [0, 7, 43, 0, 0], [0, 0, 0, 48, 2], [0, 0, 0, 3, 47]]
)
PAPER_OVERALL = 0.932

METHODS = (
    "cnn",
    "lstm",
    "lstm_vote",
    "lstm_grammar",
    "tcn",
    "tcn_vote",
    "tcn_grammar",
    "video",
    "video_grammar",
    "video_bend",
)
BEST = "video_bend"  # the whole-video labeller, grammar decoding, move kinds from the path
BEST_NAME = "whole-video bidirectional RNN + grammar + path bend"
TRAINED = ("cnn", "lstm", "tcn", "video")  # the networks each fold trains


def confusion_matrix(truth, pred, n: int) -> np.ndarray:
    c = np.zeros((n, n), np.int64)
    np.add.at(c, (truth, pred), 1)
    return c


def segment_confusion(truth, pred, demo_of, n: int) -> np.ndarray:
    """Each true segment (a run of one primitive in one demonstration) against the label most
    of its frames were given."""
    from jaxgrasp.sim.demo_scripts import runs

    c = np.zeros((n, n), np.int64)
    for d in np.unique(demo_of):
        sel = demo_of == d
        t, p = truth[sel], pred[sel]
        for label, a, b in runs(t):
            c[label, np.bincount(p[a:b], minlength=n).argmax()] += 1
    return c


def rows(confusion: dict, segments: np.ndarray, folds: dict, names) -> list[dict]:
    c = confusion["lstm_vote"]
    paper_rate = PAPER_TABLE55.diagonal() / PAPER_TABLE55.sum(1)
    rows = [
        common.row(
            "overall frame accuracy, LSTM + 15-frame vote", "", PAPER_OVERALL, c.trace() / c.sum()
        ),
        common.row(
            f"overall frame accuracy, {BEST_NAME} (target >= 0.97)",
            "",
            PAPER_OVERALL,
            confusion[BEST].trace() / confusion[BEST].sum(),
        ),
    ]
    for i, name in enumerate(names):
        rows.append(
            common.row(
                f"{name}: frames recognised (LSTM + vote)",
                "",
                paper_rate[i],
                c[i, i] / max(1, c[i].sum()),
            )
        )
    j, l_ = names.index("MoveJ"), names.index("MoveL")
    rows.append(
        common.row(
            "MoveJ frames taken for MoveL (LSTM + vote)", "", 5 / 50, c[j, l_] / max(1, c[j].sum())
        )
    )
    rows.append(
        common.row(
            "MoveL frames taken for MoveJ (LSTM + vote)", "", 7 / 50, c[l_, j] / max(1, c[l_].sum())
        )
    )
    labels = {
        "cnn": "frame CNN alone",
        "lstm": "LSTM, no vote",
        "tcn": "temporal conv, no vote",
        "tcn_vote": "temporal conv + vote",
        "lstm_grammar": "LSTM + grammar decoding",
        "tcn_grammar": "temporal conv + grammar decoding",
        "video": "whole-video bidirectional RNN on the tracks",
        "video_grammar": "whole-video bidirectional RNN + grammar decoding",
    }
    best = "bidirectional RNN + grammar + path bend"
    for m, label in labels.items():
        rows.append(
            common.row(
                f"overall frame accuracy, {label}",
                "",
                None,
                confusion[m].trace() / confusion[m].sum(),
            )
        )
    b = confusion[BEST]
    for i, name in enumerate(names):
        rows.append(
            common.row(
                f"{name}: frames recognised ({best})", "", None, b[i, i] / max(1, b[i].sum())
            )
        )
    rows.append(
        common.row(
            f"MoveJ / MoveL frames confused ({best})",
            "",
            None,
            (b[j, l_] + b[l_, j]) / max(1, b[j].sum() + b[l_].sum()),
        )
    )
    rows.append(
        common.row(
            "segments recognised (most frames right), LSTM + vote",
            "",
            None,
            segments.trace() / segments.sum(),
        )
    )
    for k, f in folds.items():
        rows.append(
            common.row(
                f"held-out demonstrator d{k + 1}: frame accuracy, LSTM + vote",
                "",
                None,
                float(np.mean(f["lstm_vote"] == f["truth"])),
            )
        )
    for k, f in folds.items():
        rows.append(
            common.row(
                f"held-out demonstrator d{k + 1}: frame accuracy, {best}",
                "",
                None,
                float(np.mean(f[BEST] == f["truth"])),
            )
        )
    return rows


def tables_md(c: np.ndarray, segments: np.ndarray, best: np.ndarray, names) -> str:
    scaled = c / c.sum(1, keepdims=True) * 50
    lines = [
        "",
        "## Table 5.5, analogue (LSTM + vote; frames scaled to 50 per class, paper's in brackets)",
        "",
        "| truth \\ recognised | " + " | ".join(names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for i, name in enumerate(names):
        cells = [f"{scaled[i, j]:.1f} ({PAPER_TABLE55[i, j]})" for j in range(len(names))]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Raw frame counts:",
        "",
        "| truth \\ recognised | " + " | ".join(names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for i, name in enumerate(names):
        lines.append(f"| {name} | " + " | ".join(str(int(v)) for v in c[i]) + " |")
    lines += [
        "",
        "Segments (each true segment against the label most of its frames got):",
        "",
        "| truth \\ recognised | " + " | ".join(names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for i, name in enumerate(names):
        lines.append(f"| {name} | " + " | ".join(str(int(v)) for v in segments[i]) + " |")
    lines += [
        "",
        "Beyond paper B: whole-video bidirectional RNN on the stickers' tracks, grammar decoding,"
        " each move's"
        " kind from its tracked path's bend (raw frame counts):",
        "",
        "| truth \\ recognised | " + " | ".join(names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for i, name in enumerate(names):
        lines.append(f"| {name} | " + " | ".join(str(int(v)) for v in best[i]) + " |")
    return "\n".join(lines) + "\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_confusion(
    out: Path,
    c: np.ndarray,
    names,
    file: str = "table55_confusion.png",
    title: str = "held-out demonstrators, LSTM + 15-frame vote",
) -> str:
    plt = _plt()
    rate = c / c.sum(1, keepdims=True)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    im = ax.imshow(rate, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(
                j,
                i,
                f"{rate[i, j]:.2f}",
                ha="center",
                va="center",
                color="white" if rate[i, j] > 0.5 else "black",
            )
    ax.set_xticks(range(len(names)), names)
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("recognised")
    ax.set_ylabel("truth")
    ax.set_title(title)
    fig.colorbar(im, ax=ax, fraction=0.046)
    return common.save_png(fig, out, file)


def figure_accuracy(out: Path, confusion: dict, folds: dict, demonstrators) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    methods = list(confusion)
    x = np.arange(len(folds))
    for i, m in enumerate(methods):
        acc = [np.mean(f[m] == f["truth"]) for f in folds.values()]
        width = 0.85 / len(methods)
        ax.bar(x + (i - len(methods) / 2 + 0.5) * width, acc, width, label=m)
    ax.set_xticks(x, [f"held out {demonstrators[k].name}" for k in folds])
    ax.set_ylabel("frame accuracy")
    ax.set_ylim(0, 1)
    ax.axhline(PAPER_OVERALL, color="k", ls="--", lw=1, label="paper B (93.2%)")
    ax.legend(fontsize=7, ncols=3)
    ax.grid(True, axis="y", alpha=0.3)
    return common.save_png(fig, out, "accuracy_by_fold.png")


def figure_timeline(out: Path, fold: dict, names) -> str:
    """Truth and recognised labels over the first held-out demonstrations of a fold."""
    plt = _plt()
    demos = np.unique(fold["demo"])[:3]
    sel = np.isin(fold["demo"], demos)
    fig, ax = plt.subplots(figsize=(9, 3.0))
    rows = {
        "truth": "truth",
        "cnn": "CNN",
        "lstm_vote": "LSTM + vote",
        "lstm_grammar": "LSTM + grammar",
        "tcn_vote": "TCN + vote",
        "tcn_grammar": "TCN + grammar",
        BEST: "BiRNN + grammar + bend",
    }
    for row, key in enumerate(rows):
        ax.scatter(
            np.arange(sel.sum()),
            np.full(sel.sum(), row),
            c=fold[key][sel],
            cmap="tab10",
            vmin=0,
            vmax=9,
            marker="s",
            s=6,
        )
    ax.set_yticks(range(len(rows)), list(rows.values()))
    ax.set_xlabel("frame (three held-out demonstrations)")
    handles = [
        plt.Line2D([], [], marker="s", ls="", color=plt.cm.tab10(i), label=n)
        for i, n in enumerate(names)
    ]
    ax.legend(handles=handles, ncols=5, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 1.3))
    return common.save_png(fig, out, "timeline.png")


def figure_losses(out: Path, losses: dict) -> str:
    plt = _plt()
    fig, axes = plt.subplots(1, len(TRAINED), figsize=(3.4 * len(TRAINED), 3))
    for ax, m in zip(axes, TRAINED, strict=True):
        for k, per in losses.items():
            v = np.asarray(per[m])
            ax.plot(np.convolve(v, np.ones(20) / 20, mode="valid"), label=f"fold {k}", lw=0.8)
        ax.set_title(f"{m} training loss (20-step mean)")
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return common.save_png(fig, out, "training_loss.png")
