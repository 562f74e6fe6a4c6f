"""Paper A's pick-and-place cell as an action-learning ``World``: perceive (render the
stereo-like pair, detect, localise), plan (grasp, kNN clutter analysis, the eight indicators),
act in MuJoCo (push, grasp, lift, place into the bin) and observe (re-detect, read the fingers).

Perception sees only rendered RGB images and the gripper's finger encoders; ground truth (the
object poses) is used only to score the episode (``target_in_bin``).

The plan of paper A (used without action learning, and on first attempts): the target's bounding
box centre (eqs. 25-27) at the stereo depth of its top face (eqs. 1-6, 9-12), the jaws across
the ellipse axis of eq. 17 snapped to its orientation class (horizontal / vertical / diagonals).
Corrections that action learning applies after a failure of that cause (or of that cause on the
same class in an earlier episode):

* position: localise from a close stereo pair centred above the target, at the moment centroid
  of its top face instead of the box centre;
* orientation: the best antipodal grasp of the target's contour (``jg.grasp``; centre and angle)
  instead of the snapped ellipse axis;
* obstacle: a wider clearance in the kNN test, so that near neighbours are pushed too;
* slip: grasp lower, squeeze harder (``slip_squeeze_gain``) and move slower, on the antipodal
  grasp line (a slip is a poor grasp line as often as a weak hold).

Units: metres, radians, seconds; the world frame is the arm's base frame.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import clutter
from jaxgrasp.sim import scene as scene_lib

P = jg.perception


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """Perception and planning settings (metres, radians, seconds)."""

    view_height_m: float = 0.33  # tray view: camera height above the tray bottom
    close_height_m: float = 0.24  # close view above the target (position correction)
    baseline_m: float = 0.1  # paper A's stereo-like shift
    block_size: int = 11
    max_mme: float = 0.15
    max_object_height_m: float = 0.1
    knn_k: int = 5  # paper A: the target and four neighbours
    obstacle_margin_m: float = 0.0
    obstacle_margin_corrected_m: float = 0.015
    grasp_clearance_m: float = 0.024  # added to the object's width across the jaws
    grasp_depth_m: float = 0.012  # pads' centre below the target's top face
    grasp_depth_slip_m: float = 0.024
    # after a slip the fingers squeeze this many times harder (their position gain scaled): 2
    # holds scissors grasped 15 mm off their crossing, where the gripper's own ~8 N squeeze lets
    # them turn out of the pads; above ~2.5 the soft contacts' penetration lets a thin blade
    # squirt out of the pads in the carry. 1: off (for every target, 2 gained scissors and lost
    # screwdrivers and attractors, 0.926 against 0.934 at limit 3; only for thin ones, below,
    # 0.952: README)
    slip_squeeze_gain: float = 2.0
    # ... only for a target whose top stands below this height above the tray [m] (0: every
    # target): a thin one is held by a band a few mm high, where the squeeze is what resists its
    # turning out of the pads; round and tall ones squeezed harder were pressed out. The top is
    # its class's height (``clutter.CLASSES``), for a label the catalogue lacks its stereo top:
    # the stereo top at the grasp point reads a screwdriver's 9 mm shaft in the close view
    slip_squeeze_max_top_m: float = 0.015  # scissors, wrench 8 mm, pliers 10, ring 12; pen 18
    mu: float = 0.6  # friction for the antipodal scorer
    approach_z_m: float = 0.16
    lift_z_m: float = 0.18
    consistency_px: float = 12.0  # stereo consistency scale of the localisation indicator
    # compare a box cut by the image border by its uncut edges (``stereo_consistency``), not by
    # its centre (off by default: the committed runs scored centres; README)
    consistency_cut_edges: bool = False
    round_eccentricity: float = 0.6  # below: orientation does not matter
    gripper_length_m: float = 0.14  # flange to the pads' centre
    grasp_candidates: int = 16  # antipodal candidates checked for free finger placements
    retry_exclusion_m: float = 0.008  # a new grasp differs from a failed one by this much ...
    retry_exclusion_rad: float = 0.35  # ... or by this angle
    # with the slip correction, a target seen in neither the requested view nor the tray view
    # is looked for from this height above the middle of the carry path (tray -> bin): a
    # target dropped in the carry lies on the table there
    search_height_m: float = 0.5
    # with the slip correction, a neighbour resting on the target (``_pin_push``) is pushed off
    pin_contact_px: int = 10  # border pixels it shares with the target's mask
    pin_excess_min_m: float = 0.004  # its top above its class's height
    pin_push_m: float = 0.06  # push length
    pin_push_gap_m: float = 0.004  # the rear pad's start behind its near edge
    pin_push_clearance_m: float = 0.004  # the pad's bottom above the target's top
    pin_push_rounds: int = 3  # pin pushes per cycle at most, each after a new look
    # with pin_removal, a neighbour seen resting on the target is picked up and set down on the
    # table pin_aside_m beyond the tray's -y wall (out of the tray view) instead of pushed
    pin_removal: bool = False
    pin_aside_m: float = 0.22
    # after a slip, the balanced grasp of a shape balanced about its centroid is also tried
    # turned by +-k balanced_turn_rad, k = 1 .. balanced_turns (``balanced_grasps``; 0: off,
    # the default: with 3, scissors gained and wrenches lost, no net gain; README)
    balanced_turns: int = 0
    balanced_turn_rad: float = 0.26
    # ... and only if the target's mask covers at least this share of its class's footprint
    # (``clutter.ObjectClass.footprint_area_m2``; 0, the default: no check): a partly hidden
    # target's mask has its centroid off the centre of mass (with 0.8, limit 3 0.946: README)
    balanced_turns_min_seen: float = 0.0
    # a descent that stops this far above its commanded height stood on something: a grasp
    # whose jaws then close on nothing failed for an obstacle, not for its position
    blocked_descent_m: float = 0.01
    # the palm (the bar that carries the fingers, as long as the full opening) comes down with
    # the pads: with palm_check, a neighbour under it taller than its underside less
    # palm_clearance_m counts against the obstacle clearance and is pushed out of its reach
    # (off by default: tried in ../experiments/results/action_learning_cpu_tries/palm_check/)
    palm_check: bool = False
    palm_clearance_m: float = 0.003
    palm_contact_px: int = 20  # pixels of a neighbour under the palm's footprint that count
    palm_push_beyond_m: float = 0.015  # a palm push leaves the neighbour this far out of reach

    def __post_init__(self):
        # every setting is a length, angle, count, scale or time: finite and >= 0 (a negative
        # blocked_descent_m, say, would call every empty close an obstacle)
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"WorldConfig.{f.name} must be finite and >= 0, got {v}")
        if self.slip_squeeze_gain <= 0:
            raise ValueError(
                f"WorldConfig.slip_squeeze_gain must be > 0, got {self.slip_squeeze_gain}"
            )


def squeeze_gain(
    cfg: WorldConfig, corrections: frozenset, z_top_m: float, label: str | None = None
) -> float:
    """The fingers' gain factor of a grasp: ``cfg.slip_squeeze_gain`` with the slip correction
    for a target whose top stands below ``cfg.slip_squeeze_max_top_m`` above the tray (any
    target if that is 0), else 1. The top: the height of ``label``'s class in
    ``clutter.CLASSES``, or ``z_top_m`` [m] (the stereo top) for a label it lacks."""
    cls = clutter.CLASSES.get(label) if label is not None else None
    top_m = 2 * cls.half_height if cls is not None else z_top_m
    thin = cfg.slip_squeeze_max_top_m == 0 or top_m < cfg.slip_squeeze_max_top_m
    return cfg.slip_squeeze_gain if "slip" in corrections and thin else 1.0


def _yaw_of_image_dir(R_base_cam: np.ndarray, theta_img: float) -> float:
    v = R_base_cam @ np.array([np.cos(theta_img), np.sin(theta_img), 0.0])
    return float(np.arctan2(v[1], v[0]))


def stereo_consistency(
    bbox_left, bbox_right, disparity_px: float, image_wh: tuple[int, int] | None, scale_px: float
) -> float:
    """How well a target's box in the right image of paper A's stereo-like pair agrees with its
    box in the left image moved ``disparity_px`` (d = f b / Z) to the left: exp(-e / scale_px) in
    (0, 1], e [px] the distance between the two boxes' centres.

    On an axis where either box is cut by the image border (a long object seen from the close
    view runs out of the right image), its centre is not the object's: e is taken there between
    the box edges that both images show, and the axis adds nothing if each end is cut in one of
    them. ``bbox_*``: (x, y, w, h) [px]; ``image_wh``: (W, H) [px], or None: centres alone
    (paper A's boxes, whatever the border does)."""
    if not (np.isfinite(disparity_px) and scale_px > 0):
        raise ValueError(
            f"need a finite disparity_px and scale_px > 0, got {disparity_px}, {scale_px}"
        )
    err = []
    for axis, shift in ((0, disparity_px), (1, 0.0)):
        lo_l, lo_r = bbox_left[axis], bbox_right[axis]
        hi_l, hi_r = lo_l + bbox_left[axis + 2], lo_r + bbox_right[axis + 2]
        # (a box touching the border may be cut by it)
        cut_lo = image_wh is not None and (lo_l <= 0 or lo_r <= 0)
        cut_hi = image_wh is not None and (hi_l >= image_wh[axis] or hi_r >= image_wh[axis])
        if not (cut_lo or cut_hi):
            err.append(0.5 * (lo_r + hi_r) - (0.5 * (lo_l + hi_l) - shift))
        elif not cut_lo:
            err.append(lo_r - (lo_l - shift))
        elif not cut_hi:
            err.append(hi_r - (hi_l - shift))
    return float(np.exp(-np.linalg.norm(err) / scale_px)) if err else 1.0


def _snap(theta: float) -> float:
    """Paper A eq. 17's four classes: the angle of the class centre (0, +-45, 90 deg)."""
    return float(np.deg2rad(45.0 * np.round(np.rad2deg(theta) / 45.0)))


def _ray_plane(uv, T_base_cam: np.ndarray, cam, z_plane: float) -> np.ndarray:
    """Base-frame point where the pixel ray meets the horizontal plane z = z_plane."""
    d_cam = cam.backproject(np.asarray(uv, float), np.array(1.0))
    d = T_base_cam[:3, :3] @ d_cam
    o = T_base_cam[:3, 3]
    s = (z_plane - o[2]) / d[2]
    return o + s * d


@functools.cache
def _antipodal_scorer(mu: float, gripper_width_m: float, pad_length_m: float, top_k: int):
    """The jitted antipodal scorer of one gripper and setting, shared by every world built with
    them (a world per test or per worker would otherwise compile its own)."""
    return jax.jit(
        lambda pts, m, s: jg.grasp.antipodal_grasps(
            pts,
            mask=m,
            scale=s,
            mu=mu,
            gripper_width=gripper_width_m,
            pad_length=pad_length_m,
            top_k=top_k,
        )
    )


# jg.ik on a chain passed as an argument (a pytree): one compile for every world of a robot
_ik_flange = jax.jit(lambda chain, T, key: jg.ik(chain, T, key=key))


def _chain(first: dict | None, then: dict | None) -> dict | None:
    """Push ``then`` after the chain of pushes ``first`` (None: none) (each may hold the next
    under "then")."""
    if first is None or then is None:
        return then if first is None else first
    return {**first, "then": _chain(first.get("then"), then)}


def _without(chain: dict | None, label: str) -> dict | None:
    """The chain of pushes less those that move the neighbour ``label``."""
    if chain is None:
        return None
    rest = _without(chain.get("then"), label)
    if chain["label"] == label:
        return rest
    head = {k: v for k, v in chain.items() if k != "then"}
    return head if rest is None else {**head, "then": rest}


def _check_mask_scale(mask, m_per_px) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"mask must be a 2-D image, got shape {mask.shape}")
    if not (np.isfinite(m_per_px) and m_per_px > 0):
        raise ValueError(f"m_per_px must be finite and > 0, got {m_per_px}")
    return mask.astype(bool)


