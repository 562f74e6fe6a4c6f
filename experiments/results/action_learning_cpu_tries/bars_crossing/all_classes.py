"""How often ``bars_crossing`` (v1.patch) fires on each class's mask in the first tray view of
episodes 0-199 (every detection, targets and neighbours). usage: all_classes.py (repo root)"""
import collections, os
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
from jaxgrasp.sim import pick_place as PP

cfg = config_lib.load("configs/action_learning.yaml", ex.Config, [])
world = ex._world(cfg)
fire, total = collections.Counter(), collections.Counter()
for i in range(200):
    rng = np.random.default_rng(ex._episode_seed(cfg, i))
    lo, hi = cfg.n_objects
    world.new_episode(rng, int(rng.integers(lo, hi + 1)))
    for d in world.perceive(False)["detections"]:
        total[d.label] += 1
        fire[d.label] += PP.bars_crossing(d.mask) is not None
for k in sorted(total):
    print(f"{k}: {fire[k]} of {total[k]}")
