"""Replay episodes of the committed limit-3 log (memory rebuilt from the earlier ones) and print,
for every execute (grasp: 6 segments, push: 3), how far above its command the first segment
ended and which gripper geoms (palm, pads) touch which objects there (* = the target).
  python descent_contacts.py EPISODE [EPISODE ...]   (repository root)"""
import json, os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np, mujoco
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as X
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import clutter as C
cfg = config_lib.load("configs/action_learning.yaml", X.Config, [])
eps = [json.loads(l) for l in open("experiments/results/action_learning_cpu/episodes_al_limit3.jsonl")]
world = X._world(cfg); weights = al.weight_vector(None)
orig = C.ClutterCell.execute
def execute(self, start, segments):
    self._set_gripper(start); mujoco.mj_forward(self.model, self.data)
    dt = self.model.opt.timestep; prev = np.asarray(start, float)
    seg = segments[0]; tgt = np.asarray(seg.target, float); n = max(int(round(seg.duration / dt)), 1)
    for k in range(1, n + 1):
        c = prev + (tgt - prev) * (k / n); self.data.ctrl[:6] = [c[0], c[1], c[2], c[3], c[4], c[4]]
        mujoco.mj_step(self.model, self.data)
    m, d = self.model, self.data
    hits = set()
    0 and print('   after descent z', round(float(d.qpos[self._g_qadr + 2]), 4), 'cmd', round(tgt[2], 4))
    for i in range(d.ncon):
        con = d.contact[i]
        n1 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, con.geom1) or m.body(m.geom_bodyid[con.geom1]).name
        n2 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, con.geom2) or m.body(m.geom_bodyid[con.geom2]).name
        b1 = m.body(m.geom_bodyid[con.geom1]).name; b2 = m.body(m.geom_bodyid[con.geom2]).name
        g = [x for x in (n1, n2) if x in ('palm', 'pad_l', 'pad_r')]
        o = [b for b in (b1, b2) if b.startswith('obj')] + [b for b in (n1, n2) if b.startswith('tray')]
        if g and o:
            nm = self.classes[int(o[0][3:])] if o[0].startswith('obj') else o[0]
            hits.add((g[0][:4], nm + ('*' if o[0].startswith('obj') and int(o[0][3:]) == world.target else '')))
    print('   DESC', len(segments), round(float(d.qpos[self._g_qadr + 2]) - tgt[2], 4), sorted(hits))
    mujoco.mj_resetData  # noqa
    # rerun from scratch with the original, for the real outcome (restore state not needed: orig sets gripper)
    return orig(self, start, segments)
C.ClutterCell.execute = execute
for ep in map(int, sys.argv[1:]):
    memory = al.Memory()
    for e in eps[:ep]:
        for a in e["attempts"]:
            memory.record(al.Attempt(**a))
    rec = X._play(world, cfg, ep, "al", 3, memory, weights)
    print(ep, rec["label"], rec["success"], [(a["cause"], a['action']) for a in rec["attempts"]], flush=True)
