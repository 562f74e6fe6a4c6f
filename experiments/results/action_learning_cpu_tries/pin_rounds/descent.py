"""Grasps by diagnosed cause, and whether the descent stopped more than 10 mm above where it
stops over a free tray (descent_diag.patch logs the gripper's height at the end of the descent,
`descent_z`, and the commanded height, `descent_z_free`; free, it ends about 5 mm above the
command). usage: descent.py LOG..."""
import collections, json, sys

for f in sys.argv[1:]:
    n = collections.Counter()
    for e in map(json.loads, open(f)):
        for a in e["attempts"]:
            i = a["info"]
            if "descent_z" in i:
                n[(a["cause"] or "held", i["descent_z"] - i["descent_z_free"] > 0.01)] += 1
    print(f)
    for cause in sorted({c for c, _ in n}):
        print(f"  {cause:12s} grasps {n[(cause, False)] + n[(cause, True)]:3d}, descent stopped high {n[(cause, True)]:3d}")
