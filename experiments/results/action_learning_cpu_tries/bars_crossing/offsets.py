import json, sys, numpy as np
for f in sys.argv[1:]:
    eps = [json.loads(l) for l in open(f)]
    rows = []
    for e in eps:
        if e["label"] != "scissors": continue
        for a in e["attempts"]:
            if "grasp" not in a["action"] or "slip" not in a["corrections"]: continue
            i = a["info"]
            off = np.hypot(*(np.array(i["planned_xy"]) - i["truth_xy"])) * 1e3
            rows.append((off, a["verified"], a["cause"]))
    o = np.array([r[0] for r in rows]); v = np.array([r[1] for r in rows])
    print(f, "slip-corr grasps", len(rows), "held", v.sum(), "median off held", np.median(o[v]) if v.any() else None,
          "slipped", np.median(o[~v]), "share off<8mm", np.mean(o < 8), "held rate off<8", v[o < 8].mean(), "off>=8", v[o >= 8].mean())
    import collections; print(collections.Counter(r[2] for r in rows if not r[1]))
