"""Grasp synthesis and scoring in pure JAX (no OpenCV, no MuJoCo): antipodal two-finger grasps of
a 2-D contour (paper C)."""

from jaxgrasp.grasp.antipodal import (
    Grasps,
    ScoreWeights,
    antipodal_grasps,
    pad_contours,
    surface_uniformity,
)

__all__ = ["Grasps", "ScoreWeights", "antipodal_grasps", "pad_contours", "surface_uniformity"]
