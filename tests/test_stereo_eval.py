"""Disparity scores, rendered ground truth, the two-camera view differences, and the stereo
pipeline on a real camera pair (Middlebury's Motorcycle, shipped with scikit-image)."""

import cv2
import numpy as np
import pytest

from jaxgrasp import perception as P
from jaxgrasp.perception import stereo_eval as E


def test_scores_on_a_constructed_map():
    truth = np.full((4, 8), 10.0)
    truth[0, 0] = np.nan  # unknown: not scored
    est = np.full((4, 8), 10.0)
    est[:2] = np.nan  # 16 missing (one of them unknown): 15 of the 31 known
    est[2, :4] += 1.5  # 4 off by 1.5 px
    s = E.disparity_scores(est, truth)
    assert s.density == pytest.approx(16 / 31)
    assert s.bad1 == pytest.approx((15 + 4) / 31)
    assert s.bad2 == pytest.approx(15 / 31)
    assert s.mean_error_px == pytest.approx(4 * 1.5 / 16)
    with pytest.raises(ValueError, match="same size"):
        E.disparity_scores(est[:2], truth)
    with pytest.raises(ValueError, match="no finite"):
        E.disparity_scores(est, np.full((4, 8), np.inf))


def test_truth_from_depth_against_the_pinhole_law_and_opencv():
    fx, fy, cx, cy = 500.0, 510.0, 320.0, 240.0
    depth = np.full((48, 64), 0.5)
    depth[10:20, 10:20] = 0.4
    T = np.eye(4)
    T[0, 3] = 0.03  # the right camera 3 cm along the left one's x axis
    d, dy = E.truth_from_depth(depth, fx, fy, cx, cy, T)
    np.testing.assert_allclose(d, fx * 0.03 / depth)  # d = f b / Z
    np.testing.assert_allclose(dy, 0.0, atol=1e-12)
    # a rotated, displaced right camera: cv2.projectPoints of the back-projected pixels
    R, _ = cv2.Rodrigues(np.array([0.01, -0.02, 0.015]))
    T[:3, :3], T[:3, 3] = R, [0.03, 0.002, -0.001]
    d, dy = E.truth_from_depth(depth, fx, fy, cx, cy, T)
    v, u = 15, 12
    p = np.array([(u - cx) / fx * 0.4, (v - cy) / fy * 0.4, 0.4])
    Ti = np.linalg.inv(T)
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(p[None], cv2.Rodrigues(Ti[:3, :3])[0], Ti[:3, 3], K, None)
    assert d[v, u] == pytest.approx(u - uv[0, 0, 0], abs=1e-9)
    assert dy[v, u] == pytest.approx(uv[0, 0, 1] - v, abs=1e-9)
    with pytest.raises(ValueError, match="T_left_right"):
        E.truth_from_depth(depth, fx, fy, cx, cy, np.eye(3))


def test_view_differences_do_what_they_say():
    ramp = np.tile(np.arange(60, 180, dtype=np.uint8)[:, None], (1, 40))  # rows 60..179
    L, R = E.apply_view_difference(ramp, ramp, E.ViewDifference(gain=1.2, bias=-10.0))
    np.testing.assert_array_equal(L, ramp)
    np.testing.assert_array_equal(R, np.clip(np.rint(1.2 * ramp.astype(float) - 10), 0, 255))
    # the right view moved down by 0.3 px: on rows 10 levels apart each reads 3 levels less
    steep = np.tile((10 * np.arange(24)).astype(np.uint8)[:, None], (1, 40))
    _, R = E.apply_view_difference(steep, steep, E.ViewDifference(vertical_shift_px=0.3))
    np.testing.assert_array_equal(R[2:-2].astype(int), steep[2:-2].astype(int) - 3)
    _, R = E.apply_view_difference(ramp * 0 + 200, ramp * 0 + 200, E.ViewDifference(vignetting=0.3))
    assert R[60, 20] == 200 or R[60, 20] == 199  # the centre keeps its brightness
    assert R[0, 0] < 200 * 0.8  # a corner loses up to 30% (r^2 ~ 0.78 of the half-diagonal here)
    with pytest.raises(ValueError, match="gain"):
        E.ViewDifference(gain=0.0)
    with pytest.raises(ValueError, match="vignetting"):
        E.ViewDifference(vignetting=1.0)


def _textured_pair(shift_px: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (160, 240)).astype(np.float32), (0, 0), 1.5)
    xs, ys = np.meshgrid(np.arange(240, dtype=np.float32), np.arange(160, dtype=np.float32))
    right = cv2.remap(base, xs + np.float32(shift_px), ys, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REFLECT)  # fmt: skip
    to8 = lambda a: np.clip(a * 1.6 - 80, 0, 255).astype(np.uint8)  # noqa: E731
    return to8(base), to8(right)


def test_robust_refinement_never_removes_a_match_and_ignores_a_brightness_offset():
    L0, R0 = _textured_pair(20.3)
    L, R = E.apply_view_difference(L0, R0, E.REAL_VIEW_DIFFERENCES["all"], seed=1)
    start = P.stereo_disparity(L, R, num_disparities=48, wls=False, subpixel=False)
    plain = P.refine_subpixel(L, R, start)
    robust = P.refine_subpixel(L, R, start, robust=True)
    valid = np.isfinite(start)
    assert valid.mean() > 0.5
    assert np.isfinite(robust[valid]).all()  # refining never invalidates
    assert np.isnan(robust[~valid]).all()
    assert np.isfinite(plain[valid]).mean() < 0.98  # what the plain refinement does here
    # with only a brightness offset between the views the robust estimate stays on the truth
    L, R = E.apply_view_difference(L0, R0, E.ViewDifference(gain=1.0, bias=-15.0))
    start = P.stereo_disparity(L, R, num_disparities=48, wls=False, subpixel=False)
    robust = P.refine_subpixel(L, R, start, robust=True)
    centre = robust[20:-20, 70:-20]
    assert np.nanmedian(np.abs(centre - 20.3)) < 0.1


def test_default_pipeline_no_worse_than_sgbm_on_a_real_camera_pair():
    data = pytest.importorskip("skimage.data")  # a test dependency (pyproject's test extra)
    left, right, truth = data.stereo_motorcycle()
    L = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    R = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    sgbm = E.disparity_scores(P.stereo_disparity(L, R, wls=False, subpixel=False), truth)
    ours = E.disparity_scores(P.stereo_disparity(L, R), truth)
    assert sgbm.bad2 < 0.25  # the pair and its ground truth are what they should be
    assert ours.density >= sgbm.density - 1e-9
    assert ours.bad2 <= sgbm.bad2 + 0.005
    assert ours.bad1 <= sgbm.bad1 + 0.01
