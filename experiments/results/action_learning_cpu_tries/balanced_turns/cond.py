"""One condition of the action-learning reproduction into a log (resumable), with config
overrides from $SETS. usage (repository root):
  SETS="world.balanced_turns=3" python cond.py MODE LIMIT OUT.jsonl     (MODE: plain, al, refined)"""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex

sets = os.environ.get("SETS", "").split()
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, sets)
ex.run_condition(cfg, sys.argv[1], int(sys.argv[2]), sys.argv[3])
