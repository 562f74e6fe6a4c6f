#!/usr/bin/env bash
# The device wheels for the IK MLP and RL runs together (ik_mlp_gpu.sh, rl_baseline.sh), on top of
# ../shared/device/wheels.sh: brax and the checkpoint stack, and two slimmed wheels so that the
# tree that travels stays under 64 MiB: mujoco_mjx without its test_data (6.5 MB) and
# matplotlib without its sample data and non-DejaVu-Sans fonts (matplotlib then warns that
# STIX / cm fonts fall back to DejaVu Sans; the plots are unchanged). Run from the repository
# root after wheels.sh:
#   bash experiments/device/wheels_rl.sh
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
dl() {
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
    --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    --platform manylinux1_x86_64 -d .whl "$@" 2>&1 | grep -v '^WARNING' || true
}
dl optax==0.2.9 orbax-checkpoint==0.12.13 tensorstore==0.1.87 aiofiles humanize \
  prometheus-client protobuf psutil simplejson brax==0.14.2 jaxopt==0.8.5 ml_collections==1.1.0
# not needed by these runs (the kinematics benchmark's anchors, optional imports; mujoco_studio,
# 8.7 MB, is MuJoCo's viewer and Filament renderer: nothing on the device renders, and
# `import mujoco` and the MJX cell load without it)
rm -f .whl/mujoco_studio-* .whl/pytorch_kinematics-* .whl/arm_pytorch_utilities-* .whl/pytorch_seed-* .whl/lxml-* \
  .whl/uvloop-* .whl/pillow-* .whl/pyopengl-* .whl/tensorboardx-*
python3 - <<'PY'
import glob, zipfile, os

def slim(pattern, drop):
    for path in glob.glob(os.path.join(".whl", pattern)):
        tmp = path + ".tmp"
        with zipfile.ZipFile(path) as zi, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zo:
            for info in zi.infolist():
                if drop(info.filename):
                    continue
                data = zi.read(info.filename)
                if info.filename.endswith(".dist-info/RECORD"):
                    keep = [l for l in data.split(b"\n") if not drop(l.split(b",")[0].decode())]
                    data = b"\n".join(keep)
                zo.writestr(info, data)
        os.replace(tmp, path)

slim("mujoco_mjx-*.whl", lambda f: f.startswith("mujoco/mjx/test_data/"))

def mpl_drop(f):
    d = "matplotlib/mpl-data/"
    if f.startswith((d + "sample_data/", d + "fonts/afm/", d + "fonts/pdfcorefonts/")):
        return True
    if f.startswith(d + "fonts/ttf/"):
        name = f.rsplit("/", 1)[-1]
        return not ((name.startswith("DejaVuSans") and "Mono" not in name)
                    or name.startswith("LastResort"))
    return False

slim("matplotlib-*.whl", mpl_drop)
PY
du -sh .whl
