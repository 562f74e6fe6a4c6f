"""How far the scissors' mask centroid and ``bars_crossing`` are from the blades' true crossing
at the first (tray) view of each scissors episode of the committed limit-3 log, in mm on the
tray. Needs ``bars_crossing`` (v1.patch). usage: first_view.py (from the repository root)"""
import json, os
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
from jaxgrasp.sim import pick_place as PP

cfg = config_lib.load("configs/action_learning.yaml", ex.Config, [])
world = ex._world(cfg)
base = [json.loads(l) for l in open("experiments/results/action_learning_cpu/episodes_al_limit3.jsonl")]
e_c, e_x, found = [], [], 0
for e in (e for e in base if e["label"] == "scissors"):
    rng = np.random.default_rng(ex._episode_seed(cfg, e["episode"]))
    lo, hi = cfg.n_objects
    world.new_episode(rng, int(rng.integers(lo, hi + 1)))
    per = world.perceive(False)
    det = per["target"]
    if det is None:
        continue
    p_cam = np.linalg.inv(per["T_base_cam"]) @ np.r_[world.cell.object_pose(world.target)[:3], 1.0]
    uv_true = world.cam.project(p_cam[:3])
    mm_per_px = p_cam[2] / world.cam.fx * 1e3
    yy, xx = np.nonzero(det.mask)
    e_c.append(np.hypot(xx.mean() - uv_true[0], yy.mean() - uv_true[1]) * mm_per_px)
    x = PP.bars_crossing(det.mask)
    found += x is not None
    e_x.append(e_c[-1] if x is None else np.hypot(*(x[0] - uv_true)) * mm_per_px)
e_c, e_x = np.array(e_c), np.array(e_x)
print(f"{len(e_c)} masks, crossing found in {found}")
print(f"median offset: centroid {np.median(e_c):.1f} mm, crossing (centroid where none) {np.median(e_x):.1f} mm")
for t in (3, 5, 10):
    print(f"within {t} mm: centroid {np.mean(e_c < t):.2f}, crossing {np.mean(e_x < t):.2f}")
