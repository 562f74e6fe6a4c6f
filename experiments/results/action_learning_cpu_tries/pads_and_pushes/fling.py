"""A push whose rear pad starts on (0, 12 and 30 mm off) an isolated attractor, bottle or sponge
at (0.38, 0), pushing along +y 60 mm, in MuJoCo: the target's displacement (x, y, z [m]).
usage (repository root): python fling.py"""
import os; os.environ.setdefault("MUJOCO_GL","egl")
import numpy as np
from jaxgrasp.sim import clutter, pick_place
from jaxgrasp.learning import action_learning as al
cell = clutter.ClutterCell()
world = pick_place.PickPlaceWorld.__new__(pick_place.PickPlaceWorld)
world.cell, world.cfg = cell, pick_place.WorldConfig()
for name in ("attractor", "bottle", "sponge"):
  for off in (0.0, 0.012, 0.03):
    cell.place({name: (0.38, 0.0, 0.0), "correction_pen": (0.38, 0.07, 0.0)})
    i = cell.class_index(name); p0 = cell.object_pose(i)[:3]
    world.push(al.Plan(np.ones(8), push={"start": np.array([0.38, off]), "end": np.array([0.38, off + 0.06])}))
    p1 = cell.object_pose(i)[:3]
    print(name, off, np.round(p1 - p0, 3), flush=True)
