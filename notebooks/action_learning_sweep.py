# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Sweeping action learning's pass grade and indicator weights (paper A)
# Success with action learning (cycle limit 3) in the same simulated cluttered trays, for a
# range of pass grades beta_p (paper A uses 60 and 70) and for a few weightings of the eight
# indicators. Only library calls: `jaxgrasp.experiments.action_learning.sweep`. Each point is
# real episodes (render, detect, localise, push, grasp in MuJoCo): raise EPISODES for tighter
# intervals (about 3 s per episode on the 2-core CPU).

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from jaxgrasp import config
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import action_learning as exp
from jaxgrasp.learning import action_learning as al

EPISODES = int(os.environ.get("JAXGRASP_SWEEP_EPISODES", "20"))
base = config.load(CONFIG_DIR / "action_learning.yaml", exp.Config, [])
beta_ps = [0.0, 60.0, 70.0, 85.0]
by_beta = exp.sweep(base, "beta_p", beta_ps, n_episodes=EPISODES)
for r in by_beta:
    print(
        f"beta_p = {r['value']:g}: success {r['rate']:.2f} (95% CI {r['ci95'][0]:.2f}-"
        f"{r['ci95'][1]:.2f}), {r['grasps']:.2f} grasps per episode"
    )

# %%
weightings = {
    "default": dict(al.DEFAULT_WEIGHTS),
    "equal": dict.fromkeys(al.INDICATORS, 1.0),
    "clutter heavy": {**dict.fromkeys(al.INDICATORS, 5.0), "obstacle_clearance": 65.0},
}
by_w = exp.sweep(base, "weights", list(weightings.values()), n_episodes=EPISODES)
for name, r in zip(weightings, by_w, strict=True):
    print(f"weights {name}: success {r['rate']:.2f}, {r['grasps']:.2f} grasps per episode")

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
axes[0].errorbar(
    beta_ps,
    [r["rate"] for r in by_beta],
    yerr=[[r["rate"] - r["ci95"][0] for r in by_beta], [r["ci95"][1] - r["rate"] for r in by_beta]],
    fmt="o-",
)
axes[0].set_xlabel("pass grade beta_p")
axes[0].set_ylabel("success rate (limit 3)")
axes[1].bar(list(weightings), [r["rate"] for r in by_w])
axes[1].set_ylabel("success rate (limit 3)")
for ax in axes:
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
fig.tight_layout()
fig.savefig("action_learning_sweep.png", dpi=110)
print("wrote action_learning_sweep.png")
