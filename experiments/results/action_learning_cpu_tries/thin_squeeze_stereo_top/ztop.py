"""The stereo top (plan.info["z_top"], mm) of the first plan of the first episodes of each class,
with the corrections {slip} and {slip, position} (close view), default config; prints
"label [episode, top_slip, top_slip_position]" (ztop.txt is its output). Run from the repository root."""
import collections
import json
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
base = "experiments/results/action_learning_cpu/episodes_al_limit3.jsonl"
L = [json.loads(l) for l in open(base)]
per = {"screwdriver": 25, "scissors": 10, "pliers": 10, "ring": 10, "wrench": 10, "attractor": 5,
       "bottle": 5, "correction_pen": 5, "beam": 5, "sponge": 5}
cnt = collections.Counter(); eps = []
for e in L:
    if cnt[e["label"]] < per[e["label"]]:
        cnt[e["label"]] += 1; eps.append(e["episode"])
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, [])
world = ex._world(cfg)
lo, hi = cfg.n_objects
out = collections.defaultdict(list)
for i in eps:
    rng = np.random.default_rng(ex._episode_seed(cfg, i))
    label = world.new_episode(rng, int(rng.integers(lo, hi + 1)))
    row = [i]
    for corr in (frozenset({"slip"}), frozenset({"slip", "position"})):
        p = world.plan(corr, frozenset(), close_view=False)
        row.append(None if p is None else round(p.info["z_top"] * 1000, 1))
    out[label].append(row)
    print(label, row, flush=True)
