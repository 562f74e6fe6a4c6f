"""Slip-corrected scissors grasps that came after a push in their cycle (pin_act_diag.patch logs:
the pin push runs after the kNN push): still pinned at the grasp (ground truth), still seen as
pinned by the replanned test, held. usage: after_push.py LOG..."""
import json, sys

for f in sys.argv[1:]:
    n = {}
    for e in map(json.loads, open(f)):
        for a in e["attempts"]:
            i = a["info"]
            if "grasp" not in a["action"] or "slip" not in a["corrections"] or "on_top" not in i:
                continue
            key = ("push" in a["action"], bool(i["on_top"]), i["pin_seen"] is not None)
            held, tot = n.get(key, (0, 0))
            n[key] = (held + a["verified"], tot + 1)
    print(f)
    for (pushed, pinned, seen), (held, tot) in sorted(n.items()):
        print(f"  after a push {pushed!s:5} pinned {pinned!s:5} seen {seen!s:5}: {tot:3}, held {held}")
