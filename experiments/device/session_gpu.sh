#!/usr/bin/env bash
# One device lease for the open GPU work of issue 3: the improved 4-joint IK MLP on an H100
# (seeds from the config: 0, 1, 2; ~500 s of wall time), whose refinement now includes the
# repair start, then the trained seed-0 parameters exported to $OUT/params_seed0.msgpack so that
# experiments/ik_mlp_tail.py can examine that model's tail on the CPU (--params).
#   bash experiments/device/session_gpu.sh [--set seeds=[0] ...]     (carry [".whl"])
# (2026-12-14 this script ran the seed-0 IK run and then the kinematics benchmark; that benchmark
# is now experiments/device/bench_kinematics.sh alone.) Wheels: experiments/device/wheels_rl.sh.
set -uo pipefail
nvidia-smi --query-gpu=name --format=csv,noheader | head -1
bash experiments/device/ik_mlp_gpu.sh configs/ik_mlp_improved.yaml "$@"
PYTHONPATH=/tmp/site:$PWD python3 experiments/ik_mlp_tail.py configs/ik_mlp_improved.yaml \
  /tmp/ik_mlp_tail.json --ckpt /tmp/ik_mlp_improved/checkpoints \
  --save-params "${OUT:-out}/params_seed0.msgpack" --export-only
