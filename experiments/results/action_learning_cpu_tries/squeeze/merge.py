"""Merge classes.py's logs (disjoint class sets) into one log in episode order.
usage: python merge.py OUT.jsonl IN.jsonl IN.jsonl ..."""
import json
import sys

eps = [json.loads(line) for p in sys.argv[2:] for line in open(p) if line.strip()]
eps.sort(key=lambda e: e["episode"])
assert len({e["episode"] for e in eps}) == len(eps), "episodes repeat across the inputs"
with open(sys.argv[1], "w") as f:
    f.writelines(json.dumps(e) + "\n" for e in eps)
print(len(eps), "episodes")
