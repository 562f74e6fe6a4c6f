"""Assemble full 500-episode logs of the run with the thin-target squeeze: the thin classes'
episodes from this folder's per-class logs (classes.py), the other classes' from the committed
logs, which their episodes reproduce attempt for attempt (the option never applies to a class
standing 15 mm or more high, and the memory is per class: check_al3_screwdriver.jsonl and
../thin_squeeze_stereo_top/NOTE.md). Run from the repository root, before the committed logs
are replaced, once every per-class log is complete (they were removed after the merge: their episodes are
the thin classes' in the committed logs):
  python experiments/results/action_learning_cpu_tries/thin_squeeze/assemble.py OUT_DIR"""
import glob
import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
committed = "experiments/results/action_learning_cpu"
THIN = {"scissors", "wrench", "pliers", "ring"}
out = sys.argv[1]
os.makedirs(out, exist_ok=True)
for tag, name in (("al3", "al_limit3"), ("al2", "al_limit2"), ("refined3", "refined_limit3")):
    thin = [json.loads(x) for p in sorted(glob.glob(f"{here}/thin_{tag}_*.jsonl")) for x in open(p)]
    base = [json.loads(x) for x in open(f"{committed}/episodes_{name}.jsonl")]
    assert {e["label"] for e in thin} == THIN, (tag, {e["label"] for e in thin})
    eps = thin + [e for e in base if e["label"] not in THIN]
    eps.sort(key=lambda e: e["episode"])
    assert [e["episode"] for e in eps] == list(range(len(base))), f"{tag}: episodes missing"
    with open(f"{out}/episodes_{name}.jsonl", "w") as f:
        f.writelines(json.dumps(e) + "\n" for e in eps)
    print(name, len(eps), "episodes,", sum(e["success"] for e in eps), "successes")
