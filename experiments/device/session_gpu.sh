#!/usr/bin/env bash
# One device lease for the open GPU work of issues 2 and 3 (2026-12-14): the improved 4-joint IK
# MLP (seed 0; the all-candidates refinement), then on an H100 the kinematics benchmark (its
# targets are H100 targets), on any other card the 6-joint IK MLP config instead.
#   bash experiments/device/session_gpu.sh        (carry [".whl"])
set -uo pipefail
card=$(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)
echo "card: $card"
bash experiments/device/ik_mlp_gpu.sh configs/ik_mlp_improved.yaml --set 'seeds=[0]'
if [[ "$card" == *H100* ]]; then
  bash experiments/device/bench_kinematics.sh
else
  bash experiments/device/ik_mlp_gpu.sh configs/ik_mlp_6joint_improved.yaml --set 'seeds=[0]'
fi
