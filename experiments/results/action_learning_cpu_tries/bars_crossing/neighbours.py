"""Scissors alone but for one neighbour, grasped at their crossing (the jaws across the
bisector) and carried into the bin: a neighbour laid across an arm (30 or 45 mm from the
crossing) or beside the crossing (35 mm to the side). usage: neighbours.py (repository root)"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES["scissors"], res)
g = cell.gripper; i = cell.class_index("scissors")
seg = clutter.Segment; bx, by = cell.cfg.bin_center
ys = np.nonzero(mask[:, 128])[0]; w = (np.ptp(ys) + 1) * res
def trial(other, d_along, d_side, oyaw, yaw=0.4, on_top=True):
    cell.place({"scissors": (0.38, 0.0, yaw), other: (0.38 + 0.2, 0.1, 0.0)}, settle_s=0.05)
    j = cell.class_index(other); a = cell._obj_qadr[j]
    c, s = np.cos(yaw), np.sin(yaw)
    ox, oy = 0.38 + d_along * c - d_side * s, 0.0 + d_along * s + d_side * c
    z = (0.008 + clutter.CLASSES[other].half_height + 0.002) if on_top else clutter.CLASSES[other].half_height + 0.001
    cell.data.qpos[a:a+7] = [ox, oy, z, np.cos((yaw+oyaw)/2), 0, 0, np.sin((yaw+oyaw)/2)]
    cell.step(0.5)
    x0, y0 = cell.object_pose(i)[:2]; zs = cell.object_pose(i)[2]
    f_open = 0.5 * (g.max_opening - (w + 0.024)); f_sq = 0.5 * g.max_opening + 0.02
    z_pad = 0.02
    cell.execute((x0, y0, 0.16, yaw, f_open), [seg((x0, y0, z_pad, yaw, f_open), 0.5), seg((x0, y0, z_pad, yaw, f_sq), 0.4),
        seg((x0, y0, 0.18, yaw, f_sq), 0.8), seg((bx, by, 0.18, yaw, f_sq), 1.3), seg((bx, by, 0.1, yaw, 0.0), 0.3)])
    return cell.in_bin(i), round(float(zs), 4), round(float(cell.object_pose(j)[2]), 3)
for other in ("beam", "correction_pen", "sponge", "wrench", "bottle"):
    for d in (0.03, 0.045):
        print(other, d, "on arm", trial(other, d, 0.0, np.pi / 2), "beside crossing", trial(other, 0.0, 0.035, 0.0, on_top=False), flush=True)
