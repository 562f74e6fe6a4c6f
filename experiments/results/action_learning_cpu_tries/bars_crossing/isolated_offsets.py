"""Scissors alone, grasped across the blades 0, 10, 15, 25 and -15 mm along the bisector from
the crossing (the jaws open to the drawn width there), carried into the bin at two yaws.
usage: isolated_offsets.py (repository root)"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter, pick_place as PP
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES["scissors"], res)
g = cell.gripper; i = cell.class_index("scissors")
for s_off in (0.0, 0.01, 0.015, 0.025, -0.015):
  c = np.array([128 + s_off / res, 128.0])
  p1, p2, w = PP.balanced_grasp(mask, c, np.pi / 2, res, g.pad_half[0])
  sh = s_off; ys = np.nonzero(mask[:, int(round(c[0]))])[0]; w = (np.ptp(ys) + 1) * res
  for yaw in (0.4, -2.0):
    cell.place({"scissors": (0.38, 0.0, yaw)})
    x0, y0 = cell.object_pose(i)[:2]
    x, y = x0 + sh * np.cos(yaw), y0 + sh * np.sin(yaw)
    f_open = 0.5 * (g.max_opening - (w + 0.024)); f_sq = 0.5 * g.max_opening + 0.02
    seg = clutter.Segment; bx, by = cell.cfg.bin_center
    cell.execute((x, y, 0.16, yaw, f_open), [seg((x, y, 0.02, yaw, f_open), 0.5), seg((x, y, 0.02, yaw, f_sq), 0.4),
        seg((x, y, 0.18, yaw, f_sq), 0.8), seg((bx, by, 0.18, yaw, f_sq), 1.3), seg((bx, by, 0.1, yaw, 0.0), 0.3)])
    print(s_off, round(sh, 4), round(w, 4), yaw, cell.in_bin(i), flush=True)
