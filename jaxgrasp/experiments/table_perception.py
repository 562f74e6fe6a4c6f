"""Paper B's cell seeing its table: an object at a known pose, rendered by the overhead camera
with other objects about it under the detection datasets' randomisation, found by a learned
detector and located on the table from its outline.

The located pose is the outline's centroid carried through the camera that took the image (a
calibrated cell knows it) to the horizontal plane of the object's top face, and the yaw of the
outline's longer side (``perception.long_side_angle``; for a square footprint, modulo pi / 2).
The plane suits GrabCut's outlines, which keep the lit top face and little of the shaded sides:
on paper B's four objects up to 0.1 m off the table centre their centroids put back at the top
face land 0.2-1.5 mm (medians per object) from the objects' centres, at three quarters of the
height 0.7-2.4 mm; the cylinder, tallest, decides it (0.16 against 2.4 mm). (MuJoCo's true
silhouettes, sides included, are best put back at three quarters of the height: 0.2-0.7 mm,
against 0.7-2.6 mm at the top face.) ``experiments/table_plane_check.py`` measures these.
A target the detector misses, or names wrong, is not found: the attempt fails for perception.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Located(NamedTuple):
    """What the camera made of n objects: pose (n, 3) x, y [m] and yaw [rad] on the table (NaN
    where not found), found (n,) bool, confidence (n,) of the detection used (0 if none)."""

    pose: np.ndarray
    found: np.ndarray
    confidence: np.ndarray


class TablePerception:
    """Render, detect and locate objects of a table scene.

    Args:
      detector: a ``Detector`` whose masks outline the objects (``LearnedDetector(...,
        masks="grabcut")``; a box-shaped mask gives the box's centre and axis).
      scene: a table scene of ``detection_data.SCENES`` (paper B: "table-b").
      others: further objects of the catalogue placed at random around the target.
      randomisation: ``detection_data.Randomisation`` of colours, lights, camera and noise
        (default: the training one).
    """

    def __init__(self, detector, *, scene: str = "table-b", others: int = 3, randomisation=None):
        from jaxgrasp.sim import detection_data as dd

        if scene not in dd.SCENES or scene == "tray":
            raise ValueError(f"scene must be a table scene of detection_data.SCENES, got {scene!r}")
        if int(others) < 0:
            raise ValueError(f"others must be >= 0, got {others}")
        self.detector, self.others = detector, int(others)
        self.randomisation = dd.TRAINING if randomisation is None else randomisation
        self.renderer = dd.SCENES[scene]()
        self._plane_m = {o.name: 2.0 * o.half_height for o in self.renderer.objects}

    def locate(self, name: str, poses: np.ndarray, rng: np.random.Generator) -> Located:
        """One image per true pose (n, 3) of object ``name``; where the detector puts it."""
        from jaxgrasp.perception import long_side_angle, shape_moments

        if name not in self._plane_m:
            raise ValueError(f"name must be an object of the scene {sorted(self._plane_m)}, got "
                             f"{name!r}")  # fmt: skip
        poses = np.asarray(poses, np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or not np.all(np.isfinite(poses)):
            raise ValueError(f"poses must be finite (n, 3) x, y, yaw, got shape {poses.shape}")
        n = len(poses)
        seen, found, conf = np.full((n, 3), np.nan), np.zeros(n, bool), np.zeros(n)
        for i, pose in enumerate(poses):  # one rendered scene per attempt (the boundary)
            view = self.renderer.view(rng, self.randomisation, {name: pose}, self.others)
            mine = [d for d in self.detector.detect(view.rgb) if d.label == name]
            if not mine:
                continue
            best = max(mine, key=lambda d: d.confidence)
            mask = best.mask.astype(np.uint8)
            centre = np.asarray(shape_moments(mask).centroid)
            a = long_side_angle(mask)
            z = self._plane_m[name]
            p0 = view.camera.table_point(centre, z)
            p1 = view.camera.table_point(centre + [np.cos(a), np.sin(a)], z)
            seen[i] = [p0[0], p0[1], np.arctan2(p1[1] - p0[1], p1[0] - p0[0])]
            found[i], conf[i] = True, best.confidence
        return Located(seen, found, conf)

    def close(self) -> None:
        self.renderer.close()
