"""The OpenCV boundary (papers A and C): image enhancement, segmentation, contour geometry and
camera models. This is the only package that imports cv2; outputs are NumPy arrays (turn them
into JAX arrays with jnp.asarray where the math continues). Nothing here runs on the GPU machine
(the OpenCV wheels are too large to travel)."""

from jaxgrasp.perception.calibration import (
    DepthCalibration,
    hand_eye,
    target_pose_pnp,
)
from jaxgrasp.perception.camera import (
    PinholeCamera,
    apply_homography,
    camera_to_base,
    fov_from_dfov,
    homography,
)
from jaxgrasp.perception.detect import ColourDetector, Detection, Detector
from jaxgrasp.perception.enhance import clahe
from jaxgrasp.perception.geometry import (
    ShapeMoments,
    long_side_angle,
    orientation_class,
    shape_moments,
)
from jaxgrasp.perception.localize import TopFace, stereo_depth, top_face
from jaxgrasp.perception.segment import (
    clean_mask,
    colour_marker,
    largest_contour,
    mask_in_box,
    mask_iou,
    otsu_mask,
    square_roi,
)
from jaxgrasp.perception.stereo import (
    block_matching_disparity,
    depth_from_disparity,
    num_disparities_for_baseline,
    refine_subpixel,
    stereo_disparity,
)

__all__ = [
    "ColourDetector",
    "Detection",
    "Detector",
    "TopFace",
    "stereo_depth",
    "top_face",
    "DepthCalibration",
    "hand_eye",
    "target_pose_pnp",
    "PinholeCamera",
    "block_matching_disparity",
    "camera_to_base",
    "refine_subpixel",
    "ShapeMoments",
    "clahe",
    "clean_mask",
    "colour_marker",
    "depth_from_disparity",
    "fov_from_dfov",
    "homography",
    "apply_homography",
    "largest_contour",
    "long_side_angle",
    "mask_in_box",
    "mask_iou",
    "num_disparities_for_baseline",
    "orientation_class",
    "otsu_mask",
    "shape_moments",
    "square_roi",
    "stereo_disparity",
]
