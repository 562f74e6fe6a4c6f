"""Geometry of a segmented region (paper C, eqs. 5-15; paper A, eq. 17 and Fig. 6).

Raw moments M_ij, area M00, centroid (M10 / M00, M01 / M00), central second moments mu20, mu02,
mu11 (normalised by the area: the covariance of the region), principal (inertia) axes,
orientation theta = 1/2 atan2(2 mu11, mu20 - mu02) and eccentricity sqrt(1 - l2 / l1).
Computed here in NumPy from the pixels of a mask or, for a contour, from Green's theorem on the
polygon, so that cv2.moments can serve as an independent check.

Image coordinates: x to the right, y down, in pixels; theta in radians in (-pi/2, pi/2], from the
+x axis towards +y (clockwise on screen).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgrasp.perception import checks

ORIENTATION_CLASSES = ("horizontal", "right_diagonal", "vertical", "left_diagonal")


@dataclasses.dataclass(frozen=True)
class ShapeMoments:
    area: float  # M00 [px^2]
    centroid: tuple[float, float]  # (x, y) [px]
    mu20: float  # central second moments / area [px^2]
    mu02: float
    mu11: float
    theta: float  # orientation of the major axis [rad], (-pi/2, pi/2]
    major_var: float  # l1 >= l2: variances along the principal axes [px^2]
    minor_var: float
    eccentricity: float  # sqrt(1 - l2 / l1), 0 for a disk, -> 1 for a line

    @property
    def orientation_class(self) -> str:
        return orientation_class(self.theta)


def orientation_class(theta: float) -> str:
    """Paper A's four classes for an orientation in (-90, 90] deg: horizontal (|theta| <= 22.5),
    vertical (|theta| >= 67.5), and the diagonals. On screen (y down), "left_diagonal" runs from
    top-left to bottom-right (theta in (22.5, 67.5) deg), "right_diagonal" from bottom-left to
    top-right (theta in (-67.5, -22.5) deg)."""
    deg = float(np.rad2deg(theta))
    if not np.isfinite(deg):
        raise ValueError(f"theta must be finite, got {theta}")
    deg = (deg + 90.0) % 180.0 - 90.0  # wrap to [-90, 90)
    if abs(deg) <= 22.5:
        return "horizontal"
    if abs(deg) >= 67.5:
        return "vertical"
    return "left_diagonal" if deg > 0 else "right_diagonal"


def _from_raw(m00, m10, m01, m20, m02, m11) -> ShapeMoments:
    if not m00 > 0:
        raise ValueError("region has zero area")
    xc, yc = m10 / m00, m01 / m00
    mu20, mu02, mu11 = m20 / m00 - xc * xc, m02 / m00 - yc * yc, m11 / m00 - xc * yc
    half_tr = 0.5 * (mu20 + mu02)
    rad = 0.5 * np.hypot(mu20 - mu02, 2.0 * mu11)
    l1, l2 = half_tr + rad, max(half_tr - rad, 0.0)
    theta = 0.5 * np.arctan2(2.0 * mu11, mu20 - mu02)
    ecc = float(np.sqrt(1.0 - l2 / l1)) if l1 > 0 else 0.0
    return ShapeMoments(
        float(m00),
        (float(xc), float(yc)),
        float(mu20),
        float(mu02),
        float(mu11),
        float(theta),
        float(l1),
        float(l2),
        ecc,
    )


def shape_moments(region: np.ndarray) -> ShapeMoments:
    """Moments of a mask (uint8 (H, W), foreground > 0) or a closed contour ((N, 2) points x, y).

    Raises:
      ValueError: empty mask, fewer than 3 contour points, zero area, non-finite points.
    """
    region = np.asarray(region)
    if region.ndim == 2 and region.shape[1] == 2 and region.dtype != np.uint8:
        return _contour_moments(region)
    m = checks.mask(region, "region")
    ys, xs = np.nonzero(m)
    x, y = xs.astype(np.float64), ys.astype(np.float64)
    return _from_raw(x.size, x.sum(), y.sum(), (x * x).sum(), (y * y).sum(), (x * y).sum())


def _contour_moments(pts: np.ndarray) -> ShapeMoments:
    p = np.asarray(pts, np.float64)
    if p.shape[0] < 3:
        raise ValueError(f"region: a contour needs at least 3 points, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise ValueError("region: contour points must be finite")
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0  # Green's theorem on the polygon
    m00 = c.sum() / 2
    m10 = ((x0 + x1) * c).sum() / 6
    m01 = ((y0 + y1) * c).sum() / 6
    m20 = ((x0 * x0 + x0 * x1 + x1 * x1) * c).sum() / 12
    m02 = ((y0 * y0 + y0 * y1 + y1 * y1) * c).sum() / 12
    m11 = ((x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0) * c).sum() / 24
    if m00 < 0:  # clockwise polygon: flip every integral
        m00, m10, m01, m20, m02, m11 = -m00, -m10, -m01, -m20, -m02, -m11
    return _from_raw(m00, m10, m01, m20, m02, m11)


def long_side_angle(mask: np.ndarray) -> float:
    """Angle [rad, (-pi/2, pi/2]] of the longer side of the smallest rotated rectangle around
    the mask's largest region (``cv2.minAreaRect``), image axes (x right, y down, so positive
    angles turn from x towards y). Unlike the moments' major axis it is defined for a square
    too (modulo pi/2), which a gripper aligned to a box's faces needs."""
    import cv2

    from jaxgrasp.perception.segment import largest_contour

    contour = largest_contour(mask).astype(np.float32)
    _, (w, h), angle_deg = cv2.minAreaRect(contour)
    a = np.radians(angle_deg if w >= h else angle_deg + 90.0)
    return float(np.pi / 2 - (np.pi / 2 - a) % np.pi)  # wrap to (-pi/2, pi/2]
