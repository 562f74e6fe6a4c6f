"""Tracking the target between captures (paper C, Sec. 3.1 and Table 4): OpenCV's trackers behind
one interface, and SIFT re-acquisition of a target the tracker has lost.

Paper C compares Boosting, MIL, KCF, TLD, MedianFlow, MOSSE and CSRT and recovers a lost track
with SIFT. Some of these trackers never say that they have lost the target (they drift onto
whatever is there), so ``Tracker`` also checks each reported box against the target's look at
the start (normalised cross-correlation of grey patches, ``min_similarity``) and calls the
target lost below it; while lost it searches the whole frame for the template's SIFT keypoints
(Lowe's ratio test, a RANSAC homography) and restarts the tracker on the box they give.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from jaxgrasp.perception import checks

# paper C's Table 4, in its order; cv2.legacy holds all seven in OpenCV 5 (contrib)
TRACKERS = ("boosting", "mil", "kcf", "tld", "medianflow", "mosse", "csrt")

_CREATE = {
    "boosting": "TrackerBoosting_create",
    "mil": "TrackerMIL_create",
    "kcf": "TrackerKCF_create",
    "tld": "TrackerTLD_create",
    "medianflow": "TrackerMedianFlow_create",
    "mosse": "TrackerMOSSE_create",
    "csrt": "TrackerCSRT_create",
}


def _check_box(box, shape, name: str = "box") -> tuple[int, int, int, int]:
    """(x, y, w, h) [px] as ints, inside an image of ``shape`` and at least 4 x 4 px."""
    try:
        x, y, w, h = (int(round(float(v))) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (x, y, w, h) in pixels, got {box!r}") from None
    H, W = shape[:2]
    if w < 4 or h < 4 or x < 0 or y < 0 or x + w > W or y + h > H:
        raise ValueError(f"{name} {box!r} must lie inside the {W} x {H} image and be >= 4 x 4 px")
    return x, y, w, h


def _grey(frame, name: str = "frame") -> np.ndarray:
    img = checks.image(frame, name)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def box_iou(a, b) -> float:
    """IoU of two (x, y, w, h) boxes; 0 when either is None."""
    if a is None or b is None:
        return 0.0
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return float(inter / union) if union > 0 else 0.0


class SiftRecovery:
    """Finds a template again anywhere in a frame by its SIFT keypoints.

    Args:
      template: the target's patch (uint8 grey or BGR), e.g. the first tracked box.
      ratio: Lowe's ratio test on the two nearest descriptors.
      min_inliers: RANSAC inliers a homography needs to be believed.
    """

    def __init__(self, template: np.ndarray, *, ratio: float = 0.75, min_inliers: int = 8):
        t = _grey(template, "template")
        if min(t.shape) < 8:
            raise ValueError(f"template must be at least 8 x 8 px, got {t.shape}")
        self.sift = cv2.SIFT_create()
        self.kp, self.desc = self.sift.detectAndCompute(t, None)
        self.shape = t.shape
        self.ratio, self.min_inliers = float(ratio), int(min_inliers)
        self.matcher = cv2.BFMatcher(cv2.NORM_L2)

    @property
    def usable(self) -> bool:
        """Whether the template has enough keypoints to be found at all."""
        return self.desc is not None and len(self.kp) >= self.min_inliers

    def find(self, frame: np.ndarray) -> tuple[int, int, int, int] | None:
        """The template's box (x, y, w, h) [px] in ``frame``, or None if not found."""
        g = _grey(frame)
        if not self.usable:
            return None
        kp, desc = self.sift.detectAndCompute(g, None)
        if desc is None or len(kp) < self.min_inliers:
            return None
        pairs = self.matcher.knnMatch(self.desc, desc, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.ratio * p[1].distance]
        if len(good) < self.min_inliers:
            return None
        src = np.float32([self.kp[m.queryIdx].pt for m in good])
        dst = np.float32([kp[m.trainIdx].pt for m in good])
        Hm, inliers = cv2.findHomography(src, dst, cv2.RANSAC, 5.0)
        if Hm is None or int(inliers.sum()) < self.min_inliers:
            return None
        h, w = self.shape
        corners = cv2.perspectiveTransform(np.float32([[[0, 0]], [[w, 0]], [[w, h]], [[0, h]]]), Hm)
        if not cv2.isContourConvex(corners.astype(np.float32)):
            return None
        x0, y0 = corners[:, 0].min(0)
        x1, y1 = corners[:, 0].max(0)
        area = (x1 - x0) * (y1 - y0)
        if not 0.2 * w * h <= area <= 5.0 * w * h:  # a degenerate or exploded homography
            return None
        H, W = g.shape
        x0, y0 = max(0.0, x0), max(0.0, y0)
        x1, y1 = min(float(W), x1), min(float(H), y1)
        if x1 - x0 < 4 or y1 - y0 < 4:
            return None
        return int(x0), int(y0), int(round(x1 - x0)), int(round(y1 - y0))


