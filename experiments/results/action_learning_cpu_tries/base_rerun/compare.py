"""The base code's runs of this folder (this session's machine) against the committed runs (the
code unchanged, another machine) and against the sixteenth session's seen08 options: success on
the episodes both logs have, won / lost, exact McNemar p, per class (this / other / n), Wilson
95% intervals. usage (repository root):
  python experiments/results/action_learning_cpu_tries/base_rerun/compare.py"""
import collections
import json
from math import comb, sqrt

D = "experiments/results/action_learning_cpu_tries/"


def load(path):
    return {e["episode"]: e for e in map(json.loads, open(D + path))}


def mcnemar(b, c):
    n, k = b + c, min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n) if n else 1.0


def wilson(k, n, z=1.96):
    p, d = k / n, 1 + z * z / n
    c, h = (p + z * z / (2 * n)) / d, z * sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


runs = {3: "base_rerun/episodes_al_limit3.jsonl", 2: "base_rerun/episodes_al_limit2.jsonl"}
others = {
    3: [("committed", "../action_learning_cpu/episodes_al_limit3.jsonl"),
        ("seen08", "turn_classes/episodes_seen08_al_limit3.jsonl")],
    2: [("committed", "../action_learning_cpu/episodes_al_limit2.jsonl"),
        ("seen08", "turn_classes/episodes_seen08_al_limit2.jsonl")],
}
for lim, path in runs.items():
    base = load(path)
    k = sum(e["success"] for e in base.values())
    lo, hi = wilson(k, len(base))
    print(f"limit {lim}: base code here {k} of {len(base)} ({k / len(base):.3f}; 95% CI {lo:.3f}-{hi:.3f})")
    for name, p in others[lim]:
        old = load(p)
        ids = sorted(set(base) & set(old))
        won = sum(base[i]["success"] and not old[i]["success"] for i in ids)
        lost = sum(old[i]["success"] and not base[i]["success"] for i in ids)
        cls = collections.defaultdict(lambda: [0, 0, 0])
        for i in ids:
            c = cls[base[i]["label"]]
            c[0] += base[i]["success"]; c[1] += old[i]["success"]; c[2] += 1
        kb, ko = sum(base[i]["success"] for i in ids), sum(old[i]["success"] for i in ids)
        print(f"  vs {name} on {len(ids)}: base {kb} ({kb / len(ids):.3f}), {name} {ko}"
              f" ({ko / len(ids):.3f}); base won {won}, lost {lost}, McNemar p {mcnemar(won, lost):.2f}")
        print("   ", {k: tuple(v) for k, v in sorted(cls.items())})
