"""MuJoCo / MJX side of jaxgrasp: models generated from DH chains (scenes and grasp trials build
on these). Importing this package loads MuJoCo; ``jaxgrasp.kinematics`` never does."""

from jaxgrasp.sim.kinematics import mj_site_poses, mjx_site_poses
from jaxgrasp.sim.mjcf import dh_pre_post, load_model, to_mjcf

__all__ = ["dh_pre_post", "load_model", "mj_site_poses", "mjx_site_poses", "to_mjcf"]
