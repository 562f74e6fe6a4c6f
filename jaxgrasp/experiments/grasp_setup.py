"""What the grasp reproductions (lfd-grasp, grasp-quality, lfd-graspnet) share: the settings of
the perception noise, the antipodal scorer and the gripper, the scorer's grasp at a perceived
pose, and a filmed trial for their reports."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class NoiseConfig:
    """Perception noise on the object pose: position sd [m], yaw sd [deg]."""

    position_m: float = 0.0013  # our eye-in-hand-localization mean error (1.3 mm)
    yaw_deg: float = 0.35


@dataclasses.dataclass(frozen=True)
class ScorerConfig:
    """Settings of jg.grasp.antipodal_grasps (friction, pad length [m], contour samples)."""

    mu: float = 0.8  # the pads' friction as the scorer assumes it
    pad_length: float = 0.024
    n_samples: int = 96


@dataclasses.dataclass(frozen=True)
class GripperConfig:
    """The parallel jaw: largest opening [m], finger position gain, pad friction."""

    max_opening: float = 0.10
    finger_kp: float = 300.0
    friction: float = 1.0

    def build(self):
        """The simulated gripper (``jaxgrasp.sim.grasp_trials.Gripper``) of these settings."""
        from jaxgrasp.sim import grasp_trials as G

        return G.Gripper(
            max_opening=self.max_opening, finger_kp=self.finger_kp, friction=self.friction
        )


def film_trial(obj, grasp, pose, gripper, friction: float, out: Path, name: str) -> list[str]:
    """One grasp trial of ``obj`` (a ``grasp_trials.TrialObject``) filmed in MuJoCo:
    ``name``.gif (approach, close, lift, shake, hold) and ``name``.png (the held object)."""
    from jaxgrasp.sim import grasp_trials as G
    from jaxgrasp.sim import media

    trials = G.GraspTrials(obj, gripper=gripper, friction=friction)
    grey, steel = (0.8, 0.8, 0.76, 1.0), (0.35, 0.37, 0.4, 1.0)
    media.paint(trials.mj_model, {"floor": grey, "palm": steel, "pad_l": steel, "pad_r": steel,
                                  "object": (0.9, 0.45, 0.1, 1.0)})  # fmt: skip
    media.brighten(trials.mj_model)  # a physics-only model: no lights of its own
    cam = media.OverviewCamera(
        trials.mj_model, (float(pose[0]), float(pose[1]), 0.09), distance=0.4, elevation=-20.0
    )
    try:
        frames = trials.film(pose, grasp, cam, every=8)
    finally:
        cam.close()
    hold = frames[int(0.8 * (len(frames) - 1))]
    return [media.save_gif(out / f"{name}.gif", frames), media.save_png(out / f"{name}.png", hold)]


def scorer_grasps(obj, seen, scorer: ScorerConfig, gripper: GripperConfig):
    """The analytic scorer's top grasp on ``obj``'s silhouette at each perceived pose ``seen``
    (n, 3) (x, y [m], yaw [rad]): (grasps (n, 4) x, y [m], gripper yaw [rad], opening [m],
    zeros where none; found (n,) bool; score (n,))."""
    import jax.numpy as jnp

    import jaxgrasp as jg

    fp = obj.footprint()
    c, s = np.cos(seen[:, 2]), np.sin(seen[:, 2])
    R = np.stack([np.c_[c, -s], np.c_[s, c]], axis=1)  # (n, 2, 2)
    silhouettes = np.einsum("nij,mj->nmi", R, fp) + seen[:, None, :2]
    g = jg.grasp.antipodal_grasps(
        jnp.asarray(silhouettes, jnp.float32),
        mu=scorer.mu,
        gripper_width=gripper.max_opening - 0.01,  # leave 5 mm of clearance per side
        pad_length=scorer.pad_length,
        top_k=1,
        n_samples=scorer.n_samples,
    )
    found = np.array(g.valid[:, 0])
    # jaws close along the grasp line: the gripper's y axis is the line's direction
    grasp = np.c_[np.asarray(g.center[:, 0]), np.asarray(g.angle[:, 0]) - 0.5 * np.pi,
                  np.asarray(g.width[:, 0])]  # fmt: skip
    grasp[~found] = [0.0, 0.0, 0.0, 0.0]
    return grasp, found, np.asarray(g.score[:, 0])
