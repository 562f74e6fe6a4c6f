"""Scissors pinned by a neighbour laid across the +yaw blade (30 or 45 mm from the crossing),
grasped at the crossing; lifted straight up, or first dragged ``d`` along the tray, jaws closed,
the pads 3 mm above their grasp height, away from the neighbour (or across), then lifted and
carried into the bin. usage: drag_isolated.py (repository root)"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES["scissors"], res)
g = cell.gripper; i = cell.class_index("scissors")
seg = clutter.Segment; bx, by = cell.cfg.bin_center
ys = np.nonzero(mask[:, 128])[0]; w = (np.ptp(ys) + 1) * res
def trial(other, d_along, oyaw, yaw=0.4, drag=0.0, how="away", rise=0.003):
    cell.place({"scissors": (0.38, 0.0, yaw), other: (0.58, 0.1, 0.0)}, settle_s=0.05)
    j = cell.class_index(other); a = cell._obj_qadr[j]
    blade = yaw + 0.26
    c, s = np.cos(blade), np.sin(blade)
    ox, oy = 0.38 + d_along * c, d_along * s
    z = 0.008 + clutter.CLASSES[other].half_height + 0.002
    cell.data.qpos[a:a+7] = [ox, oy, z, np.cos((blade+oyaw)/2), 0, 0, np.sin((blade+oyaw)/2)]
    cell.step(0.5)
    x0, y0 = cell.object_pose(i)[:2]
    o = cell.object_pose(j)[:2]
    u = np.array([x0, y0]) - o; u /= np.linalg.norm(u)
    if how == "across":
        u = np.array([-np.sin(yaw), np.cos(yaw)])
    f_open = 0.5 * (g.max_opening - (w + 0.024)); f_sq = 0.5 * g.max_opening + 0.02
    zg = 0.02
    segs = [seg((x0, y0, zg, yaw, f_open), 0.5), seg((x0, y0, zg, yaw, f_sq), 0.4)]
    if drag > 0:
        dx, dy = np.array([x0, y0]) + drag * u
        segs += [seg((x0, y0, zg + rise, yaw, f_sq), 0.2), seg((dx, dy, zg + rise, yaw, f_sq), 0.8)]
    else:
        dx, dy = x0, y0
    segs += [seg((dx, dy, 0.18, yaw, f_sq), 0.8), seg((bx, by, 0.18, yaw, f_sq), 1.3), seg((bx, by, 0.1, yaw, 0.0), 0.3)]
    cell.execute((x0, y0, 0.16, yaw, f_open), segs)
    return bool(cell.in_bin(i))
for other in ("beam", "correction_pen", "sponge"):
    for d in (0.03, 0.045):
        r = {"lift": trial(other, d, np.pi/2)}
        for drag in (0.03, 0.06):
            r[f"away {drag}"] = trial(other, d, np.pi/2, drag=drag)
        r["across 0.05"] = trial(other, d, np.pi/2, drag=0.05, how="across")
        print(other, d, r, flush=True)
