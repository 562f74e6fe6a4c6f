"""Out-of-sample check of the thin-target squeeze: action learning at limit 3 on scenes of a
fresh seed set (seeds [1]: scenes the option was not chosen on), with the defaults (the squeeze
on) or with SETS overrides (e.g. "world.slip_squeeze_gain=1": off); resumable, stop anytime.
usage (repository root): SETS="seeds=[1] n_episodes=500 ..." python run.py OUT.jsonl"""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex

cfg = config_lib.load("configs/action_learning.yaml", ex.Config, os.environ["SETS"].split())
eps = ex.run_condition(cfg, "al", 3, sys.argv[1], progress=False)
print(len(eps), "episodes,", sum(e["success"] for e in eps), "successes")
