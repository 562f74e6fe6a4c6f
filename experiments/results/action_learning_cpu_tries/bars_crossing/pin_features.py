"""For the first view of each episode whose target is in CLASSES (committed limit-3 log): each
detected neighbour touching the target mask, whether it rests on the target in the physics
(ground truth: a contact with a vertical normal above the target origin), the pixels it shares
with the dilated target mask, the stereo depth step at the border [mm] and its top face above
its class height [mm]. usage: pin_features.py CLASSES (repository root; writes
/tmp/pinfeat2.json)"""
import json, os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np, cv2
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
import jaxgrasp as jg
P = jg.perception
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, [])
world = ex._world(cfg); cell = world.cell; wc = world.cfg
labels = sys.argv[1].split(",")
base = [json.loads(l) for l in open("experiments/results/action_learning_cpu/episodes_al_limit3.jsonl")]
rows = []
for e in (e for e in base if e["label"] in labels):
    rng = np.random.default_rng(ex._episode_seed(cfg, e["episode"])); lo, hi = cfg.n_objects
    world.new_episode(rng, int(rng.integers(lo, hi + 1)))
    per = world.perceive(False); det = per["target"]
    if det is None: continue
    m, d = cell.model, cell.data
    tb = cell._body(f"obj{world.target}"); z_t = d.xpos[tb][2]
    gt = set()
    for ci in range(d.ncon):
        con = d.contact[ci]
        b1, b2 = m.geom_bodyid[con.geom1], m.geom_bodyid[con.geom2]
        for a, b in ((b1, b2), (b2, b1)):
            if a == tb and b not in (tb, 0) and abs(con.frame[2]) > 0.7 and con.pos[2] > z_t:
                gt.add(m.body(b).name)
    T_bc = per["T_base_cam"]; h_cam = float(T_bc[2, 3])
    ys = np.nonzero(det.mask.any(axis=1))[0]
    depth = P.stereo_depth(per["left"], per["right"], world.cam, baseline_m=wc.baseline_m, z_near_m=h_cam - wc.max_object_height_m,
                           z_far_m=h_cam + 0.02, block_size=wc.block_size, max_mme=wc.max_mme, rows=(ys[0] - 2 * wc.block_size, ys[-1] + 2 * wc.block_size + 1))
    t_depth = np.nanmedian(depth[det.mask])
    ring_t = cv2.dilate(det.mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    for nd in per["detections"]:
        if nd is det: continue
        shared = ring_t & nd.mask
        n_sh = int(shared.sum())
        if n_sh == 0: continue
        # the neighbour's pixels near the boundary (within 6 px of the target)
        near_n = cv2.dilate(det.mask.astype(np.uint8), np.ones((13, 13), np.uint8)).astype(bool) & nd.mask
        dn = np.nanmedian(depth[near_n]) if np.isfinite(depth[near_n]).any() else np.nan
        name = f"obj{cell.class_index(nd.label)}"
        dn_all = depth[nd.mask]
        top = h_cam - np.nanpercentile(dn_all, 10) if np.isfinite(dn_all).sum() > 20 else np.nan
        from jaxgrasp.sim import clutter as CL
        excess = (top - 2 * CL.CLASSES[nd.label].half_height) * 1e3
        rows.append(dict(ep=e["episode"], label=det.label, nb=nd.label, gt=name in gt, n_shared=n_sh, dz_mm=float((t_depth - dn) * 1e3), excess_mm=float(excess), valid=int(np.isfinite(dn_all).sum()), npx=int(nd.mask.sum())))
        print(rows[-1], flush=True)
json.dump(rows, open("/tmp/pinfeat2.json", "w"))
