"""Disparity and depth from a pair of images a known baseline apart (paper C, Sec. 3.4; paper A's
stereo-like camera): OpenCV SGBM with a left and a right matcher and the WLS filter (ximgproc,
from opencv-contrib), and depth Z = f b / d.

Pairs are rectified by construction (the eye-in-hand camera is moved along its own x axis), so no
rectification step is needed: a point at column x in the left image is at x - d in the right.
"""

from __future__ import annotations

import cv2
import numpy as np

from jaxgrasp.perception import _checks


def num_disparities_for_baseline(baseline_m: float) -> int:
    """Paper C's rule, 32 disparities per cm of baseline, rounded up to a multiple of 16."""
    if not baseline_m > 0:
        raise ValueError(f"baseline_m must be > 0, got {baseline_m}")
    return int(16 * np.ceil(32 * baseline_m * 100 / 16))


def _grey(img, name):
    img = _checks.image(img, name)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def stereo_disparity(
    left: np.ndarray,
    right: np.ndarray,
    *,
    num_disparities: int = 64,
    block_size: int = 5,
    wls: bool = True,
    wls_lambda: float = 8000.0,
    wls_sigma: float = 1.5,
    uniqueness_ratio: int = 10,
) -> np.ndarray:
    """Disparity of the left image [px], float32 (H, W), NaN where there is no valid match.

    Args:
      left, right: uint8 grey or BGR images of the same size.
      num_disparities: search range [px], a positive multiple of 16.
      block_size: odd matching window size [px], 3..11.
      wls: refine with the left-right WLS filter (paper C) instead of the raw SGBM result.
    """
    L, R = _grey(left, "left"), _grey(right, "right")
    if L.shape != R.shape:
        raise ValueError(f"left and right must have the same size, got {L.shape} and {R.shape}")
    if num_disparities < 16 or num_disparities % 16:
        raise ValueError(
            f"num_disparities must be a positive multiple of 16, got {num_disparities}"
        )
    if block_size % 2 == 0 or not 3 <= block_size <= 11:
        raise ValueError(f"block_size must be odd and in 3..11, got {block_size}")
    if L.shape[1] <= num_disparities:
        raise ValueError(f"images ({L.shape[1]} px wide) must be wider than num_disparities")
    channels = 1
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=int(num_disparities),
        blockSize=int(block_size),
        P1=8 * channels * block_size**2,
        P2=32 * channels * block_size**2,
        uniquenessRatio=int(uniqueness_ratio),
        speckleWindowSize=100,
        speckleRange=2,
        disp12MaxDiff=1,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    disp_left = matcher.compute(L, R)  # int16, 16 x disparity; invalid: (minDisparity - 1) x 16
    if wls:
        right_matcher = cv2.ximgproc.createRightMatcher(matcher)
        disp_right = right_matcher.compute(R, L)
        filt = cv2.ximgproc.createDisparityWLSFilter(matcher)
        filt.setLambda(float(wls_lambda))
        filt.setSigmaColor(float(wls_sigma))
        fixed = filt.filter(disp_left, L, disparity_map_right=disp_right)
        conf = filt.getConfidenceMap()
        out = fixed.astype(np.float32) / 16.0
        out[(conf <= 0) | (out <= 0)] = np.nan
    else:
        out = disp_left.astype(np.float32) / 16.0
        out[out <= 0] = np.nan
    out[:, :num_disparities] = np.nan  # no full search range at the left border
    return out


def depth_from_disparity(
    disparity_px: np.ndarray, *, focal_px: float, baseline_m: float
) -> np.ndarray:
    """Z = f b / d [m] (NaN where d is NaN or <= 0)."""
    if not (focal_px > 0 and baseline_m > 0):
        raise ValueError(f"focal_px and baseline_m must be > 0, got {focal_px}, {baseline_m}")
    d = np.asarray(disparity_px, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = focal_px * baseline_m / d
    return np.where(d > 0, z, np.nan)
