"""Replay episodes of the committed limit-3 log (memory rebuilt from the earlier ones) and print,
at each slip-corrected plan, the candidates nearest the true origin: index, tier, offset [mm],
share of the pads free of neighbours, distance to the mask centroid [px]. usage: candidates.py EP..."""
import json, os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as X
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import pick_place as PP
cfg = config_lib.load("configs/action_learning.yaml", X.Config, [])
eps = [json.loads(l) for l in open("experiments/results/action_learning_cpu/episodes_al_limit3.jsonl")]
world = X._world(cfg); weights = al.weight_vector(None)
orig = PP.PickPlaceWorld._free_candidate
def fc(self, cands, m_per_px, others, target, centres_xy, T_bc, centroid, tiers, palm=None):
    r = orig(self, cands, m_per_px, others, target, centres_xy, T_bc, centroid, tiers, palm)
    if centroid is not None:
        truth = self.cell.object_pose(self.target)[:2]
        # recompute hits per candidate via a single-candidate call
        rows=[]
        saved=self._failed
        for k,c in enumerate(cands[:40]):
            self._failed=[]
            one = orig(self, [c], m_per_px, others, target, [centres_xy[k]], T_bc, centroid, [tiers[k]])
            rows.append((k, tiers[k], round(1000*np.linalg.norm(centres_xy[k]-truth)), round(one[4],2), round(float(np.linalg.norm(0.5*(c[0]+c[1])-centroid)),1)))
        self._failed=saved
        print('  centroid px', np.round(centroid,1), 'chosen', r[0] if r else None, 'failed', len(self._failed))
        for row in sorted(rows, key=lambda x:(x[2]))[:8]: print('   k tier off_mm free dist_px', row)
    return r
PP.PickPlaceWorld._free_candidate = fc
for ep in map(int, sys.argv[1:]):
    memory = al.Memory()
    for e in eps[:ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, ep, "al", 3, memory, weights)
    print(ep, rec["label"], rec["success"], [(a["cause"], a['action']) for a in rec["attempts"]], flush=True)
