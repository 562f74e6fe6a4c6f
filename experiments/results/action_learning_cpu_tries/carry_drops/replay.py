"""Replay episodes of an action-learning limit-3 log with the current code: the memory is rebuilt
from the log's earlier episodes, the episode runs again, and the target's final ground-truth
position is printed.  python replay.py LOG.jsonl EPISODE [EPISODE ...]  (repository root)"""

import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from jaxgrasp import config as config_lib  # noqa: E402
from jaxgrasp.experiments import action_learning as X  # noqa: E402
from jaxgrasp.learning import action_learning as al  # noqa: E402

cfg = config_lib.load("configs/action_learning.yaml", X.Config, [])
with open(sys.argv[1]) as f:
    eps = [json.loads(line) for line in f]
world = X._world(cfg)
weights = al.weight_vector(None)
for ep in map(int, sys.argv[2:]):
    memory = al.Memory()
    for e in eps[:ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, ep, "al", 3, memory, weights)
    p = world.cell.object_pose(world.target)
    causes = [a["cause"] for a in rec["attempts"]]
    print(ep, rec["label"], rec["success"], causes, "final pos", np.round(p[:3], 3),
          "in_tray", world.cell.in_tray(world.target), flush=True)  # fmt: skip
