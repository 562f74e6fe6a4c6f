"""Masks and contours: Otsu threshold, opening and closing, Gaussian blur of the mask, the
largest contour with CHAIN_APPROX_NONE or _SIMPLE (paper C, Sec. 3.1.3 and 3.2.1), and the
object's mask inside a detector's box (GrabCut)."""

import cv2
import numpy as np

from jaxgrasp.perception import checks


def otsu_mask(grey: np.ndarray) -> np.ndarray:
    """Foreground mask (uint8, 0 / 255) of a grey image by Otsu's threshold."""
    g = checks.image(grey, "grey", channels=(1,))
    _, m = cv2.threshold(g, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return m


def clean_mask(
    mask: np.ndarray, *, open_px: int = 5, close_px: int = 5, blur_sigma_px: float = 1.5
) -> np.ndarray:
    """Opening (removes specks), closing (fills pin holes), Gaussian blur and re-threshold at 50%
    (smooths the outline). Kernel sizes in pixels (0 skips a step)."""
    m = checks.mask(mask)
    for name, v in (("open_px", open_px), ("close_px", close_px)):
        if int(v) < 0:
            raise ValueError(f"{name} must be >= 0, got {v}")
    if blur_sigma_px < 0:
        raise ValueError(f"blur_sigma_px must be >= 0, got {blur_sigma_px}")
    out = (m > 0).astype(np.uint8) * 255
    if open_px:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (int(open_px), int(open_px)))
        out = cv2.morphologyEx(out, cv2.MORPH_OPEN, k)
    if close_px:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (int(close_px), int(close_px)))
        out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, k)
    if blur_sigma_px:
        out = cv2.GaussianBlur(out, (0, 0), float(blur_sigma_px))
        out = np.where(out >= 128, 255, 0).astype(np.uint8)
    return out


def largest_contour(mask: np.ndarray, *, approx: str = "none") -> np.ndarray:
    """Outer contour of the largest foreground region, (N, 2) int32 pixel coordinates (x, y).

    approx: "none" (every boundary pixel, CHAIN_APPROX_NONE) or "simple" (end points of straight
    runs, CHAIN_APPROX_SIMPLE).
    """
    m = checks.mask(mask)
    methods = {"none": cv2.CHAIN_APPROX_NONE, "simple": cv2.CHAIN_APPROX_SIMPLE}
    if approx not in methods:
        raise ValueError(f"approx must be one of {list(methods)}, got {approx!r}")
    contours, _ = cv2.findContours((m > 0).astype(np.uint8), cv2.RETR_EXTERNAL, methods[approx])
    if not contours:
        raise ValueError("mask has no contour")
    best = max(contours, key=cv2.contourArea)
    return best.reshape(-1, 2).astype(np.int32)


