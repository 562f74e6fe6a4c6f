"""Pair the two seed-1 logs (the squeeze on: episodes_al_limit3.jsonl; off: off_al_limit3.jsonl)
on the episodes both have: success, episodes won / lost, exact McNemar p, per class.
usage (repository root): python experiments/results/action_learning_cpu_tries/thin_squeeze_seed1/pair.py"""
import collections
import json
import os
from math import comb

here = os.path.dirname(os.path.abspath(__file__))
on = {e["episode"]: e for e in map(json.loads, open(f"{here}/episodes_al_limit3.jsonl"))}
off = {e["episode"]: e for e in map(json.loads, open(f"{here}/off_al_limit3.jsonl"))}
both = sorted(set(on) & set(off))
won = sum(on[i]["success"] and not off[i]["success"] for i in both)
lost = sum(off[i]["success"] and not on[i]["success"] for i in both)
n, k = won + lost, min(won, lost)
p = min(1.0, 2 * sum(comb(n, j) for j in range(k + 1)) / 2**n) if n else 1.0
s_on, s_off = (sum(d[i]["success"] for i in both) for d in (on, off))
print(f"{len(both)} episodes: on {s_on} ({s_on / len(both):.3f}), off {s_off} "
      f"({s_off / len(both):.3f}); won {won}, lost {lost}, McNemar p {p:.2g}")
by = collections.defaultdict(lambda: [0, 0, 0])
for i in both:
    r = by[on[i]["label"]]
    r[0] += 1
    r[1] += on[i]["success"]
    r[2] += off[i]["success"]
print("per class (n, on, off):", dict(sorted(by.items())))
