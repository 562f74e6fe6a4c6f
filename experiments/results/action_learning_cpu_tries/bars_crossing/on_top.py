"""Held rate of scissors grasps with and without a neighbour resting on the scissors at the
moment of the grasp (info.on_top of v3_diag_on_top.patch). usage: on_top.py LOG"""
import json, sys
import numpy as np

rows = []
for e in map(json.loads, open(sys.argv[1])):
    for a in e["attempts"]:
        if "grasp" not in a["action"]:
            continue
        i = a["info"]
        off = np.hypot(*(np.array(i["planned_xy"]) - i["truth_xy"])) * 1e3
        rows.append((off, a["verified"], i["on_top"] > 0))
r = np.array(rows, float)
for name, sel in (("all grasps", r[:, 0] >= 0), ("within 8 mm of the crossing", r[:, 0] < 8)):
    q = r[sel]
    pin = q[:, 2] > 0
    print(f"{name}: {len(q)}, pinned {pin.mean():.2f}, held pinned {q[pin, 1].mean():.2f} "
          f"({int(q[pin, 1].sum())}/{int(pin.sum())}), held free {q[~pin, 1].mean():.2f} "
          f"({int(q[~pin, 1].sum())}/{int((~pin).sum())})")
