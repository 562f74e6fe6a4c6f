"""One object alone in the tray, grasped across its footprint's x axis at offsets along it from
its origin (for scissors: along the blades' bisector from the crossing, the centre of mass),
six yaws each, the pads' centre at Z_PAD, lifted, carried into the bin and released, for each
squeeze gain (``ClutterCell.execute(squeeze_gain=...)``); prints the grasps that reach the bin.
usage (repository root): python offsets.py CLASS Z_PAD GAIN [GAIN ...]   (offsets_gain.txt)"""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np

from jaxgrasp.sim import clutter

cls, z_pad, gains = sys.argv[1], float(sys.argv[2]), [float(a) for a in sys.argv[3:]]
cell = clutter.ClutterCell()
res = 0.0005
mask = clutter.CLASSES[cls].footprint_mask(res, 256)  # origin at (128, 128)
g = cell.gripper
i = cell.class_index(cls)
seg = clutter.Segment
bx, by = cell.cfg.bin_center
yaws = (0.4, -2.0, 1.3, 2.5, -0.7, -1.4)
for gain in gains:
    row = []
    for s in (0.0, 0.01, -0.01, 0.015, -0.015, 0.02, -0.02, 0.025, -0.025):
        ys = np.nonzero(mask[:, int(round(128 + s / res))])[0]
        if len(ys) == 0:
            row.append("-")
            continue
        w = (np.ptp(ys) + 1) * res  # the footprint's extent across the jaws there
        f_open = 0.5 * (g.max_opening - (w + 0.024))
        f_sq = 0.5 * g.max_opening + 0.02
        held = 0
        for yaw in yaws:
            cell.place({cls: (0.38, 0.0, yaw)})
            x0, y0 = cell.object_pose(i)[:2]
            x, y = x0 + s * np.cos(yaw), y0 + s * np.sin(yaw)
            cell.execute(
                (x, y, 0.16, yaw, f_open),
                [
                    seg((x, y, z_pad, yaw, f_open), 0.5),
                    seg((x, y, z_pad, yaw, f_sq), 0.4),
                    seg((x, y, 0.18, yaw, f_sq), 0.8),
                    seg((bx, by, 0.18, yaw, f_sq), 1.3),
                    seg((bx, by, 0.1, yaw, 0.0), 0.3),
                ],
                squeeze_gain=gain,
            )
            held += cell.in_bin(i)
        row.append(f"{s * 1000:+.0f}mm:{held}/{len(yaws)}")
    print(cls, "gain", gain, " ".join(row), flush=True)
cell.close()
