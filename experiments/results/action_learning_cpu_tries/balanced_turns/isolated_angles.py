"""Scissors (or another class) alone, grasped by balanced_grasp through the centroid with the jaws
closing at the minor axis + delta, carried into the bin at two yaws. usage: python isolated_angles.py CLASS
(repository root)"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter, pick_place as PP
name = sys.argv[1] if len(sys.argv) > 1 else "scissors"
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES[name], res)
g = cell.gripper; i = cell.class_index(name)
yy, xx = np.nonzero(mask); cen = np.array([xx.mean(), yy.mean()])
for deg in (0, 15, 30, 45, 60):
  d = np.deg2rad(deg)
  r = PP.balanced_grasp(mask, cen, np.pi / 2 + d, res, g.pad_half[0])
  if r is None: print(deg, None); continue
  p1, p2, w = r
  c = 0.5 * (p1 + p2); off = (c - 128) * res  # object frame x, y
  out = []
  for yaw in (0.4, -2.0):
    cell.place({name: (0.38, 0.0, yaw)})
    x0, y0 = cell.object_pose(i)[:2]
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    x, y = np.array([x0, y0]) + R @ off
    gy = yaw + d  # gripper y (closing) along object-frame direction pi/2 + d
    f_open = max(0.0, 0.5 * (g.max_opening - (w + 0.024))); f_sq = 0.5 * g.max_opening + 0.02
    seg = clutter.Segment; bx, by = cell.cfg.bin_center
    z = max(clutter.CLASSES[name].half_height * 2 - 0.024, g.pad_half[2] + 0.003)
    cell.execute((x, y, 0.16, gy, f_open), [seg((x, y, z, gy, f_open), 0.5), seg((x, y, z, gy, f_sq), 0.4),
        seg((x, y, 0.18, gy, f_sq), 0.8), seg((bx, by, 0.18, gy, f_sq), 1.3), seg((bx, by, 0.1, gy, 0.0), 0.3)])
    out.append(cell.in_bin(i))
  print(name, deg, 'width_mm', round(w * 1000, 1), 'centre_mm', np.round(off * 1000, 1), out, flush=True)
