"""What the eye-in-hand camera sees: paper A's stereo-like pair rendered from two arm poses,
the detections in both images, and the target among them."""

from __future__ import annotations

import dataclasses

import numpy as np

import jaxgrasp as jg
from jaxgrasp.sim import clutter
from jaxgrasp.sim import scene as scene_lib


@dataclasses.dataclass(frozen=True)
class Views:
    """One look: the left and right images (H, W, 3) uint8 of the pair, the detections of the
    left image and those of the right by label, the target's left detection (None: not seen),
    the arm's joints at the left image (n,) [rad], the camera pose (4, 4) base <- camera at the
    left image, and whether this was a close view above the target."""

    left: np.ndarray
    right: np.ndarray
    detections: list
    right_by_label: dict
    target: jg.perception.Detection | None
    q_left: np.ndarray
    T_base_cam: np.ndarray
    close: bool

    @property
    def others(self) -> list:
        """The detections other than the target's, in detection order."""
        return [d for d in self.detections if d is not self.target]


def look(cell: clutter.ClutterCell, detector, pair, target_label: str, *, close: bool) -> Views:
    """Render the stereo-like ``pair`` (q_left, q_right) [rad], detect in both images and pick
    out ``target_label``'s detection."""
    q_l, q_r = pair
    left = cell.render(q_l, rgb_only=True).rgb
    right = cell.render(q_r, rgb_only=True).rgb
    det_l = detector.detect(left)
    # per label the most confident detection (a learned detector may find a class twice)
    det_r = {}
    for d in detector.detect(right):
        if d.label not in det_r or d.confidence > det_r[d.label].confidence:
            det_r[d.label] = d
    T_bc = scene_lib.camera_pose(cell.chain, q_l, cell.T_flange_cam)
    target = max((d for d in det_l if d.label == target_label), key=lambda d: d.confidence,
                 default=None)  # fmt: skip
    return Views(left, right, det_l, det_r, target, q_l, T_bc, close)
