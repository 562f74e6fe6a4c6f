"""AL at one cycle limit on the episodes (of the committed base log) whose target is in CLASSES,
in episode order, one memory; writes JSON lines to OUT. usage: subset.py OUT LIMIT CLASS,CLASS [MAXEP]"""
import json, sys, os, dataclasses
os.environ.setdefault("MUJOCO_GL", "egl")
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
from jaxgrasp.learning import action_learning as al
out, limit, classes = sys.argv[1], int(sys.argv[2]), set(sys.argv[3].split(","))
maxep = int(sys.argv[4]) if len(sys.argv) > 4 else 500
base = [json.loads(l) for l in open("experiments/results/action_learning_cpu/episodes_al_limit3.jsonl")]
eps = [e["episode"] for e in base if e["label"] in classes and e["episode"] < maxep]
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, os.environ.get("SETS", "").split())
world = ex._world(cfg); memory = al.Memory(); w = al.weight_vector(None)
with open(out, "w") as f:
    for i in eps:
        rec = ex._play(world, cfg, i, "al", limit, memory, w)
        f.write(json.dumps(ex.common._plain(rec)) + "\n"); f.flush()
        print(i, rec["label"], rec["success"], flush=True)
