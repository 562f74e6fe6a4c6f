"""One condition of the action-learning reproduction on the episodes whose target is one of
CLASSES (their labels from the committed log: the same seeds give the same scenes), in episode
order, one memory, resumable; config overrides from $SETS. The memory is per class, so two
processes on disjoint class sets give, merged (merge.py), the full run on two cores.
usage (repository root):
  SETS="world.slip_squeeze_gain=2" python classes.py MODE LIMIT OUT.jsonl CLASS,CLASS,..."""
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
from jaxgrasp.learning import action_learning as al

mode, limit, out, classes = sys.argv[1], int(sys.argv[2]), sys.argv[3], set(sys.argv[4].split(","))
base = "experiments/results/action_learning_cpu/episodes_al_limit3.jsonl"
eps = [e["episode"] for e in map(json.loads, open(base)) if e["label"] in classes]
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, os.environ.get("SETS", "").split())
done = []
if os.path.exists(out):
    for line in open(out):
        try:
            done.append(json.loads(line))
        except json.JSONDecodeError:  # cut by a kill: run that episode again
            break
memory = al.Memory()
for ep in done:
    for a in ep["attempts"]:
        memory.record(al.Attempt(**a))
world, w = ex._world(cfg), al.weight_vector(cfg.weights or None)
with open(out, "w") as f:
    f.writelines(json.dumps(ep) + "\n" for ep in done)
with open(out, "a") as f:
    for i in eps[len(done):]:
        rec = ex._play(world, cfg, i, mode, limit, memory, w)
        assert rec["label"] in classes, (i, rec["label"])
        f.write(json.dumps(ex.common._plain(rec)) + "\n")
        f.flush()
        print(i, rec["label"], rec["success"], flush=True)
world.cell.close()