@dataclasses.dataclass(frozen=True)
class TrackStep:
    """One frame's result: ``box`` (x, y, w, h) [px] or None; ``state`` 'tracked', 'lost'
    (no box) or 'recovered' (found again by SIFT this frame); ``reported_loss``: the tracker
    itself said it failed (False where only the appearance check caught it)."""

    box: tuple[int, int, int, int] | None
    state: str
    reported_loss: bool = False


class Tracker:
    """One of paper C's OpenCV trackers, with loss detection and optional SIFT recovery.

    Args:
      name: one of ``TRACKERS``.
      sift_recovery: search for the target with SIFT while it is lost.
      min_similarity: normalised cross-correlation of the tracked patch with the first one below
        which the target counts as lost (None: trust the tracker).
    """

    def __init__(
        self, name: str, *, sift_recovery: bool = True, min_similarity: float | None = 0.4
    ):
        if name not in TRACKERS:
            raise ValueError(f"name must be one of {TRACKERS}, got {name!r}")
        if min_similarity is not None and not -1.0 <= min_similarity <= 1.0:
            raise ValueError(f"min_similarity must be in [-1, 1] or None, got {min_similarity}")
        self.name = name
        self.sift_recovery = bool(sift_recovery)
        self.min_similarity = min_similarity
        self._tracker = None
        self._template = None
        self._sift = None
        self._shape = None
        self.lost = False

    def _start(self, frame: np.ndarray, box) -> None:
        self._tracker = getattr(cv2.legacy, _CREATE[self.name])()
        self._tracker.init(frame, tuple(int(v) for v in box))
        self.lost = False

    def init(self, frame: np.ndarray, box) -> None:
        """Start tracking the target in ``box`` (x, y, w, h) [px] of ``frame`` (uint8 BGR)."""
        img = checks.image(frame, "frame", channels=(3,))
        x, y, w, h = _check_box(box, img.shape)
        self._shape = img.shape
        self._template = _grey(img[y : y + h, x : x + w]).copy()
        self._sift = SiftRecovery(self._template) if self.sift_recovery else None
        self._start(img, (x, y, w, h))

    def similarity(self, frame: np.ndarray, box) -> float:
        """Normalised cross-correlation of ``box`` in ``frame`` with the first patch, both
        averaged down to 16 x 16 (a box a few pixels off still matches; another object does not)."""
        x, y, w, h = box
        if w < 2 or h < 2:
            return -1.0
        patch = _grey(frame[y : y + h, x : x + w])  # the box only: no whole-frame conversion
        small = lambda a: cv2.resize(a, (16, 16), interpolation=cv2.INTER_AREA).astype(np.float32)  # noqa: E731
        a, b = small(patch), small(self._template)
        a, b = a - a.mean(), b - b.mean()
        den = float(np.sqrt((a * a).sum() * (b * b).sum()))
        return float((a * b).sum() / den) if den > 1e-6 else -1.0

    def update(self, frame: np.ndarray) -> TrackStep:
        """Track into the next frame (uint8 BGR of the init frame's size). While the target is
        lost, SIFT searches for it first (if enabled); the OpenCV tracker keeps running too, as
        some find a target again by themselves (paper C: KCF, MOSSE)."""
        if self._tracker is None:
            raise ValueError("call init(frame, box) before update(frame)")
        img = checks.image(frame, "frame", channels=(3,))
        if img.shape != self._shape:
            raise ValueError(f"frame must be {self._shape} like the init frame, got {img.shape}")
        if self.lost and self._sift is not None:
            found = self._sift.find(img)
            if found is not None:
                self._start(img, found)
                return TrackStep(found, "recovered")
        ok, raw = self._tracker.update(img)
        box = None
        if ok:
            H, W = img.shape[:2]
            x, y, w, h = (float(v) for v in raw)
            x0, y0 = max(0, int(round(x))), max(0, int(round(y)))
            x1, y1 = min(W, int(round(x + w))), min(H, int(round(y + h)))
            box = (x0, y0, x1 - x0, y1 - y0) if x1 - x0 >= 2 and y1 - y0 >= 2 else None
        if box is None:
            self.lost = True
            return TrackStep(None, "lost", reported_loss=True)
        if self.min_similarity is not None and self.similarity(img, box) < self.min_similarity:
            self.lost = True
            return TrackStep(None, "lost")
        self.lost = False
        return TrackStep(box, "tracked")
