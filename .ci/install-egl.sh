#!/usr/bin/env bash
# Offscreen rendering (MuJoCo with MUJOCO_GL=egl, no display) needs the EGL libraries: install
# them with apt if they are missing. Never fails: without them the rendering tests are skipped
# (with the reason) and the rendered reproductions stop with a clear error.
if ldconfig -p 2>/dev/null | grep -q "libEGL_mesa.so.0" && ldconfig -p | grep -q "libEGL.so.1"; then
  exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo -n"; fi
if command -v apt-get >/dev/null 2>&1 &&
  { $sudo apt-get install -y -qq libegl1 libegl-mesa0 >/dev/null 2>&1 ||
    { $sudo apt-get update -qq >/dev/null 2>&1 &&
      $sudo apt-get install -y -qq libegl1 libegl-mesa0 >/dev/null 2>&1; }; }; then
  exit 0
fi
echo "warning: could not install libegl1 libegl-mesa0: rendering tests will be skipped" >&2
exit 0
