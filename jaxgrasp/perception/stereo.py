"""Disparity and depth from a pair of images a known baseline apart (paper C, Sec. 3.4; paper A's
stereo-like camera): OpenCV SGBM with a left and a right matcher and the WLS filter (ximgproc,
from opencv-contrib), and depth Z = f b / d.

Pairs are rectified by construction (the eye-in-hand camera is moved along its own x axis), so no
rectification step is needed: a point at column x in the left image is at x - d in the right.
"""

from __future__ import annotations

import cv2
import numpy as np

from jaxgrasp.perception import checks


def num_disparities_for_baseline(baseline_m: float) -> int:
    """Paper C's rule, 32 disparities per cm of baseline, rounded up to a multiple of 16."""
    if not baseline_m > 0:
        raise ValueError(f"baseline_m must be > 0, got {baseline_m}")
    return int(16 * np.ceil(32 * baseline_m * 100 / 16))


def _grey(img, name):
    img = checks.image(img, name)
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
    subpixel: bool = True,
) -> np.ndarray:
    """Disparity of the left image [px], float32 (H, W), NaN where there is no valid match.

    Args:
      left, right: uint8 grey or BGR images of the same size.
      num_disparities: search range [px], a positive multiple of 16.
      block_size: odd matching window size [px], 3..11.
      wls: add the left-right WLS filter (paper C): its values fill the pixels where SGBM
        found no match and the filter is confident; SGBM's own matches are kept, so the
        result is at least as dense as plain SGBM.
      subpixel: refine every valid disparity by ``refine_subpixel(..., robust=True)`` (SGBM's
        own sub-pixel step is pixel-locked on renders: about 0.3 px mean error on fractional
        shifts; the refinement never removes a match).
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
    sgbm = disp_left.astype(np.float32) / 16.0
    out = np.where(sgbm > 0, sgbm, np.nan)
    if wls:
        right_matcher = cv2.ximgproc.createRightMatcher(matcher)
        disp_right = right_matcher.compute(R, L)
        filt = cv2.ximgproc.createDisparityWLSFilter(matcher)
        filt.setLambda(float(wls_lambda))
        filt.setSigmaColor(float(wls_sigma))
        fixed = filt.filter(disp_left, L, disparity_map_right=disp_right).astype(np.float32) / 16.0
        conf = filt.getConfidenceMap()
        # SGBM's own matches stay; the filter fills where SGBM found none and trusts its value
        # (its confidence mask alone discards good matches where the views differ in exposure
        # or noise, and its smoothing blurs disparity edges: docs/perception.md)
        out = np.where(np.isfinite(out), out, np.where((conf > 0) & (fixed > 0), fixed, np.nan))
    out[:, :num_disparities] = np.nan  # no full search range at the left border
    if subpixel:
        out = refine_subpixel(L, R, out, window=max(block_size, 7), robust=True)
    return out


def refine_subpixel(
    left: np.ndarray,
    right: np.ndarray,
    disparity_px: np.ndarray,
    *,
    window: int = 7,
    iterations: int = 3,
    max_step_px: float = 1.0,
    robust: bool = False,
) -> np.ndarray:
    """Sub-pixel refinement of a disparity map by 1-D Lucas-Kanade on the intensities.

    For each valid pixel, d is moved by delta = -sum(g r) / sum(g^2) over a ``window`` x
    ``window`` neighbourhood, where r = L(x) - R(x - d) and g is the horizontal gradient of R at
    x - d (both sampled bilinearly); repeated ``iterations`` times. A step larger than
    ``max_step_px`` (a bad integer match) or a window without texture leaves the pixel NaN.

    ``robust=True`` is for real camera pairs, whose views differ in exposure, noise and
    sub-pixel alignment: both images lose their local (window) mean first, so that a brightness
    offset between the views does not pull d; a refined value is kept only where it lowers the
    window's squared matching error; and a pixel whose refinement fails keeps its input
    disparity instead of turning NaN, so that refining never removes a match.

    Args:
      left, right: uint8 grey images (H, W) of a rectified pair (right(x - d) = left(x)).
      disparity_px: (H, W) float disparity [px], NaN where invalid.

    Returns:
      (H, W) float32 refined disparity [px], NaN where invalid.
    """
    L = _grey(left, "left").astype(np.float32)
    R = _grey(right, "right").astype(np.float32)
    d0 = np.asarray(disparity_px, np.float32)
    if d0.shape != L.shape or R.shape != L.shape:
        raise ValueError(
            f"left, right and disparity_px must have the same size, got {L.shape}, {R.shape}, "
            f"{d0.shape}"
        )
    if window % 2 == 0 or window < 3:
        raise ValueError(f"window must be odd and >= 3, got {window}")
    h, w = L.shape
    if robust:  # high-pass: each pixel less its window's mean
        L = L - cv2.boxFilter(L, -1, (window, window))
        R = R - cv2.boxFilter(R, -1, (window, window))
    valid = np.isfinite(d0)
    start = np.where(valid, d0, 0.0).astype(np.float32)
    d = start.copy()
    gx = cv2.Sobel(R, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    box = lambda a: cv2.boxFilter(a, -1, (window, window), normalize=False)  # noqa: E731
    warp = lambda img, dd: cv2.remap(img, xs - dd, ys, cv2.INTER_LINEAR,  # noqa: E731
                                     borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    ok = valid.copy()
    for _ in range(iterations):
        r = L - warp(R, d)
        # windows that straddle invalid pixels use their (zeroed) values too: mask them out
        gv, rv = warp(gx, d) * valid, r * valid
        num, den = box(gv * rv), box(gv * gv)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(den > 1e-3 * window * window, -num / den, np.nan)
        d = d + np.nan_to_num(step, nan=0.0)
        ok &= np.isfinite(step)
    ok &= np.abs(d - start) <= max_step_px
    if not robust:
        return np.where(ok, d, np.nan).astype(np.float32)
    cost = lambda dd: box(((L - warp(R, dd)) * valid) ** 2)  # noqa: E731
    ok &= cost(d) < cost(start)
    return np.where(ok, d, d0).astype(np.float32)


def block_matching_disparity(
    left: np.ndarray,
    right: np.ndarray,
    *,
    max_disparity: int = 64,
    min_disparity: int = 0,
    block_size: int = 9,
    max_lr_diff: float = 1.0,
    max_mme: float = 0.1,
    subpixel: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Paper A's disparity map (eqs. 9-12): block matching with the normalised SAD error

        eps^d(x, y) = sum_W |L(x, y) - R(x - d, y)| / sum_W (L(x, y) + R(x - d, y)),

    the disparity D_LR = argmin over d in [min_disparity, max_disparity] (eq. 9; the paper
    searches from 0, a known depth range narrows it), the same search from the
    right image (eq. 11) for a left-right consistency check, and the minimum matching error
    MME = eps at the chosen d (eq. 12) as the confidence. Pixels failing the check
    (|D_LR(x) - D_RL(x - D_LR)| > ``max_lr_diff``) or with MME > ``max_mme`` are NaN.
    The integer minimum gets a parabola fit over its neighbours and (``subpixel``) the
    Lucas-Kanade refinement of ``refine_subpixel``.

    The cost volume is built one disparity at a time (a loop over the search range, each step a
    whole-image box filter), so memory stays (H, W) per step.

    Args:
      left, right: uint8 grey or BGR images of the same size (a rectified pair).
      max_disparity: Dmax [px], >= 1.
      min_disparity: the smallest disparity searched [px], 0 <= min_disparity < max_disparity.
      block_size: odd window W [px].

    Returns:
      (disparity [px] float32 (H, W) with NaN where invalid, MME float32 (H, W)).
    """
    L8, R8 = _grey(left, "left"), _grey(right, "right")
    if L8.shape != R8.shape:
        raise ValueError(f"left and right must have the same size, got {L8.shape} and {R8.shape}")
    if not 1 <= int(max_disparity) < L8.shape[1]:
        raise ValueError(
            f"max_disparity must be in [1, image width), got {max_disparity} for {L8.shape}"
        )
    if not 0 <= int(min_disparity) < int(max_disparity):
        raise ValueError(
            f"min_disparity must be in [0, max_disparity), got {min_disparity} for {max_disparity}"
        )
    if block_size % 2 == 0 or block_size < 3:
        raise ValueError(f"block_size must be odd and >= 3, got {block_size}")
    L, R = L8.astype(np.float32), R8.astype(np.float32)
    h, w = L.shape
    k = (block_size, block_size)
    box = lambda a: cv2.boxFilter(a, -1, k, normalize=False, borderType=cv2.BORDER_REPLICATE)  # noqa: E731
    D, D0 = int(max_disparity), int(min_disparity)

    def cost_volume(a, b, sign):
        # eps^d at each pixel of a, matched against b shifted by sign * d (inf where out of view);
        # slice k holds d = D0 + k
        vol = np.full((D - D0 + 1, h, w), np.inf, np.float32)
        for d in range(D0, D + 1):
            bs = np.full_like(b, np.nan)
            if sign < 0:  # b(x - d)
                bs[:, d:] = b[:, : w - d]
            else:  # b(x + d)
                bs[:, : w - d] = b[:, d:]
            ok = np.isfinite(bs)
            bs0 = np.where(ok, bs, 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                e = box(np.abs(a - bs0) * ok) / np.maximum(box((a + bs0) * ok), 1e-6)
            e[box(ok.astype(np.float32)) < block_size * block_size] = np.inf
            vol[d - D0] = e
        return vol

    vol_l = cost_volume(L, R, -1)  # left pixel x matches right x - d
    vol_r = cost_volume(R, L, +1)  # right pixel x matches left x + d (eq. 11, d in [-Dmax, 0])
    k_lr = np.argmin(vol_l, axis=0)  # slice index; the disparity is D0 + k
    d_lr = D0 + k_lr
    d_rl = D0 + np.argmin(vol_r, axis=0)
    rows = np.arange(h)[:, None]
    cols = np.arange(w)[None, :]
    mme = np.take_along_axis(vol_l, k_lr[None], axis=0)[0]
    back = d_rl[rows, np.clip(cols - d_lr, 0, w - 1)]
    valid = np.isfinite(mme) & (np.abs(d_lr - back) <= max_lr_diff) & (mme <= max_mme)
    # parabola through the costs at d - 1, d, d + 1
    K = D - D0
    dm = np.clip(k_lr - 1, 0, K)
    dp = np.clip(k_lr + 1, 0, K)
    c0 = mme
    cm = np.take_along_axis(vol_l, dm[None], axis=0)[0]
    cp = np.take_along_axis(vol_l, dp[None], axis=0)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = cm - 2 * c0 + cp
        offset = np.where(
            (k_lr > 0) & (k_lr < K) & np.isfinite(denom) & (denom > 0), 0.5 * (cm - cp) / denom, 0.0
        )
    disp = np.where(valid, d_lr + np.clip(offset, -0.5, 0.5), np.nan).astype(np.float32)
    if subpixel:
        disp = refine_subpixel(L8, R8, disp, window=block_size)
    return disp, mme.astype(np.float32)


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
