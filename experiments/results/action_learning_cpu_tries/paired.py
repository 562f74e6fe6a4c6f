"""Pair an action-learning output folder with another on the same scenes (episode i from seed
i): success of each condition on the episodes both have, episodes won only by one side, exact
McNemar p, and per-class counts.
  python paired.py NEW_DIR [OLD_DIR]   (OLD_DIR default: experiments/results/action_learning_cpu;
  for an earlier committed run, check its files out of git history into a folder first)"""

import collections
import json
import sys
from math import comb

new_dir = sys.argv[1]
old_dir = sys.argv[2] if len(sys.argv) > 2 else "experiments/results/action_learning_cpu"


def load(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


def mcnemar(b, c):
    n, k = b + c, min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n) if n else 1.0


for name in ["plain_limit3", "al_limit2", "al_limit3", "refined_limit3"]:
    try:
        new = load(f"{new_dir}/episodes_{name}.jsonl")
        old = {e["episode"]: e for e in load(f"{old_dir}/episodes_{name}.jsonl")}
    except FileNotFoundError:
        continue
    new = [e for e in new if e["episode"] in old]
    won = sum(e["success"] and not old[e["episode"]]["success"] for e in new)
    lost = sum(old[e["episode"]]["success"] and not e["success"] for e in new)
    by = collections.defaultdict(lambda: [0, 0, 0])
    for e in new:
        r = by[e["label"]]
        r[0] += 1
        r[1] += e["success"]
        r[2] += old[e["episode"]]["success"]
    n = len(new)
    print(f"{name}: {n} episodes, new {sum(e['success'] for e in new) / n:.3f}, "
          f"old {sum(old[e['episode']]['success'] for e in new) / n:.3f}, won/lost {won}/{lost}, "
          f"McNemar p {mcnemar(won, lost):.2g}")  # fmt: skip
    print("   per class (n, new, old):", {k: tuple(v) for k, v in sorted(by.items())})
