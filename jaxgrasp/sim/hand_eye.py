"""Simulated hand-eye calibration captures: a planar grid target seen by the eye-in-hand camera
from many arm poses (paper A's eye-in-hand calibration, done here the way a lab does it, with
the camera model of ``jaxgrasp.perception`` standing in for a real detector of the grid)."""

from __future__ import annotations

import numpy as np

import jaxgrasp as jg
from jaxgrasp.kinematics.chain import DHChain


def grid_points(cols: int = 9, rows: int = 7, pitch_m: float = 0.04) -> np.ndarray:
    """(cols * rows, 3) corners of a planar grid target, centred, z = 0 [m]."""
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * pitch_m
    return np.c_[g - g.mean(0), np.zeros(len(g))]


def captures(
    chain: DHChain,
    T_flange_cam: np.ndarray,
    camera,
    q_center: np.ndarray,
    T_base_target: np.ndarray,
    *,
    n_poses: int = 20,
    joint_sd_rad: float = 0.3,
    noise_px: float = 0.2,
    seed: int = 0,
    max_tries: int = 10_000,
):
    """(T_base_flange (N, 4, 4), T_cam_target (N, 4, 4)): random arm poses around q_center
    (within the joint limits) from which the whole grid is in view, the grid's corners projected
    through the true mount T_flange_cam with Gaussian pixel noise, and solvePnP."""
    from jaxgrasp import perception

    rng = np.random.default_rng(seed)
    obj = grid_points()
    lo, hi = np.asarray(chain.lower, np.float64), np.asarray(chain.upper, np.float64)
    flange = chain.flange()
    A, B = [], []
    for _ in range(max_tries):  # rejection sampling of poses; each try is one small fk call
        if len(A) == n_poses:
            break
        q = np.clip(np.asarray(q_center) + rng.normal(0, joint_sd_rad, chain.n_joints), lo, hi)
        T_bf = np.asarray(jg.fk(flange, q), np.float64)
        T_ct = np.linalg.inv(T_bf @ T_flange_cam) @ T_base_target
        p_cam = obj @ T_ct[:3, :3].T + T_ct[:3, 3]
        if np.any(p_cam[:, 2] < 0.1):
            continue
        uv = camera.project(p_cam) + rng.normal(0, noise_px, (len(obj), 2))
        if np.any(uv < 0) or np.any(uv > [camera.width - 1, camera.height - 1]):
            continue
        A.append(T_bf)
        B.append(perception.target_pose_pnp(obj, uv, camera.K))
    if len(A) < n_poses:
        raise ValueError(f"only {len(A)} of {n_poses} poses see the whole target; move q_center")
    return np.array(A), np.array(B)
