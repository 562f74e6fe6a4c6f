"""Target localisation from paper A's stereo-like pair (eqs. 1-6, 9-12): a depth map from block
matching over a known depth range, and the 3-D point of a region's top face.

Camera frame: OpenCV axes (x right, y down, z forward) [m]; images (H, W[, 3]) uint8.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from jaxgrasp.perception.camera import PinholeCamera
from jaxgrasp.perception.stereo import block_matching_disparity, depth_from_disparity


def stereo_depth(
    left: np.ndarray,
    right: np.ndarray,
    cam: PinholeCamera,
    *,
    baseline_m: float,
    z_near_m: float,
    z_far_m: float,
    block_size: int = 11,
    max_mme: float = 0.15,
    rows: tuple[int, int] | None = None,
) -> np.ndarray:
    """Depth Z = f b / d [m] (H, W) float32 of the left image, NaN where block matching found no
    valid match; disparities are searched only for depths in [z_near_m, z_far_m], and only on
    image rows ``rows`` = (first, end) if given (the rest is NaN)."""
    if not 0 < z_near_m < z_far_m:
        raise ValueError(f"need 0 < z_near_m < z_far_m, got {z_near_m}, {z_far_m}")
    if not baseline_m > 0:
        raise ValueError(f"baseline_m must be > 0, got {baseline_m}")
    h, w = left.shape[:2]
    r0, r1 = (0, h) if rows is None else (max(int(rows[0]), 0), min(int(rows[1]), h))
    if r1 - r0 < block_size:
        raise ValueError(f"rows must span at least block_size = {block_size} rows, got {rows}")
    fb = cam.fx * baseline_m
    d_lo = int(np.floor(fb / z_far_m))
    d_hi = min(int(np.ceil(fb / z_near_m)), w - 1)
    disp = np.full((h, w), np.nan, np.float32)
    disp[r0:r1], _ = block_matching_disparity(
        left[r0:r1],
        right[r0:r1],
        max_disparity=d_hi,
        min_disparity=d_lo,
        block_size=block_size,
        max_mme=max_mme,
    )
    return depth_from_disparity(disp, focal_px=cam.fx, baseline_m=baseline_m)


@dataclasses.dataclass(frozen=True)
class TopFace:
    """The top face of a region: its centre in the camera frame [m], its mask (H, W) bool, the
    share of the (eroded) region with a valid depth, and the face's median depth [m]."""

    p_cam: np.ndarray
    mask: np.ndarray
    valid_fraction: float
    depth_m: float


def top_face(
    depth: np.ndarray,
    region: np.ndarray,
    cam: PinholeCamera,
    *,
    erode_px: int = 7,
    band_m: float = 0.004,
    min_pixels: int = 30,
) -> TopFace:
    """The part of ``region`` (H, W) within ``band_m`` of its nearest depth (10th percentile:
    robust to a few false matches), back-projected at its moment centroid (eqs. 4-6). The region
    is eroded first so that depth edges do not count. Raises ValueError with the reason when
    too few pixels have a depth."""
    region = np.asarray(region).astype(bool)
    if region.shape != depth.shape:
        raise ValueError(f"region must have the depth's shape {depth.shape}, got {region.shape}")
    k = max(int(erode_px), 1)
    inner = cv2.erode(region.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    if inner.sum() < min_pixels:  # thin objects: erode less
        inner = cv2.erode(region.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    valid = inner & np.isfinite(depth)
    n_inner = int(inner.sum())
    if valid.sum() < min_pixels:
        raise ValueError(f"no valid depth on the region ({int(valid.sum())} of {n_inner} pixels)")
    z_top = float(np.percentile(depth[valid], 10))
    top = valid & (np.abs(depth - z_top) < band_m)
    if top.sum() < min_pixels:
        raise ValueError(f"top face not found ({int(top.sum())} pixels)")
    ys, xs = np.nonzero(top)
    z_face = float(np.median(depth[top]))
    p = cam.backproject(np.array([xs.mean(), ys.mean()]), np.array(z_face))
    return TopFace(np.asarray(p, float), top, float(valid.sum() / max(n_inner, 1)), z_face)
