"""Time building two PickPlaceWorlds and their first plans (compiles shared between worlds or
not).  python world_build_time.py   (repository root)"""
import os, time; os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
t=time.perf_counter()
from jaxgrasp.sim import clutter, pick_place
print('import', round(time.perf_counter()-t,1))
for i in range(2):
    t=time.perf_counter(); world = pick_place.PickPlaceWorld(clutter.ClutterCell()); t1=time.perf_counter()-t
    world.new_episode(np.random.default_rng(0), 2)
    world.cell.place({"scissors": (0.38, 0.0, 0.0), "attractor": (0.38, 0.07, 0.0)})
    world.target = world.cell.class_index("scissors")
    t=time.perf_counter(); plan = world.plan(frozenset({"orientation","obstacle"}), frozenset(), close_view=False); t2=time.perf_counter()-t
    t=time.perf_counter(); plan = world.plan(frozenset({"orientation","obstacle"}), frozenset(), close_view=False); t3=time.perf_counter()-t
    print('world', round(t1,1), 'first plan', round(t2,1), 'second plan', round(t3,1))
    world.cell.close()
