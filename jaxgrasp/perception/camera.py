"""Pinhole camera models and plane homographies (papers A, C, D).

A camera is given by its resolution and diagonal field of view (the webcams' data sheets: C920
78 deg, C270 55 deg). For a pinhole, tan(HFoV / 2) = (w / d) tan(DFoV / 2) with d the image
diagonal in pixels; for a 4:3 image w / d = cos(atan(3 / 4)) = 0.8, which is paper A's eq. 8.
Camera frame: OpenCV convention, x right, y down, z along the optical axis; metres.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np


def fov_from_dfov(width: int, height: int, dfov_deg: float) -> tuple[float, float]:
    """(HFoV, VFoV) [deg] of a pinhole camera with this resolution and diagonal FoV."""
    _check_size(width, height)
    if not 0 < dfov_deg < 180:
        raise ValueError(f"dfov_deg must be in (0, 180), got {dfov_deg}")
    d = np.hypot(width, height)
    t = np.tan(np.deg2rad(dfov_deg) / 2)
    return (
        float(np.rad2deg(2 * np.arctan(t * width / d))),
        float(np.rad2deg(2 * np.arctan(t * height / d))),
    )


def _check_size(width, height):
    if int(width) < 1 or int(height) < 1:
        raise ValueError(f"width and height must be >= 1 pixel, got {width} x {height}")


@dataclasses.dataclass(frozen=True)
class PinholeCamera:
    """Ideal pinhole (no distortion): focal lengths and principal point in pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_dfov(cls, width: int, height: int, dfov_deg: float) -> PinholeCamera:
        """Square pixels, principal point at the image centre."""
        hfov, _ = fov_from_dfov(width, height, dfov_deg)
        f = (width / 2) / np.tan(np.deg2rad(hfov) / 2)
        return cls(int(width), int(height), float(f), float(f), (width - 1) / 2, (height - 1) / 2)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """(..., 3) points in the camera frame [m] -> (..., 2) pixels; points at z <= 0 raise."""
        p = np.asarray(p_cam, np.float64)
        if p.shape[-1:] != (3,):
            raise ValueError(f"p_cam must have shape (..., 3), got {p.shape}")
        if not np.all(np.isfinite(p)) or np.any(p[..., 2] <= 0):
            raise ValueError("p_cam must be finite and in front of the camera (z > 0)")
        return np.stack(
            [self.fx * p[..., 0] / p[..., 2] + self.cx, self.fy * p[..., 1] / p[..., 2] + self.cy],
            axis=-1,
        )

    def backproject(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(..., 2) pixels and (...) depths z [m] -> (..., 3) points in the camera frame [m]."""
        uv = np.asarray(uv, np.float64)
        z = np.asarray(depth_m, np.float64)
        if uv.shape[-1:] != (2,):
            raise ValueError(f"uv must have shape (..., 2), got {uv.shape}")
        if z.shape != uv.shape[:-1]:
            raise ValueError(f"depth_m must have shape {uv.shape[:-1]}, got {z.shape}")
        x = (uv[..., 0] - self.cx) / self.fx * z
        y = (uv[..., 1] - self.cy) / self.fy * z
        return np.stack([x, y, z], axis=-1)


def homography(src_xy: np.ndarray, dst_xy: np.ndarray) -> np.ndarray:
    """3x3 homography H (H[2, 2] = 1) with dst ~ H src, from >= 4 point pairs: four with no three
    collinear, or more not all on one line (paper D: camera pixels -> robot table coordinates;
    a ValueError names the degenerate argument). Four pairs give
    the exact map (the 8 x 8 linear system solved in float64); more are fitted by least squares
    (OpenCV's ``findHomography``, no outlier rejection)."""
    src, dst = np.asarray(src_xy, np.float64), np.asarray(dst_xy, np.float64)
    if src.ndim != 2 or src.shape[1] != 2 or src.shape != dst.shape:
        raise ValueError(f"src_xy and dst_xy must both be (N, 2), got {src.shape}, {dst.shape}")
    if src.shape[0] < 4:
        raise ValueError(f"homography needs at least 4 point pairs, got {src.shape[0]}")
    if not (np.all(np.isfinite(src)) and np.all(np.isfinite(dst))):
        raise ValueError("src_xy and dst_xy must be finite")
    for name, pts in (("src_xy", src), ("dst_xy", dst)):
        scale = max(float(np.ptp(pts, axis=0).max()), 1e-300)
        if len(pts) == 4:  # four points fix the map only if no three of them are collinear
            for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
                a, b = pts[j] - pts[i], pts[k] - pts[i]
                if not abs(a[0] * b[1] - a[1] * b[0]) > 1e-9 * scale**2:
                    raise ValueError(f"{name}: three of the four points are collinear "
                                     f"(points {i}, {j}, {k}): no homography")  # fmt: skip
        elif np.linalg.svd(pts - pts.mean(0), compute_uv=False)[-1] <= 1e-9 * scale:
            raise ValueError(f"{name}: all points are collinear: no homography")
    if src.shape[0] == 4:
        # x' (h31 x + h32 y + 1) = h11 x + h12 y + h13, likewise for y': 8 equations, 8 unknowns
        A, b = np.zeros((8, 8)), np.zeros(8)
        for n, ((x, y), (u, v)) in enumerate(zip(src, dst, strict=True)):
            A[2 * n] = [x, y, 1, 0, 0, 0, -u * x, -u * y]
            A[2 * n + 1] = [0, 0, 0, x, y, 1, -v * x, -v * y]
            b[2 * n], b[2 * n + 1] = u, v
        return np.append(np.linalg.solve(A, b), 1.0).reshape(3, 3)
    H, _ = cv2.findHomography(src, dst, method=0)
    if H is None or not np.all(np.isfinite(H)):
        raise ValueError("points are degenerate (collinear): no homography")
    return H / H[2, 2]


def apply_homography(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(..., 2) points -> (..., 2) points mapped by the (3, 3) homography H."""
    H, xy = np.asarray(H, np.float64), np.asarray(xy, np.float64)
    if H.shape != (3, 3) or not np.all(np.isfinite(H)):
        raise ValueError(f"H must be a finite (3, 3) matrix, got shape {H.shape}")
    if xy.shape[-1:] != (2,):
        raise ValueError(f"xy must have shape (..., 2), got {xy.shape}")
    h = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], -1) @ H.T
    if np.any(np.abs(h[..., 2]) < 1e-12):
        raise ValueError("a point maps to infinity (on the homography's horizon line)")
    return h[..., :2] / h[..., 2:]


def camera_to_base(p_cam: np.ndarray, chain, q, T_flange_cam: np.ndarray) -> np.ndarray:
    """Paper A's eq. 24 frame chain: points (..., 3) in the camera frame [m] -> the robot's base
    frame, through T_base_flange = ``jg.fk(chain.flange(), q)`` and the hand-eye mount
    T_flange_cam (OpenCV camera axes)."""
    import jaxgrasp as jg

    p = np.asarray(p_cam, np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"p_cam must have shape (..., 3), got {p.shape}")
    X = np.asarray(T_flange_cam, np.float64)
    if X.shape != (4, 4):
        raise ValueError(f"T_flange_cam must be (4, 4), got {X.shape}")
    T = np.asarray(jg.fk(chain.flange(), np.asarray(q, np.float64)), np.float64) @ X
    return p @ T[:3, :3].T + T[:3, 3]
