#!/usr/bin/env bash
# The project's GPU measurements, on any machine with a CUDA GPU, in one go: the kinematics
# benchmark with its anchors and the IK bar, the kernels' timing breakdowns, the grasp
# benchmark, K IK-MLP trainings at once, device scaling, the RL cell's env steps/s, the
# improved IK MLP runs and the RL baseline. Each step writes into OUT (default out/gpu); a step
# that fails is reported and the next one runs.
#
#   python3 -m venv .venv && . .venv/bin/activate
#   pip install -c constraints.txt -e . "jax[cuda12]==0.10.2"   # or the jax your CUDA needs
#   pip install torch pytorch_kinematics                        # optional anchor
#   bash experiments/gpu.sh [OUT]
#
# A machine without PyPI: `pip download` the same on one that has it, carry the folder over and
# install with `pip install --no-index --find-links WHEELS ...`.
set -uo pipefail
out=${1:-out/gpu}
mkdir -p "$out"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
jaxgrasp info | tee "$out/info.txt"
step() {  # step NAME COMMAND...: run, log to OUT/NAME.log, go on if it fails
  local name=$1
  shift
  echo "== $name: $*"
  "$@" 2>&1 | tee "$out/$name.log"
  local rc=${PIPESTATUS[0]}
  [ "$rc" -eq 0 ] || echo "!! $name failed with status $rc (log: $out/$name.log)"
}
step bench_kinematics jaxgrasp bench kinematics --ik-success 10000 --no-progress \
  --out "$out/bench_kinematics.json"
# the Panda and UR5 URDFs as general chains (needs example-robot-data: pip install -e ".[test]")
step bench_robot_files bash experiments/bench_robot_files.sh "$out/bench_robot_files" \
  --fk-batches 1e3,1e5,1e7 --ik-batches 1e3,1e4,1e5 --mjx-max-batch 1e6
step fk_breakdown jaxgrasp bench fk-breakdown --out "$out/fk_breakdown.json"
step fk_pallas_scalar jaxgrasp bench fk-pallas --qload scalar --out "$out/fk_pallas_scalar.json"
step fk_pallas_tile jaxgrasp bench fk-pallas --qload tile --out "$out/fk_pallas_tile.json"
step bench_grasp jaxgrasp bench grasp --trial-batch 8192 --out "$out/bench_grasp.json"
step grasp_breakdown jaxgrasp bench grasp-breakdown --out "$out/grasp_breakdown.json"
step bench_train_many jaxgrasp bench train-many --no-progress --out "$out/bench_train_many.json"
step bench_scaling jaxgrasp bench scaling --devices 1,2,4,8 --no-progress \
  --out "$out/bench_scaling.json"  # device counts beyond the machine's GPUs are reported, skipped
step bench_rl_env jaxgrasp bench rl-env --num-envs 2048,8192,32768 --no-progress \
  --out "$out/bench_rl_env.json"
# the previous cell (cylinders as convex mesh prisms, 24 pairs per group) on the same machine
step bench_rl_env_mesh jaxgrasp bench rl-env --num-envs 8192 --no-progress \
  --physics cylinders=mesh --physics max_geom_pairs=24 --out "$out/bench_rl_env_mesh.json"
for cfg in ik_mlp_improved ik_mlp_6joint_improved; do
  step "$cfg" jaxgrasp reproduce ik-mlp --config "configs/$cfg.yaml" --no-progress --out "$out/$cfg"
done
# resumes from its checkpoints in the same folder when run again
step action_learning_rl jaxgrasp reproduce action-learning-rl --no-progress \
  --out "$out/action_learning_rl"
