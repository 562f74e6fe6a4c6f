# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Sweeping the self-supervised IK MLP (paper D)
# Learning rate x minibatch size of the paper's residual + sine MLP, each point a real (short)
# training run on the CPU, through `jaxgrasp.sweep` (what `jaxgrasp sweep
# configs/sweep_ik_mlp.yaml` runs; `backend="ray"` runs the trials on Ray Tune, one GPU each).
# Rerunning the cell resumes: finished trials are read from `out/ik_mlp_sweep/`, not rerun.

# %%
import os

from jaxgrasp import sweep
from jaxgrasp.experiments import CONFIG_DIR

EPOCHS = int(os.environ.get("JAXGRASP_SWEEP_EPOCHS", "25"))  # CPU minutes; GPU: 1000+
kw = sweep.load_spec_file(CONFIG_DIR / "sweep_ik_mlp.yaml")
kw["fixed"] += (f"train.epochs={EPOCHS}", "data.n_samples=3000")
spec = sweep.SweepSpec(**kw)
result = sweep.run(spec, "out/ik_mlp_sweep", backend="local")
for r in result["trials"]:
    print(f"{r['overrides']}: {r['value']:.1f} {r['unit']}")
print("best:", result["best"]["overrides"])
print("wrote out/ik_mlp_sweep/sweep.png, sweep.csv, sweep.json")