def balanced_grasp(
    mask: np.ndarray,
    centroid,
    close_dir: float,
    m_per_px: float,
    pad_half_length_m: float,
    flat_tol_px: float = 1.5,
):
    """The grasp closing along ``close_dir`` [rad, image] whose line of contacts passes
    nearest the ``mask``'s centroid (uv [px]; the centre of mass of a flat part): no gravity
    torque about the jaws' axis, which rigid pads (point contacts, no torsional friction)
    cannot resist.

    The grasp centre slides along the jaws by s (1 px steps, within the mask's extent). A pad
    spans the band a pad's half length [m] either side of the grasp line; it touches the mask's
    outermost edge there: the whole band if that edge is flat (a line fitted to its profile
    rises less than ``flat_tol_px`` over the band), else the end of the band where the edge
    sticks out. The contact line runs through the two pads' contacts. For a box, a cross or a
    ring that is the grasp through the centroid (s = 0); for two handles in a V it slides
    towards the narrow end by about a pad's half length, so that the pads touch the wide end of
    their band at the centroid (in physics the centroid grasp of pliers slips, the balanced one
    holds: tests/test_action_learning.py). Ties (half a pixel) go to the smallest |s|.
    Returns (p1, p2 [px], width [m]) or None (no mask pixels across the centroid)."""
    mask = _check_mask_scale(mask, m_per_px)
    if not np.all(np.isfinite(centroid)) or not np.isfinite(close_dir):
        raise ValueError(f"centroid and close_dir must be finite, got {centroid}, {close_dir}")
    if not (np.isfinite(pad_half_length_m) and pad_half_length_m > 0):
        raise ValueError(f"pad_half_length_m must be finite and > 0, got {pad_half_length_m}")
    yy, xx = np.nonzero(mask)
    d = np.stack([xx - centroid[0], yy - centroid[1]], -1).astype(float)
    u = np.array([np.cos(close_dir), np.sin(close_dir)])
    v = np.array([-u[1], u[0]])
    along, off = d @ u, d @ v
    half = pad_half_length_m / m_per_px
    if along.size == 0 or not (np.abs(off) <= half).any():
        return None
    # the edge profile: outermost pixel on either side per 1 px bin of ``off``
    r = np.round(off).astype(int)
    r0 = int(r.min())
    n_bins = int(r.max()) - r0 + 1
    e_lo = np.full(n_bins, np.inf)
    e_hi = np.full(n_bins, -np.inf)
    np.minimum.at(e_lo, r - r0, along)
    np.maximum.at(e_hi, r - r0, along)
    bins = np.arange(n_bins, dtype=float) + r0

    def contact(sel, edge):
        """Where a pad pressing on ``edge`` (outward positive) within bins ``sel`` touches."""
        b, e = bins[sel], edge[sel]
        if b.size < 2 or np.ptp(b) == 0:
            return float(b.mean())
        slope = np.polyfit(b, e, 1)[0]
        if abs(slope) * (b.max() - b.min()) < flat_tol_px:
            return float(b.mean())  # a flat face: contacts over the whole pad
        return float(b.max() if slope > 0 else b.min())

    reach = max(float(np.abs(off).max()) - half, 0.0)
    best = None
    for s in np.arange(-np.floor(reach), np.floor(reach) + 1.0):  # a few hundred, host side
        sel = np.isfinite(e_lo) & (np.abs(bins - s) <= half)
        if not sel.any():
            continue
        imbalance = abs(0.5 * (contact(sel, -e_lo) + contact(sel, e_hi)))
        key = (np.round(2 * imbalance), abs(s))  # half a pixel, then nearest the centroid
        if best is None or key < best[0]:
            best = (key, s, float(e_lo[sel].min()), float(e_hi[sel].max()))
    if best is None:
        return None
    _, s, lo, hi = best
    c = np.asarray(centroid, float) + s * v
    return c + (lo - 0.5) * u, c + (hi + 0.5) * u, float((hi - lo + 1) * m_per_px)


