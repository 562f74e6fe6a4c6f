import json, numpy as np, collections, sys
eps=[json.loads(l) for l in open(sys.argv[1])]
print(sys.argv[1], "success", sum(e["success"] for e in eps), "/", len(eps))
rows=collections.defaultdict(list)
for e in eps:
    for a in e['attempts']:
        if not a['action'].endswith('grasp'): continue
        i=a['info']; d=i.get('diag') or {}
        off=1000*np.hypot(i['truth_xy'][0]-i['planned_xy'][0], i['truth_xy'][1]-i['planned_xy'][1])
        rows[(a['cause'], 'slip' in a['corrections'])].append((d.get('pick_tier'), d.get('pick_hits'), d.get('pick_dist_centroid_mm'), d.get('centroid_grasp'), off))
for k,v in rows.items():
    tiers=collections.Counter(x[0] for x in v); cg=collections.Counter(x[3] for x in v)
    dc=[x[2] for x in v if x[2] is not None]; offs=[x[4] for x in v]
    print(k, len(v), "tiers", dict(tiers), "centroid grasp made", dict(cg), "pick-centroid dist med mm", np.round(np.median(dc),1) if dc else None, "truth offset med mm", np.round(np.median(offs),1), "hits>0", sum((x[1] or 0)>0 for x in v))
