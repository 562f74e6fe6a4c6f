"""Replay episodes of an action-learning limit-3 log with the current code: the memory is rebuilt
from the log's earlier episodes, the episode runs again, and the target's final ground-truth
position is printed.  python replay.py LOG.jsonl EPISODE [EPISODE ...]  (repository root)"""

import json, sys, os

os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as X
from jaxgrasp.learning import action_learning as al

cfg = config_lib.load("configs/action_learning.yaml", X.Config, [])
eps = [json.loads(l) for l in open(sys.argv[1])]
world = X._world(cfg)
weights = al.weight_vector(None)
for target_ep in map(int, sys.argv[2:]):
    memory = al.Memory()
    for e in eps[:target_ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, target_ep, "al", 3, memory, weights)
    t = world.target
    p = world.cell.object_pose(t)
    print(
        target_ep,
        rec["label"],
        rec["success"],
        [a["cause"] for a in rec["attempts"]],
        "final pos",
        np.round(p[:3], 3),
        "in_tray",
        world.cell.in_tray(t),
        flush=True,
    )
