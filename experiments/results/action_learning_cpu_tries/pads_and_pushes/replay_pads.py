"""Replay episodes of a limit-3 log (memory rebuilt from the earlier ones of that log) with
config overrides from $SETS and print, at each slip-corrected plan, the target's label, its mask
area [mm^2], the balanced grasps (turn [deg], centre's distance to the mask centroid [px]) and
the candidate chosen (tier, offset of its centre from the true origin [mm]); and, for each
balanced candidate (tier < 2), the share of its pads' footprints free of other objects or that
it was excluded as a grasp failed before (the turn_classes/ replay plus that line).
usage (repository root): SETS="..." python replay_pads.py LOG EP..."""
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
orig_bal, orig_fc = PP.PickPlaceWorld._balanced, PP.PickPlaceWorld._free_candidate

def bal(self, mask, mom, m_per_px, **kw):
    out = orig_bal(self, mask, mom, m_per_px, **kw)
    c = np.array(mom.centroid)
    print(f"  mask area {mask.sum() * (m_per_px * 1e3) ** 2:.0f} mm2 width {[round(g[2]*1e3,1) for g,_ in out]}, balanced:",
          [(round(np.rad2deg(t)), round(float(np.linalg.norm(0.5 * (g[0] + g[1]) - c)), 1)) for g, t in out])
    return out

def fc(self, cands, m_per_px, others, target, centres_xy, T_bc, centroid, tiers, palm=None):
    r = orig_fc(self, cands, m_per_px, others, target, centres_xy, T_bc, centroid, tiers, palm)
    if centroid is not None:
        n1 = sum(1 for t in tiers if t < 2)
        for j in range(n1):
            rj = orig_fc(self, cands[j:j+1], m_per_px, others, target, centres_xy[j:j+1], T_bc, centroid, tiers[j:j+1], None)
            truth = self.cell.object_pose(self.target)[:2]
            print(f"  balanced {j}: tier {tiers[j]:.3f} ", "EXCLUDED (failed before)" if rj is None else f"pads free {rj[4]:.2f}", f"off {1e3 * np.linalg.norm(centres_xy[j] - truth):.1f} mm")
    if centroid is not None and r is not None:
        truth = self.cell.object_pose(self.target)[:2]
        k = r[0]
        print(f"  chosen tier {tiers[k]:.3f} off {1e3 * np.linalg.norm(centres_xy[k] - truth):.1f} mm, pads free {r[4]:.2f}")
    return r

PP.PickPlaceWorld._balanced, PP.PickPlaceWorld._free_candidate = bal, fc
for ep in map(int, sys.argv[2:]):
    memory = al.Memory()
    for e in eps[:ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, ep, "al", 3, memory, weights)
    print(ep, rec["label"], rec["success"], [(a["cause"], a["action"]) for a in rec["attempts"]], flush=True)
