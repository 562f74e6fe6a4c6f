"""A beam laid across a blade of the scissors (the pin test's layout): the plan after an
obstacle failure (or a slip) chains the tray-level kNN push of the beam and the raised pin push.
Prints the plan's first push, the pin pushes run, what rests on the scissors after world.push,
and where the scissors and the beam ended up. usage (repository root, a patch of this folder
applied): MUJOCO_GL=egl python experiments/results/action_learning_cpu_tries/pin_after_obstacle/knn_push_drags.py"""
import numpy as np
import sys; sys.path.insert(0, 'tests')  # run from the repository root, the patch applied
from test_action_learning import _lay_across
from jaxgrasp.sim import pick_place, clutter
world = pick_place.PickPlaceWorld(clutter.ClutterCell()); cell=world.cell
s = cell.class_index("scissors")
for fixes in (frozenset({"obstacle"}), frozenset({"obstacle","orientation"}), frozenset({"slip","orientation"})):
    world.new_episode(np.random.default_rng(0), 2)
    cell.place({"scissors": (0.38, 0.0, 0.4), "beam": (0.58, 0.1, 0.0)}, settle_s=0.05)
    _lay_across(cell, "beam", 0.03, 0.4 + 0.26)
    world.target = s
    plan = world.plan(fixes, frozenset({"obstacle"}), close_view=False)
    print(fixes, {k: v for k, v in (plan.push or {}).items() if k != "then"}, "then" in (plan.push or {}))
    world.push(plan); print(world._pin_pushes, cell.resting_on(s), cell.object_pose(s)[:3], cell.object_pose(cell.class_index("beam"))[:3])
