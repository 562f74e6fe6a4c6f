"""Scoring disparity maps against ground truth, and the differences between two real cameras'
views that renders lack (for judging a stereo pipeline beyond perfect renders).

Scores follow the Middlebury convention: bad-t is the share of ground-truth pixels whose
estimate is missing or more than t px off, so a method cannot look accurate by discarding
pixels; density (the share with any estimate) is reported beside it.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from jaxgrasp.perception import checks


@dataclasses.dataclass(frozen=True)
class DisparityScores:
    """Scores of one disparity map over the pixels with ground truth.

    density: share with an estimate; bad1 / bad2: share missing or more than 1 / 2 px off;
    mean_error_px: mean |estimate - truth| over the pixels with an estimate [px].
    """

    density: float
    bad1: float
    bad2: float
    mean_error_px: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def disparity_scores(disparity_px: np.ndarray, truth_px: np.ndarray) -> DisparityScores:
    """Scores of ``disparity_px`` (H, W, NaN where missing) against ``truth_px`` (H, W, NaN or
    inf where unknown), both [px]."""
    d = np.asarray(disparity_px, np.float64)
    t = np.asarray(truth_px, np.float64)
    if d.shape != t.shape or d.ndim != 2:
        raise ValueError(
            f"disparity_px and truth_px must be (H, W) of the same size, got {d.shape}, {t.shape}"
        )
    known = np.isfinite(t)
    if not known.any():
        raise ValueError("truth_px has no finite pixel")
    have = np.isfinite(d) & known
    err = np.abs(np.where(have, d, 0.0) - np.where(known, t, 0.0))
    n = known.sum()
    return DisparityScores(
        density=float(have.sum() / n),
        bad1=float(1.0 - (have & (err <= 1.0)).sum() / n),
        bad2=float(1.0 - (have & (err <= 2.0)).sum() / n),
        mean_error_px=float(err[have].mean()) if have.any() else float("nan"),
    )


@dataclasses.dataclass(frozen=True)
class ViewDifference:
    """How a second real camera view differs from the first.

    gain, bias: the right view's intensities I -> gain I + bias [8-bit levels] (exposure);
    noise_sigma: Gaussian sensor noise of both views [levels]; vignetting: brightness lost at
    the image corners, 0..1 (cos^4-like radial falloff, the same lens in both views, so a scene
    point dims differently as it moves across the image); blur_sigma: Gaussian blur of the right
    view [px] (focus); vertical_shift_px: the right view shifted down by this much (residual
    rectification error).
    """

    gain: float = 1.0
    bias: float = 0.0
    noise_sigma: float = 0.0
    vignetting: float = 0.0
    blur_sigma: float = 0.0
    vertical_shift_px: float = 0.0

    def __post_init__(self):
        values = dataclasses.astuple(self)
        if not np.all(np.isfinite(values)):
            raise ValueError(f"ViewDifference fields must be finite, got {values}")
        if not self.gain > 0:
            raise ValueError(f"gain must be > 0, got {self.gain}")
        if self.noise_sigma < 0 or self.blur_sigma < 0:
            raise ValueError("noise_sigma and blur_sigma must be >= 0")
        if not 0.0 <= self.vignetting < 1.0:
            raise ValueError(f"vignetting must be in [0, 1), got {self.vignetting}")


# the realism set's conditions: each difference alone at a level seen between two webcams, then
# all of them together
REAL_VIEW_DIFFERENCES = {
    "none": ViewDifference(),
    "exposure": ViewDifference(gain=1.15, bias=-12.0),
    "noise": ViewDifference(noise_sigma=3.0),
    "vignetting": ViewDifference(vignetting=0.35),
    "blur": ViewDifference(blur_sigma=0.8),
    "misalignment": ViewDifference(vertical_shift_px=0.3),
    "all": ViewDifference(1.15, -12.0, 3.0, 0.35, 0.8, 0.3),
}


def apply_view_difference(
    left: np.ndarray, right: np.ndarray, diff: ViewDifference, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The pair (uint8, as given: grey or 3-channel) as two real cameras would see it."""
    L = checks.image(left, "left").astype(np.float32)
    R = checks.image(right, "right").astype(np.float32)
    if L.shape != R.shape:
        raise ValueError(f"left and right must have the same size, got {L.shape} and {R.shape}")
    h, w = L.shape[:2]
    if diff.vertical_shift_px:
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        R = cv2.remap(R, xs, ys - np.float32(diff.vertical_shift_px), cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    if diff.blur_sigma:
        R = cv2.GaussianBlur(R, (0, 0), diff.blur_sigma)
    R = diff.gain * R + diff.bias
    if diff.vignetting:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        fall = 1.0 - diff.vignetting * r2  # 1 at the centre, 1 - vignetting at the corners
        fall = fall[..., None] if L.ndim == 3 else fall
        L, R = L * fall, R * fall
    if diff.noise_sigma:
        rng = np.random.default_rng(seed)
        L = L + rng.normal(0.0, diff.noise_sigma, L.shape)
        R = R + rng.normal(0.0, diff.noise_sigma, R.shape)
    to8 = lambda a: np.clip(np.rint(a), 0, 255).astype(np.uint8)  # noqa: E731
    return to8(L), to8(R)


def truth_from_depth(
    depth_left_m: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    T_left_right: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth disparity of a rendered pair from the left view's depth.

    Every left pixel is back-projected at its depth (along the optical axis, OpenCV axes),
    moved into the right camera's frame (``T_left_right``: the right camera's pose in the left
    camera's frame, (4, 4) [m]) and projected; the disparity is x_left - x_right [px]. Returns
    (disparity (H, W) [px], vertical offset y_right - y_left (H, W) [px]), NaN where the depth
    is not finite or the point falls behind the right camera. Pixels the right view does not
    see (occlusions) keep their geometric disparity, as in the Middlebury ground truth.
    """
    Z = np.asarray(depth_left_m, np.float64)
    if Z.ndim != 2:
        raise ValueError(f"depth_left_m must be (H, W), got {Z.shape}")
    T = np.asarray(T_left_right, np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"T_left_right must be (4, 4), got {T.shape}")
    h, w = Z.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    p = np.stack([(u - cx) / fx * Z, (v - cy) / fy * Z, Z], -1)  # left camera frame
    T_right_left = np.linalg.inv(T)
    q = p @ T_right_left[:3, :3].T + T_right_left[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ur = fx * q[..., 0] / q[..., 2] + cx
        vr = fy * q[..., 1] / q[..., 2] + cy
    ok = np.isfinite(Z) & (Z > 0) & (q[..., 2] > 0)
    return np.where(ok, u - ur, np.nan), np.where(ok, vr - v, np.nan)
