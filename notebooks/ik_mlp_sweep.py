# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Sweeping the self-supervised IK MLP (paper D)
# One-at-a-time sweeps of width, depth, activation and learning rate around the paper's
# residual + sine MLP, each point a real (short) training run on the CPU. Only library calls:
# `jaxgrasp.experiments.ik_mlp.sweep`. For the full grid, raise EPOCHS and run on the GPU.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from jaxgrasp import config
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import ik_mlp as exp

EPOCHS = int(os.environ.get("JAXGRASP_SWEEP_EPOCHS", "25"))  # CPU minutes; GPU: 1000+
base = config.load(
    CONFIG_DIR / "ik_mlp_paper.yaml", exp.Config, [f"train.epochs={EPOCHS}", "data.n_samples=3000"]
)
grid = {
    "model.width": [32, 81, 128],
    "model.depth": [3, 5, 7],
    "model.activation": ["sine", "tanh", "relu"],
    "train.learning_rate": [1e-3, 3e-3, 1e-2],
}
results = {param: exp.sweep(base, param, values) for param, values in grid.items()}
for param, rows in results.items():
    for r in rows:
        print(
            f"{param} = {r['value']}: {r['pos_mm']['mean']:.1f} mm, {r['rot_deg']['mean']:.2f} deg"
        )

# %%
fig, axes = plt.subplots(1, len(grid), figsize=(4 * len(grid), 3.2), sharey=True)
for ax, (param, rows) in zip(axes, results.items(), strict=True):
    labels = [str(r["value"]) for r in rows]
    ax.plot(labels, [r["pos_mm"]["mean"] for r in rows], "o-", label="mean")
    ax.plot(labels, [r["pos_mm"]["median"] for r in rows], "s--", label="median")
    ax.set_xlabel(param)
    ax.grid(True, alpha=0.3)
axes[0].set_ylabel("test position error [mm]")
axes[0].legend()
fig.tight_layout()
os.makedirs("out", exist_ok=True)
fig.savefig("out/ik_mlp_sweep.png", dpi=110)
print("wrote out/ik_mlp_sweep.png")
