"""Grasp synthesis and scoring in pure JAX (no OpenCV, no MuJoCo): antipodal two-finger grasps of
a 2-D contour (paper C) and paper A's clutter analysis (kNN obstacles, pushes)."""

from jaxgrasp.grasp.antipodal import (
    Grasps,
    ScoreWeights,
    antipodal_grasps,
    pad_contours,
    surface_uniformity,
)
from jaxgrasp.grasp.clutter import Obstacles, Push, knn_obstacles, plan_push

__all__ = [
    "Grasps",
    "Obstacles",
    "Push",
    "ScoreWeights",
    "antipodal_grasps",
    "knn_obstacles",
    "pad_contours",
    "plan_push",
    "surface_uniformity",
]