def mask_in_box(
    rgb: np.ndarray, bbox: tuple, *, margin_px: int = 8, iterations: int = 4
) -> np.ndarray:
    """The object's mask (H, W) bool inside a detector's box, for box detectors that give no
    outline: OpenCV's GrabCut, initialised with the box (outside it: background; inside:
    probably foreground), on a crop of the box grown by ``margin_px`` so that the colour model
    of the background sees the surface around the object. The largest connected region is
    kept; an empty result falls back to the box itself.

    Args:
      rgb: (H, W, 3) uint8.
      bbox: (x, y, w, h) [px] (``Detection.bbox``).
      margin_px: background border around the box [px].
      iterations: GrabCut iterations.
    """
    img = checks.image(rgb, "rgb", channels=(3,))
    H, W = img.shape[:2]
    try:
        x, y, w, h = (int(round(float(v))) for v in bbox)
    except (TypeError, ValueError):
        raise ValueError(f"bbox must be (x, y, w, h), got {bbox!r}") from None
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 - x0 < 2 or y1 - y0 < 2:
        raise ValueError(f"bbox must cover at least 2 x 2 pixels of the image, got {bbox!r}")
    if int(margin_px) < 1 or int(iterations) < 1:
        raise ValueError(f"margin_px and iterations must be >= 1, got {margin_px}, {iterations}")
    m = int(margin_px)
    cx0, cy0, cx1, cy1 = max(x0 - m, 0), max(y0 - m, 0), min(x1 + m, W), min(y1 + m, H)
    crop = np.ascontiguousarray(img[cy0:cy1, cx0:cx1, ::-1])  # GrabCut models BGR colours
    out = np.zeros((H, W), bool)
    rect = (x0 - cx0, y0 - cy0, x1 - x0, y1 - y0)
    if rect[2] >= crop.shape[1] - 1 and rect[3] >= crop.shape[0] - 1:
        out[y0:y1, x0:x1] = True  # a box filling the image leaves no background to model
        return out
    gc = np.zeros(crop.shape[:2], np.uint8)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.grabCut(crop, gc, rect, bgd, fgd, int(iterations), cv2.GC_INIT_WITH_RECT)
    fg = np.isin(gc, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
    if n < 2:
        out[y0:y1, x0:x1] = True
        return out
    keep = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    out[cy0:cy1, cx0:cx1] = labels == keep
    return out


def square_roi(box, frame_size, *, scale: float = 1.4, shift=(0.0, 0.0)) -> tuple[int, int, int]:
    """The square region of interest around a box, as the segmenter takes it: side ``scale``
    times the box's longer side, centred on the box's centre moved by ``shift`` (dx, dy) times
    the side, moved (not cut) to lie inside the frame, and no larger than the frame's shorter
    side.

    Args:
      box: (x, y, w, h) [px].
      frame_size: (width, height) [px] of the frame.

    Returns:
      (x0, y0, side) [px], integers.
    """
    try:
        x, y, w, h = (float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"box must be (x, y, w, h), got {box!r}") from None
    W, H = (int(v) for v in frame_size)
    if not (np.isfinite([x, y, w, h]).all() and w > 0 and h > 0):
        raise ValueError(f"box must be finite with w, h > 0, got {box!r}")
    if x + w <= 0 or y + h <= 0 or x >= W or y >= H:
        raise ValueError(f"box {box!r} lies outside the {W} x {H} frame")
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive, got {scale}")
    side = int(round(min(scale * max(w, h), W, H)))
    side = max(side, 2)
    cx = x + w / 2 + float(shift[0]) * side
    cy = y + h / 2 + float(shift[1]) * side
    x0 = int(np.clip(round(cx - side / 2), 0, W - side))
    y0 = int(np.clip(round(cy - side / 2), 0, H - side))
    return x0, y0, side


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Paper C's eq. (4): IoU = TP / (TP + FP + FN) of two masks of the same shape (nonzero:
    foreground); 1.0 when both are empty."""
    p, t = np.asarray(predicted) != 0, np.asarray(truth) != 0
    if p.shape != t.shape:
        raise ValueError(f"predicted and truth must have the same shape, got {p.shape}, {t.shape}")
    union = np.logical_or(p, t).sum()
    return 1.0 if union == 0 else float(np.logical_and(p, t).sum() / union)


def colour_marker(rgb: np.ndarray, hue_deg: float, *, hue_tol_deg: float = 20.0,
                  min_saturation: float = 0.5, min_value: float = 0.3,
                  min_px: int = 3) -> tuple[float, float] | None:  # fmt: skip
    """Centre (u, v) [px] of a coloured marker (a sticker, as paper B puts on the demonstrator's
    hand and the manipulated object): the centroid of the largest region of pixels whose hue
    is within ``hue_tol_deg`` of ``hue_deg`` and whose saturation and value (in [0, 1]) reach the
    minima; None when that region has fewer than ``min_px`` pixels. ``rgb``: (H, W, 3) uint8."""
    img = checks.image(rgb, "rgb", channels=(3,))
    if not 0 <= hue_tol_deg <= 180:
        raise ValueError(f"hue_tol_deg must be in [0, 180], got {hue_tol_deg}")
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)  # hue 0..255 on 360 deg
    hue = hsv[..., 0] * (360.0 / 256.0)
    d = np.abs((hue - float(hue_deg) + 180.0) % 360.0 - 180.0)
    m = (
        (d <= hue_tol_deg)
        & (hsv[..., 1] >= 255 * min_saturation)
        & (hsv[..., 2] >= 255 * min_value)
    )
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(
        m.astype(np.uint8), connectivity=8
    )
    if n < 2:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < int(min_px):
        return None
    return float(centroids[best, 0]), float(centroids[best, 1])
