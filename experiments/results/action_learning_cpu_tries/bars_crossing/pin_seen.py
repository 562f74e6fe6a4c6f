"""At each grasp planned with the slip correction (pin_seen_diag.patch logs): was a neighbour
resting on the target (ground truth, info.on_top), did the pin test see one (info.pin_seen),
and did the grasp hold. usage: pin_seen.py LOG..."""
import json, sys

for f in sys.argv[1:]:
    n = {}
    for e in map(json.loads, open(f)):
        for a in e["attempts"]:
            i = a["info"]
            if "grasp" not in a["action"] or "slip" not in a["corrections"] or "on_top" not in i:
                continue
            key = (bool(i["on_top"]), i["pin_seen"] is not None)
            held, tot = n.get(key, (0, 0))
            n[key] = (held + a["verified"], tot + 1)
    print(f)
    for (pinned, seen), (held, tot) in sorted(n.items()):
        print(f"  pinned {pinned!s:5} seen {seen!s:5}: {tot:3} grasps, held {held}")
