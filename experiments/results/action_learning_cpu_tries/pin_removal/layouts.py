import numpy as np, sys
sys.path.insert(0,'tests')
from test_action_learning import _lay_across
from jaxgrasp.sim import clutter, pick_place
world = pick_place.PickPlaceWorld(clutter.ClutterCell(), pick_place.WorldConfig(pin_removal=True))
cell = world.cell
fixes = frozenset({"slip", "orientation"})
s = cell.class_index("scissors")
for other in sys.argv[1].split(","):
  for along in (0.03, 0.045):
    for yaw in (0.4, 2.0):
        blade = yaw + 0.26
        world.new_episode(np.random.default_rng(0), 2)
        cell.place({"scissors": (0.38, 0.0, yaw), other: (0.58, 0.1, 0.0)}, settle_s=0.05)
        _lay_across(cell, other, along, blade)
        before = cell.resting_on(s)
        world.target = s
        plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        p = plan.push; kinds=[]
        while p is not None:
            kinds.append(("lift" if p.get("remove") else ("pin" if "z_pad" in p else "knn"), p["label"])); p = p.get("then")
        world.push(plan)
        after = cell.resting_on(s)
        o = cell.object_pose(cell.class_index(other))[:2]
        plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        held = world.grasp(plan).verified if plan is not None else None
        print(other, along, yaw, before, kinds, "lifts", world._set_aside_count, "after", after, "other at", np.round(o,3), "held", held, flush=True)
