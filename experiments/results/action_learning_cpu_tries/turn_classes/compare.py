"""This folder's runs against the committed ones and the fifteenth session's turned grasps, on
the episodes both have: success, won / lost, exact McNemar p, per class.
usage (repository root): python experiments/results/action_learning_cpu_tries/turn_classes/compare.py"""
import collections
import json
from math import comb

D = "experiments/results/action_learning_cpu_tries/"


def load(path):
    return {e["episode"]: e for e in map(json.loads, open(D + path))}


def mcnemar(b, c):
    n, k = b + c, min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n) if n else 1.0


for lim, turns3 in ((3, "balanced_turns/episodes_turns3_al_limit3.jsonl"),
                    (2, "balanced_turns/episodes_turns3_al_limit2_first274.jsonl")):
    new = load(f"turn_classes/episodes_seen08_al_limit{lim}.jsonl")
    for name, path in (("committed", f"../action_learning_cpu/episodes_al_limit{lim}.jsonl"),
                       ("turns3", turns3)):
        old = load(path)
        ids = sorted(set(new) & set(old))
        won = sum(new[i]["success"] and not old[i]["success"] for i in ids)
        lost = sum(old[i]["success"] and not new[i]["success"] for i in ids)
        cls = collections.defaultdict(lambda: [0, 0, 0])
        for i in ids:
            c = cls[new[i]["label"]]
            c[0] += new[i]["success"]; c[1] += old[i]["success"]; c[2] += 1
        print(f"limit {lim}: {len(ids)} episodes, seen08 {sum(new[i]['success'] for i in ids)}"
              f" ({sum(new[i]['success'] for i in ids) / len(ids):.3f}) against {name}"
              f" {sum(old[i]['success'] for i in ids)}; won {won}, lost {lost},"
              f" McNemar p {mcnemar(won, lost):.2f}")
        print("   ", {k: tuple(v) for k, v in sorted(cls.items())})
