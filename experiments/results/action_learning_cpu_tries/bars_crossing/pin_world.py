"""The slip-corrected plan (pin_push.patch applied) of scissors with a beam, pen or sponge laid
across a blade, or a beam beside them: which push it plans, and whether the grasp after it
holds. usage: pin_world.py (repository root)"""
import numpy as np
from jaxgrasp.sim import clutter, pick_place
from jaxgrasp.learning import action_learning as al
world = pick_place.PickPlaceWorld(clutter.ClutterCell())
cell = world.cell
for other, d_along in (("beam", 0.03), ("beam", 0.045), ("correction_pen", 0.045), ("sponge", 0.045), ("beam", None)):
    world.new_episode(np.random.default_rng(0), 2)
    yaw = 0.4
    if d_along is None:  # beside, not on top
        cell.place({"scissors": (0.38, 0.0, yaw), other: (0.38 - 0.05 * np.sin(yaw), 0.05 * np.cos(yaw), yaw)})
    else:
        cell.place({"scissors": (0.38, 0.0, yaw), other: (0.58, 0.1, 0.0)}, settle_s=0.05)
        j = cell.class_index(other); a = cell._obj_qadr[j]
        blade = yaw + 0.26
        z = 0.008 + clutter.CLASSES[other].half_height + 0.002
        q = blade + np.pi / 2
        cell.data.qpos[a:a+7] = [0.38 + d_along * np.cos(blade), d_along * np.sin(blade), z, np.cos(q/2), 0, 0, np.sin(q/2)]
        cell.step(0.5)
    world.target = cell.class_index("scissors")
    world._failed = []
    fixes = frozenset({"slip", "orientation"})
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    pu = plan.push
    print(other, d_along, "push", None if pu is None else (pu["label"], np.round(pu["start"], 3), np.round(pu["end"], 3), pu.get("z_pad")))
    if pu is not None:
        world.push(plan)
        plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    out = world.grasp(plan)
    print("   held", out.verified, out.cause, flush=True)
