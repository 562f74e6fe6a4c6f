"""Scissors pinned by a neighbour laid across the +yaw blade (30 or 45 mm from the crossing),
grasped at the crossing and carried into the bin, without and after one push of the neighbour
along the blade, outwards, the pad bottom 12 mm above the tray (above the blade). usage:
unpin_push.py (repository root)"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES["scissors"], res)
g = cell.gripper; i = cell.class_index("scissors"); print("pad_half", g.pad_half, "max_open", g.max_opening)
seg = clutter.Segment; bx, by = cell.cfg.bin_center
ys = np.nonzero(mask[:, 128])[0]; w = (np.ptp(ys) + 1) * res
def trial(other, d_along, oyaw, yaw=0.4, push=None, z_push=0.012):
    cell.place({"scissors": (0.38, 0.0, yaw), other: (0.58, 0.1, 0.0)}, settle_s=0.05)
    j = cell.class_index(other); a = cell._obj_qadr[j]
    blade = yaw + 0.26  # the +yaw blade's direction
    c, s = np.cos(blade), np.sin(blade)
    ox, oy = 0.38 + d_along * c, d_along * s
    z = 0.008 + clutter.CLASSES[other].half_height + 0.002
    cell.data.qpos[a:a+7] = [ox, oy, z, np.cos((blade+oyaw)/2), 0, 0, np.sin((blade+oyaw)/2)]
    cell.step(0.5)
    pinned_z = float(cell.object_pose(j)[2])
    if push is not None:
        o = cell.object_pose(j)[:2]
        u = np.array([c, s]) if push == "along" else (o - cell.object_pose(i)[:2]) / np.linalg.norm(o - cell.object_pose(i)[:2])
        # the rear pad just on the crossing's side of the neighbour's footprint
        half_extent = 0.013 if other == "beam" else 0.02
        start = o - u * (half_extent + g.pad_half[1] + 0.004); end = start + u * 0.06
        yaw_p = float(np.arctan2(u[1], u[0])) - np.pi / 2
        ahead = u * (0.5 * g.max_opening + g.pad_half[1])
        (sx, sy), (ex, ey) = start + ahead, end + ahead
        zp = g.pad_half[2] + z_push
        cell.execute((sx, sy, 0.16, yaw_p, 0.0), [seg((sx, sy, zp, yaw_p, 0.0), 0.5), seg((ex, ey, zp, yaw_p, 0.0), 0.8), seg((ex, ey, 0.16, yaw_p, 0.0), 0.4)])
    x0, y0 = cell.object_pose(i)[:2]; moved = np.hypot(x0 - 0.38, y0) * 1e3
    f_open = 0.5 * (g.max_opening - (w + 0.024)); f_sq = 0.5 * g.max_opening + 0.02
    cell.execute((x0, y0, 0.16, yaw, f_open), [seg((x0, y0, 0.02, yaw, f_open), 0.5), seg((x0, y0, 0.02, yaw, f_sq), 0.4),
        seg((x0, y0, 0.18, yaw, f_sq), 0.8), seg((bx, by, 0.18, yaw, f_sq), 1.3), seg((bx, by, 0.1, yaw, 0.0), 0.3)])
    return cell.in_bin(i), round(pinned_z, 3), round(moved, 1)
for other in ("beam", "correction_pen", "sponge"):
    for d in (0.03, 0.045):
        print(other, d, "no push", trial(other, d, np.pi/2), "push along", trial(other, d, np.pi/2, push="along"), flush=True)
