import sys, os
os.environ.setdefault("MUJOCO_GL", "egl")
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import action_learning as ex
cfg = config_lib.load("configs/action_learning.yaml", ex.Config, [])
ex.run_condition(cfg, "al", int(sys.argv[1]), sys.argv[2])
