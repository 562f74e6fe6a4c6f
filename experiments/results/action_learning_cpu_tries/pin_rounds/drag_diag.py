"""Where the scissors and the pinning beam are after the drag of drag_isolated.py (diagnostic)."""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_action_learning import _top_view_mask
from jaxgrasp.sim import clutter
cell = clutter.ClutterCell(); res = 0.0005
mask = _top_view_mask(clutter.CLASSES["scissors"], res)
g = cell.gripper; i = cell.class_index("scissors")
seg = clutter.Segment
ys = np.nonzero(mask[:, 128])[0]; w = (np.ptp(ys) + 1) * res
other, d_along, yaw = sys.argv[1], float(sys.argv[2]), 0.4
for drag, zg, rise in ((0.0, 0.02, 0.0), (0.06, 0.02, 0.003), (0.06, 0.02, 0.01), (0.06, 0.016, 0.0)):
    cell.place({"scissors": (0.38, 0.0, yaw), other: (0.58, 0.1, 0.0)}, settle_s=0.05)
    j = cell.class_index(other); a = cell._obj_qadr[j]
    blade = yaw + 0.26; c, s = np.cos(blade), np.sin(blade)
    z = 0.008 + clutter.CLASSES[other].half_height + 0.002
    cell.data.qpos[a:a+7] = [0.38 + d_along*c, d_along*s, z, np.cos((blade+np.pi/2)/2), 0, 0, np.sin((blade+np.pi/2)/2)]
    cell.step(0.5)
    x0, y0 = cell.object_pose(i)[:2]; o = cell.object_pose(j)[:2]
    u = np.array([x0, y0]) - o; u /= np.linalg.norm(u)
    f_open = 0.5 * (g.max_opening - (w + 0.024)); f_sq = 0.5 * g.max_opening + 0.02
    dx, dy = np.array([x0, y0]) + drag * u
    segs = [seg((x0, y0, zg, yaw, f_open), 0.5), seg((x0, y0, zg, yaw, f_sq), 0.4), seg((x0, y0, zg + rise, yaw, f_sq), 0.2), seg((dx, dy, zg + rise, yaw, f_sq), 0.8)]
    ex = cell.execute((x0, y0, 0.16, yaw, f_open), segs)
    ps, pb = cell.object_pose(i), cell.object_pose(j)
    print(f"drag {drag} zg {zg} rise {rise}: opening {np.round(ex.opening_m,4)} scissors moved {np.round((ps[:2]-[x0,y0])*1e3,1)} z {ps[2]:.4f}; {other} moved {np.round((pb[:2]-o)*1e3,1)} z {pb[2]:.4f}")
    ex = cell.execute((dx, dy, zg + rise, yaw, f_sq), [seg((dx, dy, 0.18, yaw, f_sq), 0.8)])
    ps = cell.object_pose(i)
    print("   after lift scissors z", round(float(ps[2]), 4), "opening", np.round(ex.opening_m, 4))