def balanced_grasps(
    mask: np.ndarray,
    centroid,
    close_dir: float,
    m_per_px: float,
    pad_half_length_m: float,
    *,
    turn_rad: float = 0.0,
    turns: int = 0,
    max_width_m: float = np.inf,
):
    """``balanced_grasp`` closing along ``close_dir`` [rad, image] and, for a shape balanced
    about its centroid, the same grasp turned by +-k ``turn_rad``, k = 1 .. ``turns``.

    Balanced about its centroid: the first grasp's centre lies within half a pad's half length
    of the centroid (a cross, a bar, a ring: any line through the centroid balances it; not a V
    such as pliers, whose balanced grasp slides towards the narrow end and, turned, balances
    nothing: in physics, pliers alone held only at close_dir, scissors at 0, 15, 30 and 45 deg
    and a wrench at 0-60 deg, ``tests/test_action_learning.py``). Turned grasps whose centre
    leaves that bound or whose width exceeds ``max_width_m`` are left out (the first is kept
    whatever its width). Returns [((p1, p2
    [px], width [m]), turn [rad]), ...], the unturned grasp first, then by turn; [] if there is
    no mask across the centroid."""
    if not (isinstance(turns, (int, np.integer)) and turns >= 0):
        raise ValueError(f"turns must be an integer >= 0, got {turns!r}")
    if not (np.isfinite(turn_rad) and turn_rad >= 0):
        raise ValueError(f"turn_rad must be finite and >= 0, got {turn_rad}")
    if not max_width_m > 0:  # NaN fails too (inf: no bound)
        raise ValueError(f"max_width_m must be > 0, got {max_width_m}")
    first = balanced_grasp(mask, centroid, close_dir, m_per_px, pad_half_length_m)
    if first is None:
        return []
    out = [(first, 0.0)]
    bound_px = 0.5 * pad_half_length_m / m_per_px
    c = np.asarray(centroid, float)
    if np.linalg.norm(0.5 * (first[0] + first[1]) - c) > bound_px:
        return out
    for k in range(1, turns + 1):
        for sign in (1.0, -1.0):
            turned = close_dir + sign * k * turn_rad
            g = balanced_grasp(mask, c, turned, m_per_px, pad_half_length_m)
            if g is None or g[2] > max_width_m:
                continue
            if np.linalg.norm(0.5 * (g[0] + g[1]) - c) <= bound_px:
                out.append((g, k * turn_rad))
    return out


def rim_grasps(
    mask: np.ndarray, m_per_px: float, pad_area_m2: float, max_width_m: float, n_dirs: int = 16
) -> list:
    """Grasps across the band around the largest hole of ``mask`` (a ring), one pad in the
    hole: along n_dirs rays from the hole's centroid, p1 on the hole's edge and p2 on the outer
    edge, kept if narrower than max_width_m. Holes smaller than twice a pad's footprint
    (pad_area_m2) are ignored. Returns [(p1, p2 [px], width [m]), ...] (empty: no hole)."""
    import cv2

    mask = _check_mask_scale(mask, m_per_px)
    contours, hier = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hier is None:
        return []
    holes = [c for c, h in zip(contours, hier[0], strict=True) if h[3] >= 0]
    holes = [c for c in holes if cv2.contourArea(c) > 2 * pad_area_m2 / m_per_px**2]
    if not holes:
        return []
    hole = max(holes, key=cv2.contourArea)
    mo = cv2.moments(hole)
    h = np.array([mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]])
    r = np.arange(0.0, float(max(mask.shape)), 0.5)  # distances along a ray [px]
    out = []
    for phi in np.linspace(0.0, 2 * np.pi, n_dirs, endpoint=False):  # a few rays, host side
        d = np.array([np.cos(phi), np.sin(phi)])
        pts = np.round(h[None] + r[:, None] * d[None]).astype(int)
        ok = (pts[:, 0] >= 0) & (pts[:, 0] < mask.shape[1]) & (pts[:, 1] >= 0)
        ok &= pts[:, 1] < mask.shape[0]
        on = np.zeros(r.shape, bool)
        on[ok] = mask[pts[ok, 1], pts[ok, 0]]
        if not on.any():
            continue
        i_in = int(np.argmax(on))  # the hole's edge
        after = ~on[i_in:]
        if not after.any():
            continue
        i_out = i_in + int(np.argmax(after))  # the outer edge
        w = (r[i_out] - r[i_in]) * m_per_px
        if w < max_width_m:
            out.append((h + r[i_in] * d, h + r[i_out] * d, float(w)))
    return out


def contact_quality(mask: np.ndarray, p1, p2, smoothing_px: float = 2.0) -> float:
    """How well a two-pad grasp closing from ``p1`` to ``p2`` (uv [px], on the ``mask``'s
    edges) pushes along the surface normals: min(<u, -n1>, <-u, -n2>) clipped to [0, 1], with u
    the unit line p1 -> p2 and n1, n2 the outward normals (the gradient of the mask smoothed
    by a Gaussian of ``smoothing_px``, read at the two points). 1: the line runs along both
    normals; below cos(atan(mu)): it leaves a friction cone of friction mu. The friction term
    of ``jg.grasp.antipodal_grasps``, for grasps the contour scorer does not produce (a rim
    grasp, with one pad in a hole, pushes on the hole's edge)."""
    import cv2

    mask = _check_mask_scale(mask, 1.0)
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    if p1.shape != (2,) or p2.shape != (2,) or not np.all(np.isfinite([*p1, *p2])):
        raise ValueError(f"p1 and p2 must be finite uv points (2,), got {p1}, {p2}")
    if not (np.isfinite(smoothing_px) and smoothing_px > 0):
        raise ValueError(f"smoothing_px must be finite and > 0, got {smoothing_px}")
    d = p2 - p1
    if np.linalg.norm(d) < 1e-9:
        return 0.0
    u = d / np.linalg.norm(d)
    blur = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), smoothing_px)
    gy, gx = np.gradient(blur)

    def outward(p):
        i = np.clip(np.round(p[::-1]).astype(int), 0, np.array(mask.shape) - 1)
        g = np.array([gx[i[0], i[1]], gy[i[0], i[1]]])
        n = np.linalg.norm(g)
        return -g / n if n > 1e-9 else None  # the mask falls off outwards

    n1, n2 = outward(p1), outward(p2)
    if n1 is None or n2 is None:
        return 0.0  # a point away from any edge: no contact to push on
    return float(np.clip(min(u @ -n1, -u @ -n2), 0.0, 1.0))


