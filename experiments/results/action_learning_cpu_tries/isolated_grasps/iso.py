"""Isolated grasps after a slip: one object of each named class alone in the tray at 6 yaws x 2
places, planned by PickPlaceWorld with the slip correction (perception as in the episodes),
grasped, carried and released; prints how many end in the bin.
  python iso.py TORSION_M CLASS [CLASS ...]   (repository root; TORSION_M: the pads' torsional
  friction, CellConfig.pad_torsional_friction_m; 0 = point contacts, the default)"""

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from jaxgrasp.sim import clutter, pick_place  # noqa: E402

torsion = float(sys.argv[1])
# (0: the default config, so that the script also runs on code older than that option)
cfg = clutter.CellConfig(pad_torsional_friction_m=torsion) if torsion else clutter.CellConfig()
cell = clutter.ClutterCell(cfg=cfg)
world = pick_place.PickPlaceWorld(cell)
for label in sys.argv[2:]:
    held = []
    for yaw in (0.3, 1.2, 2.0, -0.9, -2.5, 2.9):
        for xy in ((0.38, 0.0), (0.33, 0.06)):
            cell.place({label: (xy[0], xy[1], yaw)})
            world.target = cell.class_index(label)
            world._failed = []
            plan = world.plan(frozenset({"slip"}), frozenset({"slip"}), close_view=False)
            world.grasp(plan)
            held.append(world.target_in_bin())
    print(f"torsion {torsion} {label}: {sum(held)} of {len(held)} in the bin", flush=True)
