"""Replay episodes of a limit-3 log (memory rebuilt from the earlier ones of that log) with
config overrides from $SETS and print each plan's corrections and the target's true pose after
it, and each push chain (label, start, end [m], above the target?, a pick?): where a push threw
the target. usage (repository root): SETS="..." python replay_pushes.py LOG EP..."""
import json, os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as X
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import pick_place as PP
cfg = config_lib.load("configs/action_learning.yaml", X.Config, os.environ.get("SETS", "").split())
eps = [json.loads(l) for l in open(sys.argv[1])]
world = X._world(cfg)
weights = al.weight_vector(None)
orig_plan, orig_push = PP.PickPlaceWorld.plan, PP.PickPlaceWorld.push
def plan(self, corrections, failures, *, close_view):
    p = orig_plan(self, corrections, failures, close_view=close_view)
    pose = self.cell.object_pose(self.target)
    print(f"  plan corr={sorted(corrections)} close={close_view} -> {'None' if p is None else 'plan'}; target pose {np.round(pose[:3],3)}", flush=True)
    return p
def push(self, plan):
    p = plan.push; chain=[]
    while p is not None:
        chain.append((p["label"], np.round(np.asarray(p.get("start", p.get("xy"))),3).tolist(), np.round(np.asarray(p.get("end", [0,0])),3).tolist(), "z_pad" in p, bool(p.get("remove"))))
        p = p.get("then")
    print("  push", chain)
    return orig_push(self, plan)
PP.PickPlaceWorld.plan, PP.PickPlaceWorld.push = plan, push
for ep in map(int, sys.argv[2:]):
    memory = al.Memory()
    for e in eps[:ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, ep, "al", 3, memory, weights)
    print(ep, rec["label"], rec["success"], [(a["cause"], a["action"]) for a in rec["attempts"]], flush=True)
    print("   tray", world.cell.cfg.tray_center, getattr(world.cell.cfg, "tray_half", None))