class PickPlaceWorld:
    """The cell behind ``jaxgrasp.learning.action_learning.run_episode``.

    Args:
      cell: the simulated cell; cfg: settings; detector: any ``jg.perception.Detector``
        (default: the colour detector of the cell's classes).
    """

    def __init__(
        self,
        cell: clutter.ClutterCell,
        cfg: WorldConfig = WorldConfig(),  # noqa: B008
        detector: P.Detector | None = None,
    ):
        self.cell, self.cfg = cell, cfg
        self.detector = detector or P.ColourDetector(
            {c: clutter.CLASSES[c].hue_deg for c in clutter.CLASS_NAMES}
        )
        self.cam = cell.camera_model
        self._tray_q = cell.view_pair_q(cell.cfg.tray_center, cfg.view_height_m, cfg.baseline_m)
        path_xy = 0.5 * (np.asarray(cell.cfg.tray_center) + np.asarray(cell.cfg.bin_center))
        try:
            self._path_q = cell.view_pair_q(path_xy, cfg.search_height_m, cfg.baseline_m)
        except ValueError:  # a cell whose carry path the arm cannot look down on: no search
            self._path_q = None
        self.target: int | None = None
        self.last_xy: np.ndarray | None = None
        self._failed: list = []
        self._pin_pushes = 0  # pin pushes since the last grasp (logged with its outcome)
        self._set_aside_count = 0
        g = cell.gripper
        self._stroke = 0.5 * g.max_opening
        self._grasp_fn = _antipodal_scorer(
            cfg.mu, g.max_opening - 0.01, 2 * g.pad_half[0], cfg.grasp_candidates
        )
        self._flange = cell.chain.flange()
        tx, ty = cell.cfg.tray_center
        hx, hy = cell.cfg.tray_half
        self._tray_lo = jnp.array([tx - hx + 0.03, ty - hy + 0.03])
        self._tray_hi = jnp.array([tx + hx - 0.03, ty + hy - 0.03])

    # --- episodes ----------------------------------------------------------------------------
    @property
    def target_label(self) -> str:
        return self.cell.classes[self.target]

    def new_episode(self, rng: np.random.Generator, n_objects: int) -> str:
        self.target = self.cell.reset(rng, n_objects)
        self.last_xy = None
        self._failed = []  # (xy, closing direction yaw) of this episode's failed grasps
        self._pin_pushes = 0
        self._set_aside_count = 0  # neighbours set aside this episode
        return self.target_label

    def target_in_bin(self) -> bool:
        """Ground truth: the episode's success."""
        return self.cell.in_bin(self.target)

    # --- perception --------------------------------------------------------------------------
    def _view(self, close_view: bool):
        if close_view and self.last_xy is not None:
            try:
                return self.cell.view_pair_q(
                    self.last_xy, self.cfg.close_height_m, self.cfg.baseline_m
                ), True
            except ValueError:  # out of the arm's reach: fall back to the tray view
                pass
        return self._tray_q, False

    def perceive(self, close_view: bool = False) -> dict:
        """Render the pair, detect in both images, localise the target. Returns a dict with the
        detections (left), the target's detection (or None), its depth map and view."""
        pair, close = self._view(close_view)
        return self._perceive_from(pair, close)

    def search(self, per: dict) -> dict:
        """``per`` if it saw the target, else the first of the tray view (if ``per`` was a close
        view) and the carry-path view that does (or the last one tried)."""
        views = ([self._tray_q] if per["close"] else []) + (
            [self._path_q] if self._path_q is not None else []
        )
        for pair in views:
            if per["target"] is not None:
                break
            per = self._perceive_from(pair, False)
        return per

    def _perceive_from(self, pair, close: bool) -> dict:
        q_l, q_r = pair
        left = self.cell.render(q_l, rgb_only=True).rgb
        right = self.cell.render(q_r, rgb_only=True).rgb
        det_l = self.detector.detect(left)
        det_r = {d.label: d for d in self.detector.detect(right)}
        T_bc = scene_lib.camera_pose(self.cell.chain, q_l, self.cell.T_flange_cam)
        target = next((d for d in det_l if d.label == self.target_label), None)
        return {
            "left": left,
            "right": right,
            "detections": det_l,
            "right_by_label": det_r,
            "target": target,
            "q_left": q_l,
            "T_base_cam": T_bc,
            "close": close,
        }

    # --- planning ----------------------------------------------------------------------------
    def plan(
        self, corrections: frozenset, failures: frozenset, *, close_view: bool
    ) -> al.Plan | None:
        cfg, cam, cell = self.cfg, self.cam, self.cell
        per = self.perceive(close_view or "position" in corrections)
        if per["target"] is None and "slip" in corrections:
            per = self.search(per)  # dropped in the carry? it lies between the tray and the bin
        det = per["target"]
        if det is None:
            return None
        T_bc = per["T_base_cam"]
        h_cam = float(T_bc[2, 3])
        ys = np.nonzero(det.mask.any(axis=1))[0]
        ind = dict.fromkeys(al.INDICATORS, 0.0)
        ind["detection_confidence"] = det.confidence
        # depth of the target from the stereo-like pair (paper A's block matching, eqs. 9-12)
        q_l = per["q_left"]
        face, depth = None, None
        try:
            depth = P.stereo_depth(
                per["left"],
                per["right"],
                cam,
                baseline_m=cfg.baseline_m,
                z_near_m=h_cam - cfg.max_object_height_m,
                z_far_m=h_cam + 0.02,
                block_size=cfg.block_size,
                max_mme=cfg.max_mme,
                rows=(ys[0] - 2 * cfg.block_size, ys[-1] + 2 * cfg.block_size + 1),
            )
            face = P.top_face(depth, det.mask, cam)
            ind["depth_validity"] = face.valid_fraction
            z_face = face.depth_m
        except ValueError:
            z_face = h_cam - 0.015  # no depth: assume a low object on the tray bottom
        # where to grasp: paper A's box centre, or (position correction) the top face's centroid
        if "position" in corrections and face is not None:
            uv = np.array([face.mask.nonzero()[1].mean(), face.mask.nonzero()[0].mean()])
        else:
            uv = np.array(det.bbox_centre)
        p_base = P.camera_to_base(
            cam.backproject(uv, np.array(z_face)), cell.chain, q_l, cell.T_flange_cam
        )
        z_top = float(p_base[2])
        # stereo consistency: the target in the right image sits d = f b / Z to the left
        d_r = per["right_by_label"].get(det.label)
        if d_r is not None:
            wh = (per["left"].shape[1], per["left"].shape[0])
            ind["localisation_consistency"] = stereo_consistency(
                det.bbox,
                d_r.bbox,
                cam.fx * cfg.baseline_m / z_face,
                wh if cfg.consistency_cut_edges else None,
                cfg.consistency_px,
            )
        # orientation: ellipse axis (eq. 17), snapped to its class, or the antipodal grasp
        mom = P.shape_moments(det.mask.astype(np.uint8) * 255)
        m_per_px = z_face / cam.fx
        contour = P.largest_contour(det.mask.astype(np.uint8) * 255)
        pts, pmask = jg.grasp.pad_contours([contour.astype(np.float32)], n_points=512)
        g = self._grasp_fn(jnp.asarray(pts), jnp.asarray(pmask), m_per_px)
        score = float(g.score[0, 0])
        ind["grasp_quality"] = float(np.clip(score, 0.0, 1.0)) if np.isfinite(score) else 0.0
        round_ = mom.eccentricity < cfg.round_eccentricity
        antipodal = bool({"orientation", "slip", "obstacle"} & corrections)
        others_dets = [d for d in per["detections"] if d is not det]
        others_mask = np.zeros_like(det.mask)
        for d in others_dets:
            others_mask |= d.mask
        depth_below = cfg.grasp_depth_slip_m if "slip" in corrections else cfg.grasp_depth_m
        z_pad = max(z_top - depth_below, cell.gripper.pad_half[2] + 0.003)
        pick = None
        if antipodal:
            # candidates in pixels: (p1, p2, width [m]), the valid antipodal ones best first
            valid = [k for k in range(g.score.shape[1]) if bool(g.valid[0, k])]
            cands = [
                (np.asarray(g.p1[0, k]) / m_per_px, np.asarray(g.p2[0, k]) / m_per_px,
                 float(g.width[0, k]))
                for k in valid
            ]  # fmt: skip
            # rim grasps of an object with a hole (a ring): one pad in the hole, the jaws
            # across the band; after the antipodal ones, or (slip) first: across the
            # diameter a ring hangs on two point contacts and swings off the pads' lower
            # edge in the carry, the rim grasp holds it (isolated rings in physics: 12 of 12
            # against 6 of 12)
            gr = cell.gripper
            rims = rim_grasps(
                det.mask,
                m_per_px,
                pad_area_m2=4 * gr.pad_half[0] * gr.pad_half[1],
                max_width_m=gr.max_opening - cfg.grasp_clearance_m,
            )
            tiers = [2] * len(cands) + [0] * len(rims)  # (tiers rank only after a slip)
            cands += rims
            # the grasp quality indicator of each: its antipodal score, or (a grasp the contour
            # scorer does not make) how well its line runs along the contact normals
            quality = [float(g.score[0, k]) for k in valid]
            quality += [contact_quality(det.mask, a, b) for a, b, _ in rims]
            centroid = None
            if "slip" in corrections:
                # after a slip: also the grasp across the minor axis whose contacts balance
                # the centroid (no torque about the jaws; for a cross or a ring the grasp
                # through the centroid, for pliers one nearer their narrow end)
                # (and, for a shape balanced about its centroid, the same grasp turned, so
                # that one whose pads miss the neighbours may come before an unbalanced one)
                centroid = np.array(mom.centroid)
                cls = clutter.CLASSES.get(det.label)  # (another detector's label: no check)
                seen = det.area_px * m_per_px**2 / cls.footprint_area_m2 if cls else np.inf
                balanced = self._balanced(
                    det.mask, mom, m_per_px, turn=seen >= cfg.balanced_turns_min_seen
                )
                for across, turn in reversed(balanced):
                    cands.insert(0, across)
                    tiers.insert(0, 1 + 0.1 * turn)  # the least turned first
                    quality.insert(0, contact_quality(det.mask, across[0], across[1]))
            # world xy of each candidate's centre, to skip grasps that failed this episode
            c_xy = [
                P.camera_to_base(
                    cam.backproject(0.5 * (a + b), np.array(z_face)),
                    cell.chain,
                    q_l,
                    cell.T_flange_cam,
                )[:2]
                for a, b, _ in cands
            ]
            pick = self._free_candidate(
                cands, m_per_px, others_mask, det.mask, c_xy, T_bc, centroid, tiers,
                palm=(others_dets, depth, z_pad) if cfg.palm_check else None,
            )  # fmt: skip
        width, pads_free, palm_blockers, palm_free = None, None, [], 1.0
        if pick is not None:
            # the antipodal grasp in pixels whose finger placements are free of other objects
            k_pick, c_px, close_dir, width, pads_free, *palm_out = pick
            palm_blockers, palm_free = palm_out or ([], 1.0)
            q = quality[k_pick]
            ind["grasp_quality"] = float(np.clip(q, 0.0, 1.0)) if np.isfinite(q) else 0.0
            p_base = P.camera_to_base(
                cam.backproject(c_px, np.array(z_face)), cell.chain, q_l, cell.T_flange_cam
            )
            ind["orientation_certainty"] = 1.0
        else:
            axis = mom.theta if round_ else _snap(mom.theta)
            close_dir = axis + np.pi / 2  # the jaws close across the major axis
            off = abs(np.rad2deg(mom.theta) - np.rad2deg(_snap(mom.theta)))
            ind["orientation_certainty"] = 1.0 if round_ else float(1.0 - off / 22.5)
        # opening: the region's extent along the closing direction, plus clearance
        if width is None:
            yy, xx = np.nonzero(det.mask)
            proj = (xx - xx.mean()) * np.cos(close_dir) + (yy - yy.mean()) * np.sin(close_dir)
            width = float((proj.max() - proj.min() + 1) * m_per_px)
        opening = min(width + cfg.grasp_clearance_m, cell.gripper.max_opening)
        # the gripper's y axis (its closing direction) along close_dir, in the world
        yaw = _yaw_of_image_dir(T_bc[:3, :3], close_dir) - np.pi / 2
        yaw = float((yaw + np.pi / 2) % np.pi - np.pi / 2)  # jaws are symmetric
        # kNN clutter analysis over the other detections (centres on a plane 1.5 cm up)
        centres, radii = [], []
        others = [d for d in per["detections"] if d is not det]
        for d in [det] + others:
            c = _ray_plane(d.bbox_centre, T_bc, cam, 0.015)
            centres.append(c[:2])
            radii.append(np.sqrt(d.area_px / np.pi) * (h_cam - 0.015) / cam.fx)
        centres[0] = p_base[:2]
        span = 0.5 * opening + cell.gripper.pad_half[1] * 2
        margin = (
            cfg.obstacle_margin_corrected_m if "obstacle" in corrections else cfg.obstacle_margin_m
        )
        push = None
        if others:
            k = min(cfg.knn_k, len(centres))
            obs = jg.grasp.knn_obstacles(
                jnp.asarray(np.array(centres), jnp.float32),
                jnp.asarray(np.array(radii), jnp.float32),
                0,
                span_radius=span,
                k=k,
                margin=margin,
            )
            worst_overlap = float(
                np.max(np.where(np.asarray(obs.is_obstacle), np.asarray(obs.overlap), 0.0))
            )
            ind["obstacle_clearance"] = float(1.0 - np.clip(worst_overlap / span, 0.0, 1.0))
            if pads_free is not None:
                # a planned grasp line: what its two pads and its palm come down on, not
                # circles around centres
                ind["obstacle_clearance"] = pads_free * palm_free
            w = int(obs.worst)
            if w >= 0:
                slot = int(np.nonzero(np.asarray(obs.index) == w)[0][0])
                pu = jg.grasp.plan_push(
                    jnp.asarray(centres[0]),
                    jnp.asarray(centres[w]),
                    radii[w],
                    float(obs.overlap[slot]),
                    self._tray_lo,
                    self._tray_hi,
                )
                push = {
                    "start": np.asarray(pu.start),
                    "end": np.asarray(pu.end),
                    "label": others[w - 1].label,
                }
        else:
            ind["obstacle_clearance"] = 1.0
        palm_seen = None  # the label of the tallest neighbour under the palm
        if palm_blockers:
            # the palm would stand on it (the descent stops, the pads grip high or nothing):
            # push it out of the palm's reach (in place of its kNN push, which moves it less)
            d_block, top = palm_blockers[0]
            palm_seen = d_block.label
            pp = self._palm_push(d_block, top, c_px, p_base[:2], T_bc)
            if pp is not None:
                same = push is not None and push["label"] == d_block.label
                push = pp if push is None or same else _chain(push, pp)
        pin_seen = None  # the label of a neighbour seen resting on the target
        if "slip" in corrections and others and face is not None:
            # after a slip: a neighbour resting on the target holds it down while the jaws
            # lift it (it swings out of the pads): push that one off first, above the target
            pin = None
            if cfg.pin_removal:
                pin = self._pin_lift(det, others, depth, T_bc, z_top, q_l)
            if pin is None:
                pin = self._pin_push(det, others, depth, T_bc, z_top, np.array(mom.centroid))
            if pin is not None and pin.get("remove"):
                # the lift first (the view it is planned on goes stale with any push), then
                # the other pushes, less those of the neighbour it takes away
                pin_seen = pin["label"]
                push = _chain(pin, _without(push, pin["label"]))
            elif pin is not None:
                pin_seen = pin["label"]
                push = _chain(push, pin)  # after the kNN and palm pushes
        ind["reachability"] = float(
            self._reachable(p_base[:2], z_pad, yaw) and width < cell.gripper.max_opening - 0.005
        )
        ind["previous_outcome"] = 1.0 if not failures or failures <= corrections else 0.0
        self.last_xy = p_base[:2].copy()
        grasp = {
            "xy": p_base[:2].copy(),
            "z_pad": z_pad,
            "yaw": yaw,
            "opening": opening,
            "width": width,
            "slow": "slip" in corrections,
            "squeeze_gain": squeeze_gain(cfg, corrections, z_top, det.label),
        }
        return al.Plan(
            indicators=np.array([ind[k] for k in al.INDICATORS]),
            grasp=grasp,
            push=push,
            corrections=corrections,
            info={
                "close_view": per["close"],
                "z_top": z_top,
                "pin_seen": pin_seen,
                "palm_seen": palm_seen,
                "truth_xy": [float(v) for v in cell.object_pose(self.target)[:2]],
            },
        )

    def _balanced(self, mask: np.ndarray, mom, m_per_px: float, *, turn: bool = True) -> list:
        """``balanced_grasps`` of ``mask`` across its minor axis (``mom``: its shape moments),
        turned as the settings say (not at all if not ``turn``), no wider than the opening
        allows with clearance."""
        cfg, gr = self.cfg, self.cell.gripper
        return balanced_grasps(
            mask,
            np.array(mom.centroid),
            mom.theta + np.pi / 2,
            m_per_px,
            gr.pad_half[0],
            turn_rad=cfg.balanced_turn_rad,
            turns=cfg.balanced_turns if turn else 0,
            max_width_m=gr.max_opening - cfg.grasp_clearance_m,
        )

    def _pinning_neighbour(self, det, others, depth, T_bc, z_top: float):
        """The neighbour seen resting on the target and the border it shares with the
        target's mask (bool image), or None.

        A neighbour rests on the target if its mask touches the target's (at least
        ``pin_contact_px`` pixels of it within 2 px of the target's mask) and its top face
        (stereo ``depth`` [m], 10th percentile over its valid pixels, the camera looking down)
        stands higher than its class's height by more than half the target's top height
        ``z_top`` [m] (and ``pin_excess_min_m``), and by at most twice it: it lies on
        something, and it touches the target. Of those, the one with the longest shared
        border."""
        import cv2

        cfg = self.cfg
        h_cam = float(T_bc[2, 3])
        near_target = cv2.dilate(det.mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        best = None
        for d in others:
            border = near_target & d.mask
            if int(border.sum()) < cfg.pin_contact_px:
                continue
            z = depth[d.mask]
            z = z[np.isfinite(z)]
            if z.size < cfg.pin_contact_px:
                continue
            excess = h_cam - float(np.percentile(z, 10)) - 2 * clutter.CLASSES[d.label].half_height
            if not max(0.5 * z_top, cfg.pin_excess_min_m) <= excess <= 2 * z_top:
                continue  # on the tray, or on something taller than the target
            if best is None or border.sum() > best[1].sum():
                best = (d, border)
        return best

    def _pin_push(self, det, others, depth, T_bc, z_top: float, centroid_uv):
        """The push that slides the neighbour resting on the target (``_pinning_neighbour``)
        off it, or None.

        It is pushed ``pin_push_m`` along the line from the target's ``centroid_uv`` [px]
        through their shared border, away from the target (for a bar lying across a scissors'
        blade: along the blade, off its end), the rear pad starting ``pin_push_gap_m`` behind
        the neighbour's near edge with its bottom ``pin_push_clearance_m`` above the target's
        top (the tray-level push would catch the target). Returns a push dict (start, end [m,
        world xy], z_pad [m], label)."""
        cfg, cam, gr = self.cfg, self.cam, self.cell.gripper
        h_cam = float(T_bc[2, 3])
        best = self._pinning_neighbour(det, others, depth, T_bc, z_top)
        if best is None:
            return None
        d, border = best
        by, bx = np.nonzero(border)
        b_px = np.array([bx.mean(), by.mean()])
        u_img = b_px - centroid_uv
        if np.linalg.norm(u_img) < 1e-6:
            return None
        u_img = u_img / np.linalg.norm(u_img)
        # the neighbour's near edge along the push line, within the pad's length of it
        ny, nx = np.nonzero(d.mask)
        rel = np.stack([nx, ny], -1) - b_px
        half_pad_px = gr.pad_half[0] * cam.fx / max(h_cam - z_top, 1e-3)
        on_line = np.abs(rel @ np.array([-u_img[1], u_img[0]])) <= half_pad_px
        near = float(np.min(rel[on_line] @ u_img)) if on_line.any() else 0.0
        edge_xy = _ray_plane(b_px + near * u_img, T_bc, cam, z_top)[:2]
        u = _ray_plane(b_px, T_bc, cam, z_top)[:2] - _ray_plane(centroid_uv, T_bc, cam, z_top)[:2]
        u = u / max(np.linalg.norm(u), 1e-9)
        start = edge_xy - u * (gr.pad_half[1] + cfg.pin_push_gap_m)
        end = np.clip(
            start + u * cfg.pin_push_m, np.asarray(self._tray_lo), np.asarray(self._tray_hi)
        )
        return {
            "start": start,
            "end": end,
            "z_pad": z_top + cfg.pin_push_clearance_m + gr.pad_half[2],
            "label": d.label,
        }

    def _pin_lift(self, det, others, depth, T_bc, z_top: float, q_l):
        """The pick that lifts the neighbour resting on the target (``_pinning_neighbour``)
        off it and sets it down beside the tray (``_set_aside``), or None (no pin, no
        antipodal grasp of it, or none the arm reaches).

        In the trays a pin push often leaves the target pinned (the pushed neighbour also lies
        on others, or a second one rests on the target); a neighbour lifted away is gone. Its
        grasp is chosen as the target's is after a slip (rim, balanced and antipodal grasps of
        its mask; the first whose pads land neither on another object, the target included,
        nor on itself, by tier and distance to its centroid), at the median stereo depth of its
        top face, the pads' centre ``grasp_depth_slip_m`` below its top (10th percentile of the
        depth; the pads' bottom no lower than 3 mm above the tray). Returns a pick dict
        (remove: True, xy [m], yaw [rad], z_pad [m], opening [m], label)."""
        best = self._pinning_neighbour(det, others, depth, T_bc, z_top)
        if best is None:
            return None
        d = best[0]
        cfg, cam, cell, gr = self.cfg, self.cam, self.cell, self.cell.gripper
        z = depth[d.mask]
        z = z[np.isfinite(z)]
        z_face, top = float(np.median(z)), float(T_bc[2, 3]) - float(np.percentile(z, 10))
        m_per_px = z_face / cam.fx
        contour = P.largest_contour(d.mask.astype(np.uint8) * 255)
        pts, pmask = jg.grasp.pad_contours([contour.astype(np.float32)], n_points=512)
        g = self._grasp_fn(jnp.asarray(pts), jnp.asarray(pmask), m_per_px)
        # the candidates and their order are the slip correction's (those that hold the
        # classes in isolation): rim grasps, the balanced grasp across the minor axis, the
        # contour's antipodal grasps, the free one nearest the centroid first
        mom = P.shape_moments(d.mask.astype(np.uint8) * 255)
        centroid = np.array(mom.centroid)
        rims = rim_grasps(
            d.mask,
            m_per_px,
            pad_area_m2=4 * gr.pad_half[0] * gr.pad_half[1],
            max_width_m=gr.max_opening - cfg.grasp_clearance_m,
        )
        balanced = self._balanced(d.mask, mom, m_per_px)
        cands = [
            (np.asarray(g.p1[0, k]) / m_per_px, np.asarray(g.p2[0, k]) / m_per_px,
             float(g.width[0, k]))
            for k in range(g.score.shape[1]) if bool(g.valid[0, k])
        ]  # fmt: skip
        tiers = [1 + 0.1 * turn for _, turn in balanced] + [2] * len(cands) + [0] * len(rims)
        cands = [b for b, _ in balanced] + cands + rims
        if not cands:
            return None

        def to_base(uv):
            return P.camera_to_base(
                cam.backproject(uv, np.array(z_face)), cell.chain, q_l, cell.T_flange_cam
            )

        blocked = np.zeros_like(d.mask)
        for o in [det, *others]:
            if o is not d:
                blocked |= o.mask
        c_xy = [to_base(0.5 * (a + b))[:2] for a, b, _ in cands]
        pick = self._free_candidate(cands, m_per_px, blocked, d.mask, c_xy, T_bc, centroid, tiers)
        if pick is None:
            return None
        _, c_px, close_dir, width, _ = pick
        xy = to_base(c_px)[:2]
        yaw = _yaw_of_image_dir(T_bc[:3, :3], close_dir) - np.pi / 2
        yaw = float((yaw + np.pi / 2) % np.pi - np.pi / 2)
        z_pad = max(top - cfg.grasp_depth_slip_m, gr.pad_half[2] + 0.003)
        if not self._reachable(xy, z_pad, yaw):
            return None
        return {
            "remove": True,
            "xy": xy,
            "yaw": yaw,
            "z_pad": z_pad,
            "opening": min(width + cfg.grasp_clearance_m, gr.max_opening),
            "label": d.label,
        }

    def aside_xy(self, k: int) -> np.ndarray:
        """Where the k-th neighbour lifted off the target this episode is set down [m, world
        xy]: on the table ``pin_aside_m`` beyond the tray's -y wall, three places 70 mm apart
        along x (the bin is beyond the +y side)."""
        (tx, ty), (_, hy) = self.cell.cfg.tray_center, self.cell.cfg.tray_half
        return np.array([tx + 0.07 * (k % 3 - 1), ty - hy - self.cfg.pin_aside_m])

    def _free_candidate(
        self,
        cands,
        m_per_px: float,
        others: np.ndarray,
        target: np.ndarray,
        centres_xy,
        T_bc,
        centroid,
        tiers,
        palm=None,
    ):
        """The first of ``cands`` ((p1, p2 [px], width [m]), best first) whose two finger
        pads, at the opening they descend with, land on no blocked pixels (``others``: other
        objects, and ``target``; fewest such pixels if none is free), skipping candidates within
        ``retry_exclusion`` of a grasp that failed this episode (reflection: do not repeat a
        failed grasp). With ``centroid`` (uv [px]; the slip correction) the free candidate of
        the lowest tier (``tiers``, one per candidate), then nearest to the centroid, wins
        instead of the first: less torque about the jaws. Returns (index into cands, centre uv
        [px], closing direction [rad, image], width [m], share of the pads' footprints free of
        ``others``) or None. With ``palm`` (the other detections, the stereo depth [m] or None,
        the pads' height z_pad [m]) the tuple ends with the chosen grasp's palm blockers and the
        share of its palm footprint free of them (``_palm_blockers``): the grasp stays the one
        the pads choose (one moved off for the palm's sake slips where the pads chose well),
        and a blocker is pushed out of the way instead."""
        best, best_key = None, None
        blocked = others | target
        for k, (p1, p2, w_m) in enumerate(cands):
            u = (p2 - p1) / max(np.linalg.norm(p2 - p1), 1e-9)
            yaw_k = _yaw_of_image_dir(T_bc[:3, :3], float(np.arctan2(u[1], u[0])))
            if self._failed_before(centres_xy[k], yaw_k):
                continue
            c = 0.5 * (p1 + p2)
            hits, hits_others, n_px = 0, 0, 0
            for m in self._pad_masks(p1, p2, w_m, m_per_px, target.shape):
                hits += int((m & blocked).sum())
                hits_others += int((m & others).sum())
                n_px += int(m.sum())
            if centroid is None:
                key = (hits, 0, 0.0)
            else:
                key = (hits, tiers[k], float(np.linalg.norm(c - centroid)))
            if best_key is None or key < best_key:
                free = 1.0 - hits_others / max(n_px, 1)
                best, best_key = (k, c, float(np.arctan2(u[1], u[0])), w_m, free), key
                best_yaw = yaw_k
            if hits == 0 and centroid is None:
                break  # candidates come best-scored first
        if palm is not None and best is not None:
            best = (*best, *self._palm_blockers(centres_xy[best[0]], best_yaw, T_bc, *palm))
        return best

    def _failed_before(self, xy, yaw_close: float) -> bool:
        """Whether a grasp at world ``xy`` [m] closing along world yaw ``yaw_close`` [rad] lies
        within ``retry_exclusion_m`` and ``retry_exclusion_rad`` of one that failed this
        episode (reflection: a failed grasp is not repeated)."""
        cfg = self.cfg
        return any(
            np.linalg.norm(np.asarray(xy) - f_xy) < cfg.retry_exclusion_m
            and abs((yaw_close - f_yaw + np.pi / 2) % np.pi - np.pi / 2) < cfg.retry_exclusion_rad
            for f_xy, f_yaw in self._failed
        )

    def _pad_masks(self, p1, p2, w_m: float, m_per_px: float, shape) -> tuple:
        """The two finger pads' footprints (bool images of ``shape``) for the grasp across
        ``p1``-``p2`` [px] of an object ``w_m`` [m] wide, at the opening the pads descend with
        (width plus ``grasp_clearance_m``), ``m_per_px`` [m/px] at the target's top."""
        import cv2

        gr = self.cell.gripper
        pad_l = gr.pad_half[0] / m_per_px  # half length of a pad, along the jaw [px]
        pad_t = gr.pad_half[1] * 2 / m_per_px  # thickness [px]
        p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
        u = (p2 - p1) / max(np.linalg.norm(p2 - p1), 1e-9)
        v = np.array([-u[1], u[0]])
        c = 0.5 * (p1 + p2)
        half_open = 0.5 * (w_m + self.cfg.grasp_clearance_m) / m_per_px
        pads = []
        for sgn in (-1.0, 1.0):
            inner = c + sgn * u * half_open
            outer = inner + sgn * u * pad_t
            poly = np.array(
                [inner + v * pad_l, inner - v * pad_l, outer - v * pad_l, outer + v * pad_l]
            )
            m = np.zeros(shape, np.uint8)
            cv2.fillConvexPoly(m, np.round(poly).astype(np.int32), 1)
            pads.append(m.astype(bool))
        return tuple(pads)

    def _palm_blockers(self, xy, yaw_close: float, T_bc, others, depth, z_pad: float):
        """The neighbours the palm would come down on, for a grasp at world ``xy`` [m] closing
        along world yaw ``yaw_close`` [rad] with the pads' centre at ``z_pad`` [m].

        The palm's footprint (a bar as long as the full opening plus both pads, along the
        closing direction, a pad's length across) is projected into the left image at the
        height of its underside; a neighbour (``others``: detections) with at least
        ``palm_contact_px`` pixels in it blocks if its top stands higher than that underside
        less ``palm_clearance_m``: its class's height on the tray bottom, or higher where the
        stereo ``depth`` [m] (None: none) of those pixels says so (it lies on something).
        Returns ([(detection, top height [m])], tallest first; the share of the footprint's
        pixels outside the blockers' masks)."""
        import cv2

        if not others:
            return [], 1.0
        cfg, gr = self.cfg, self.cell.gripper
        z_palm = z_pad + gr.pad_half[2]  # the palm's underside at the end of the descent
        along = np.array([np.cos(yaw_close), np.sin(yaw_close)])
        across = np.array([-along[1], along[0]])
        half_len, half_w = 0.5 * gr.max_opening + 2 * gr.pad_half[1], gr.pad_half[0]
        corners = np.array(
            [
                [*(np.asarray(xy) + sa * half_len * along + sb * half_w * across), z_palm]
                for sa, sb in ((1, 1), (1, -1), (-1, -1), (-1, 1))
            ]
        )
        R, t = T_bc[:3, :3], T_bc[:3, 3]
        uv = self.cam.project((corners - t) @ R)  # base -> camera frame: R^T (p - t)
        foot = np.zeros(others[0].mask.shape, np.uint8)
        cv2.fillConvexPoly(foot, np.round(uv).astype(np.int32), 1)
        foot = foot.astype(bool)
        h_cam = float(T_bc[2, 3])
        blockers, blocked = [], np.zeros_like(foot)
        for d in others:
            under = foot & d.mask
            if int(under.sum()) < cfg.palm_contact_px:
                continue
            top = 2 * clutter.CLASSES[d.label].half_height
            if depth is not None:
                z = depth[under]
                z = z[np.isfinite(z)]
                if z.size >= cfg.palm_contact_px:
                    top = max(top, h_cam - float(np.percentile(z, 10)))
            if top > z_palm - cfg.palm_clearance_m:
                blockers.append((d, top))
                blocked |= under
        blockers.sort(key=lambda b: -b[1])
        return blockers, 1.0 - float(blocked.sum()) / max(int(foot.sum()), 1)

    def _palm_push(self, d, top: float, c_px, grasp_xy, T_bc):
        """The push that moves neighbour ``d`` (a detection whose top stands ``top`` [m] high)
        out of the palm's reach around the grasp at ``c_px`` [px] (world ``grasp_xy`` [m]):
        along the line from the grasp through the neighbour's mask centroid, the rear pad
        starting ``pin_push_gap_m`` behind the neighbour's near edge on that line, the near edge
        ending ``palm_push_beyond_m`` past half the full opening plus both pads. Returns a push
        dict (start, end [m, world xy], label) or None (nothing of it on the line)."""
        cfg, cam, gr = self.cfg, self.cam, self.cell.gripper
        h_cam = float(T_bc[2, 3])
        ny, nx = np.nonzero(d.mask)
        u_img = np.array([nx.mean(), ny.mean()]) - np.asarray(c_px)
        if np.linalg.norm(u_img) < 1e-6:
            return None
        u_img = u_img / np.linalg.norm(u_img)
        rel = np.stack([nx, ny], -1) - np.asarray(c_px)
        half_pad_px = gr.pad_half[0] * cam.fx / max(h_cam - 0.5 * top, 1e-3)
        on_line = (np.abs(rel @ np.array([-u_img[1], u_img[0]])) <= half_pad_px) & (rel @ u_img > 0)
        if not on_line.any():
            return None
        near = float(np.min(rel[on_line] @ u_img))
        edge_xy = _ray_plane(np.asarray(c_px) + near * u_img, T_bc, cam, 0.5 * top)[:2]
        u = edge_xy - np.asarray(grasp_xy)
        e = float(np.linalg.norm(u))
        if e < 1e-6:
            return None
        u = u / e
        reach = 0.5 * gr.max_opening + 2 * gr.pad_half[1]
        back = gr.pad_half[1] + cfg.pin_push_gap_m
        start = edge_xy - u * back
        travel = back + max(reach + cfg.palm_push_beyond_m - e, 0.0)
        end = np.clip(start + u * travel, np.asarray(self._tray_lo), np.asarray(self._tray_hi))
        return {"start": start, "end": end, "label": d.label}

    def _reachable(self, xy, z_pad: float, yaw: float) -> bool:
        """Whether the arm's flange reaches the grasp pose, pointing down, ``gripper_length``
        above the pads (jg.ik, tolerances 0.1 mm / 1 mrad)."""
        T = scene_lib.look_down_pose(xy, z_pad + self.cfg.gripper_length_m, yaw)
        r = _ik_flange(self._flange, jnp.asarray(T, self._flange.dtype), jax.random.key(0))
        return bool(r.success)

    # --- acting ------------------------------------------------------------------------------
    def push(self, plan: al.Plan) -> None:
        """``plan.push``, then the push chained to it under "then" (a pin push after the kNN
        push), if any."""
        p = plan.push
        pins = 0
        while p is not None:
            self._push_one(p)
            pins += "z_pad" in p
            p = p.get("then")
        # a pin still seen after the push (another neighbour resting on the target, or the
        # pushed one only moved along it): look again and push it, up to pin_push_rounds
        while pins and pins < self.cfg.pin_push_rounds:
            again = self.plan(plan.corrections, frozenset(), close_view=False)
            pin = None if again is None else again.push
            while pin is not None and "z_pad" not in pin:
                pin = pin.get("then")
            if pin is None:
                break
            self._push_one(pin)
            pins += 1
        if pins:
            self._pin_pushes += pins

    def _push_one(self, push: dict) -> None:
        """One finger pushes: the open gripper, its closing axis along the push, lowers its
        rear pad into the gap beside the obstacle on the target's side (``plan_push``'s start)
        and slides the obstacle away from the target; the front pad travels ahead of it. The
        closed jaw would be two pads thick, too thick for the gaps of a cluttered tray. A pick
        (``_pin_lift``) is run by ``_set_aside``."""
        if push.get("remove"):
            return self._set_aside(push)
        cfg, g = self.cfg, self.cell.gripper
        start, end = np.asarray(push["start"]), np.asarray(push["end"])
        u = end - start
        u = u / max(np.linalg.norm(u), 1e-9)
        yaw = float(np.arctan2(u[1], u[0])) - np.pi / 2  # gripper y axis along the push
        # the rear pad (finger_r, at -y) on the start point: the gripper centre is ahead of it
        ahead = u * (0.5 * g.max_opening + g.pad_half[1])
        (sx, sy), (ex, ey) = start + ahead, end + ahead
        z = push.get("z_pad", g.pad_half[2] + 0.004)  # a pin push runs above the target
        self.cell.execute(
            (sx, sy, cfg.approach_z_m, yaw, 0.0),
            [
                clutter.Segment((sx, sy, z, yaw, 0.0), 0.5),
                clutter.Segment((ex, ey, z, yaw, 0.0), 0.8),
                clutter.Segment((ex, ey, cfg.approach_z_m, yaw, 0.0), 0.4),
            ],
        )

    def _set_aside(self, pick: dict) -> None:
        """Grasp a neighbour (``_pin_lift``'s pick), lift it and set it down at ``aside_xy``."""
        cfg, g = self.cfg, self.cell.gripper
        (x, y), yaw, zp = pick["xy"], pick["yaw"], pick["z_pad"]
        f_open = max(0.0, 0.5 * (g.max_opening - pick["opening"]))
        f_sq = self._stroke + 0.02
        ax, ay = self.aside_xy(self._set_aside_count)
        self._set_aside_count += 1
        self.cell.execute(
            (x, y, cfg.approach_z_m, yaw, f_open),
            [
                clutter.Segment((x, y, zp, yaw, f_open), 0.5),
                clutter.Segment((x, y, zp, yaw, f_sq), 0.4),
                clutter.Segment((x, y, cfg.lift_z_m, yaw, f_sq), 0.8),  # slowly, as after a slip
                clutter.Segment((ax, ay, cfg.lift_z_m, yaw, f_sq), 1.3),
                clutter.Segment((ax, ay, 0.08, yaw, f_sq), 0.3),
                clutter.Segment((ax, ay, 0.08, yaw, 0.0), 0.3),
            ],
        )

    def grasp(self, plan: al.Plan) -> al.Outcome:
        """Approach 100 mm above (paper D), descend, close, lift, carry to the bin, release;
        then observe: the finger readings and a re-detection in the tray view (eq. 21)."""
        cfg, cell = self.cfg, self.cell
        gp = plan.grasp
        x, y = gp["xy"]
        yaw, zp = gp["yaw"], gp["z_pad"]
        f_open = max(0.0, 0.5 * (cell.gripper.max_opening - gp["opening"]))
        f_sq = self._stroke + 0.02  # beyond contact: the position error is the squeeze
        slow = 1.6 if gp["slow"] else 1.0
        bx, by = cell.cfg.bin_center
        resting = cell.resting_on(self.target)  # ground truth before the grasp (diagnostics)
        ex = cell.execute(
            (x, y, cfg.approach_z_m, yaw, f_open),
            [
                clutter.Segment((x, y, zp, yaw, f_open), 0.5),
                clutter.Segment((x, y, zp, yaw, f_sq), 0.4),
                clutter.Segment((x, y, cfg.lift_z_m, yaw, f_sq), 0.5 * slow),
                clutter.Segment((bx, by, cfg.lift_z_m, yaw, f_sq), 0.8 * slow),
                clutter.Segment((bx, by, 0.1, yaw, f_sq), 0.3),
                clutter.Segment((bx, by, 0.1, yaw, 0.0), 0.3),
            ],
            squeeze_gain=gp.get("squeeze_gain", 1.0),
        )
        o_close, o_lift, o_carry = (float(v) for v in ex.opening_m[1:4])
        # observe: is the target still in the tray view?
        q_l, _ = self._tray_q
        still_there = any(
            d.label == self.target_label
            for d in self.detector.detect(self.cell.render(q_l, rgb_only=True).rgb)
        )
        held = 0.003
        info = {
            "opening_close": o_close,
            "opening_lift": o_lift,
            "opening_carry": o_carry,
            "in_bin": self.target_in_bin(),
            # ground truth, for diagnostics only (the loop never reads it)
            "truth_xy": plan.info["truth_xy"],
            "planned_xy": [float(x), float(y)],
            "on_top": resting,
            "pin_seen": plan.info.get("pin_seen"),
            "pin_pushes": self._pin_pushes,  # since the last grasp
            "descent_z": float(ex.z_m[0]),  # where the descent stopped (proprioception)
            "descent_z_cmd": float(zp),
        }
        self._pin_pushes = 0
        if o_carry > held and not still_there:
            return al.Outcome(True, None, info)
        self._failed.append((np.array([x, y]), yaw + np.pi / 2))
        blocked = float(ex.z_m[0]) - zp > cfg.blocked_descent_m
        if o_close <= held and blocked:
            # the jaws closed on nothing, high above the target: the gripper stood on a
            # neighbour (a tall one beside it, or one lying across it); moving the grasp
            # (position) would not help, clearing the way (obstacle) may
            cause = "obstacle"
        elif o_close <= held:
            cause = "position"  # the jaws closed on nothing
        elif (
            o_close > gp["width"] + 0.012
            and plan.indicators[al.INDICATORS.index("obstacle_clearance")] >= 1.0
        ):
            cause = "orientation"  # the jaws stopped wider than the target is across
        elif o_close > gp["width"] + 0.012:
            cause = "obstacle"  # ... with a neighbour in the fingers' way
        elif o_lift <= held or o_carry <= held:
            cause = "slip"  # held at the close, lost while lifting or carrying
        else:
            cause = "obstacle"  # carried something, but the target is still in the tray
        return al.Outcome(False, cause, info)
