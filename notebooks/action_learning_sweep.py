# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Sweeping action learning's pass grade and indicator weights (paper A)
# Success with action learning (cycle limit 3) in the same simulated cluttered trays, for a
# range of pass grades beta_p (paper A uses 60 and 70) and for a few weightings of the eight
# indicators, through `jaxgrasp.sweep` (each trial is `jaxgrasp reproduce action-learning` with
# the overrides; `backend="ray"` runs them on Ray Tune). Each trial is real episodes (render,
# detect, localise, push, grasp in MuJoCo), with and without action learning: raise EPISODES for
# tighter intervals (about 3 s per episode and condition on the 2-core CPU).

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from jaxgrasp import sweep
from jaxgrasp.learning import action_learning as al

EPISODES = int(os.environ.get("JAXGRASP_SWEEP_EPISODES", "20"))
RATE = "success rate with action learning, cycle limit 3"
fixed = (f"n_episodes={EPISODES}", "cycle_limits=[3]", "ablation=false", "workers=1")


def rate_and_ci(record):
    """(rate, (low, high)) of a trial: its metric and the 95% interval rows beside it."""
    rows = {r["metric"]: r["ours"] for r in record["rows"]}
    ci = (rows["  95% CI low (with, limit 3)"], rows["  95% CI high (with, limit 3)"])
    return record["value"], ci


beta_ps = [0.0, 60.0, 70.0, 85.0]
spec = sweep.SweepSpec(
    "action-learning",
    axes=(sweep.parse_axis("beta_p=" + ",".join(map(str, beta_ps))),),
    metric=RATE,
    mode="max",
    fixed=fixed,
)
by_beta = [rate_and_ci(r) for r in sweep.run(spec, "out/action_learning_beta")["trials"]]
for b, (rate, ci) in zip(beta_ps, by_beta, strict=True):
    print(f"beta_p = {b:g}: success {rate:.2f} (95% CI {ci[0]:.2f}-{ci[1]:.2f})")

# %%
weightings = {
    "default": dict(al.DEFAULT_WEIGHTS),
    "equal": dict.fromkeys(al.INDICATORS, 1.0),
    "clutter heavy": {**dict.fromkeys(al.INDICATORS, 5.0), "obstacle_clearance": 65.0},
}
as_yaml = ["{" + ", ".join(f"{k}: {v}" for k, v in w.items()) + "}" for w in weightings.values()]
spec_w = sweep.SweepSpec(
    "action-learning",
    axes=(sweep.parse_axis("weights=" + ",".join(as_yaml)),),
    metric=RATE,
    mode="max",
    fixed=fixed,
)
by_w = [rate_and_ci(r) for r in sweep.run(spec_w, "out/action_learning_weights")["trials"]]
for name, (rate, _) in zip(weightings, by_w, strict=True):
    print(f"weights {name}: success {rate:.2f}")

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
rates = [r for r, _ in by_beta]
axes[0].errorbar(
    beta_ps,
    rates,
    yerr=[[r - ci[0] for r, ci in by_beta], [ci[1] - r for r, ci in by_beta]],
    fmt="o-",
)
axes[0].set_xlabel("pass grade beta_p")
axes[0].set_ylabel("success rate (limit 3)")
axes[1].bar(list(weightings), [r for r, _ in by_w])
axes[1].set_ylabel("success rate (limit 3)")
for ax in axes:
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
fig.tight_layout()
fig.savefig("action_learning_sweep.png", dpi=110)
print("wrote action_learning_sweep.png")
