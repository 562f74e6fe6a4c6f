#!/usr/bin/env bash
# `jaxgrasp bench kinematics` on robot files: the Panda and UR5 URDFs of example-robot-data (the
# test extra installs it) as general serial chains, with pytorch_kinematics loading the same
# files, and the UR5e's DH table (the DH fast path) for comparison.
#   bash experiments/bench_robot_files.sh OUT_DIR [extra bench options, e.g. --fk-batches 1e3,1e7]
# Needs `pip install torch pytorch_kinematics` for the anchor (the run goes on without it).
set -euo pipefail
out=$(mkdir -p "${1:?usage: bench_robot_files.sh OUT_DIR [options]}" && cd "$1" && pwd)
shift
robots=$(python -c "import importlib.metadata as m; print(m.distribution('example-robot-data')
.locate_file('cmeel.prefix/share/example-robot-data/robots'))")
# CPU defaults: batches a 2-core machine measures in minutes; MJX's kinematics of a robot file
# on a CPU take seconds per thousand poses, so MJX is measured at 1e3 only.
defaults=(--fk-batches 1e3,1e4,1e5 --ik-batches 1e3,1e4 --mjx-max-batch 1e3 --no-progress)
cd "$robots"  # relative robot paths: the JSON names the file, not this machine's folders
bench() {  # NAME, then the bench options; MJX's import notes and the output path are left out
  local name=$1
  shift
  jaxgrasp bench kinematics "$@" "${defaults[@]}" "${extra[@]}" --out "$out/$name.json" |
    sed -e '/^Failed to import/d' -e '/^wrote /d' > "$out/$name.md"
}
extra=("$@")
bench panda_urdf --robot panda_description/urdf/panda.urdf --tip panda_hand
bench ur5_urdf --robot ur_description/urdf/ur5_robot.urdf --tip tool0
bench ur5e_dh --robot ur5e
