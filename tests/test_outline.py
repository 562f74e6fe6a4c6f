"""An object's outline from a detector's box and its angle: perception.mask_in_box (GrabCut)
judged against the polygon that drew the object, long_side_angle against the angle it was drawn
at."""

import cv2
import numpy as np
import pytest

from jaxgrasp.perception import long_side_angle, mask_in_box, shape_moments


def _scene(angle_deg: float, colour, background, seed: int):
    """A 240 x 320 textured surface with an 90 x 18 px bar at (160, 120) rotated by angle_deg
    (image axes: x right, y down); returns (rgb, true mask, bbox)."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.normal(0, 18, (240, 320, 3)).astype(np.float32), (0, 0), 1.5)
    rgb = np.clip(np.asarray(background, np.float32) + noise, 0, 255).astype(np.uint8)
    corners = cv2.boxPoints(((160.0, 120.0), (90.0, 18.0), float(angle_deg)))
    poly = np.round(corners).astype(np.int32)
    truth = np.zeros((240, 320), np.uint8)
    cv2.fillPoly(truth, [poly], 1)
    shade = np.clip(np.asarray(colour, np.float32) + rng.normal(0, 6, (240, 320, 3)), 0, 255)
    rgb[truth > 0] = shade[truth > 0].astype(np.uint8)
    x, y, w, h = cv2.boundingRect(poly)
    return rgb, truth > 0, (x - 2, y - 2, w + 4, h + 4)


@pytest.mark.parametrize(
    "angle, colour, background",
    [(0.0, (200, 40, 40), (190, 170, 120)), (35.0, (40, 60, 200), (120, 120, 120)),
     (-60.0, (70, 70, 70), (170, 160, 150)), (90.0, (230, 230, 60), (60, 90, 60))],
)  # fmt: skip
def test_the_outline_and_its_angle_come_back(angle, colour, background):
    rgb, truth, bbox = _scene(angle, colour, background, seed=int(angle) % 7)
    mask = mask_in_box(rgb, bbox)
    iou = (mask & truth).sum() / (mask | truth).sum()
    assert iou > 0.9, iou
    box_only = np.zeros_like(truth)
    x, y, w, h = bbox
    box_only[y : y + h, x : x + w] = True
    assert iou > (box_only & truth).sum() / (box_only | truth).sum()  # better than the box
    # orientation of the major axis: image y points down, so the drawn angle is theta's
    theta = np.degrees(shape_moments(mask.astype(np.uint8)).theta)
    diff = (theta - angle + 90.0) % 180.0 - 90.0
    assert abs(diff) < 2.0, (theta, angle)


def test_bad_input_is_refused():
    rgb, _, bbox = _scene(0.0, (200, 40, 40), (190, 170, 120), 0)
    with pytest.raises(ValueError, match="rgb"):
        mask_in_box(rgb.astype(np.float32), bbox)
    with pytest.raises(ValueError, match="bbox"):
        mask_in_box(rgb, (1, 2, 3))
    with pytest.raises(ValueError, match="bbox"):
        mask_in_box(rgb, (400, 10, 20, 20))  # outside the image
    with pytest.raises(ValueError, match="margin_px"):
        mask_in_box(rgb, bbox, margin_px=0)
    # a box that fills the whole image has no background to model: the box itself
    np.testing.assert_array_equal(mask_in_box(rgb, (0, 0, 320, 240)), np.ones((240, 320), bool))


@pytest.mark.parametrize("angle", [0.0, 30.0, -30.0, 60.0, 90.0, 120.0, -75.0])
@pytest.mark.parametrize("size", [(90.0, 18.0), (18.0, 90.0), (40.0, 40.0)])
def test_long_side_angle_of_drawn_rectangles(angle, size):
    """cv2.boxPoints draws side ``size[0]`` at ``angle``; the longer side's angle comes back
    modulo pi (modulo pi / 2 for the square), within the pixel grid's 1.5 deg."""
    mask = np.zeros((240, 320), np.uint8)
    cv2.fillPoly(mask, [np.round(cv2.boxPoints(((160.0, 120.0), size, angle))).astype(np.int32)], 1)
    got = np.degrees(long_side_angle(mask))
    assert -90.0 < got <= 90.0
    want = angle if size[0] >= size[1] else angle + 90.0
    period = 90.0 if size[0] == size[1] else 180.0
    diff = (got - want + period / 2) % period - period / 2
    assert abs(diff) < 1.5, (got, want)
    with pytest.raises(ValueError, match="empty"):
        long_side_angle(np.zeros((10, 10), np.uint8))
