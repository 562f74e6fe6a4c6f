"""The 500-episode limit-3 log with the squeeze gain at 1.5: the four thin classes' episodes of
this folder (al3_*.jsonl) and the other six classes' from the committed log, which the gain
cannot change (it applies to thin targets only, and the memory is per class).
usage (repository root): python experiments/results/action_learning_cpu_tries/thin_squeeze_gain15/assemble.py"""
import glob
import json
import os

here = os.path.dirname(os.path.abspath(__file__))
thin = {}
for path in glob.glob(f"{here}/al3_*.jsonl"):
    for e in map(json.loads, open(path)):
        thin[e["episode"]] = e
base = "experiments/results/action_learning_cpu/episodes_al_limit3.jsonl"
out = []
for e in map(json.loads, open(base)):
    if e["label"] in ("scissors", "wrench", "pliers", "ring"):
        assert thin[e["episode"]]["label"] == e["label"], e["episode"]
        out.append(thin.pop(e["episode"]))
    else:
        out.append(e)
assert not thin, sorted(thin)
with open(f"{here}/episodes_al_limit3.jsonl", "w") as f:
    f.writelines(json.dumps(e) + "\n" for e in out)
print(len(out), "episodes,", sum(e["success"] for e in out), "successes")
