"""MuJoCo / MJX side of jaxgrasp: models generated from DH chains (scenes and grasp trials build
on these). Importing this package loads MuJoCo; ``jaxgrasp.kinematics`` never does.

Offscreen rendering needs an OpenGL backend chosen before MuJoCo is imported: without a display
we default MUJOCO_GL to "egl" (Debian: apt-get install libegl1 libegl-mesa0)."""

import ctypes.util
import os

if (
    "MUJOCO_GL" not in os.environ
    and not os.environ.get("DISPLAY")
    and ctypes.util.find_library("EGL")  # without libEGL, MuJoCo's EGL import fails outright
):
    os.environ["MUJOCO_GL"] = "egl"

from jaxgrasp.sim.kinematics import mj_site_poses, mjx_site_poses  # noqa: E402
from jaxgrasp.sim.mjcf import dh_pre_post, load_model, to_mjcf  # noqa: E402

__all__ = ["dh_pre_post", "load_model", "mj_site_poses", "mjx_site_poses", "to_mjcf"]
