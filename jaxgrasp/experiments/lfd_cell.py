"""Paper B's cell as a program sees it (``lfd-program``): the physical object of a demonstrated
one, its symmetry, paper B's camera calibration (a fiducial-grid homography with the parallax
of raised points corrected), the object's yaw from its outline, and what closing the jaws does
to a held object (``with_grasp``). Units: metres, radians; pixels of the full rendered frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgrasp.learning import program as P


def trial_object(o):
    """A ``demo_scripts.DemoObject`` as the ``grasp_trials.TrialObject`` the physics holds."""
    from jaxgrasp.sim.grasp_trials import TrialObject

    if o.footprint == "box":
        return TrialObject("box", (*o.half_xy, o.half_height))
    return TrialObject("cylinder", (o.half_xy[0], o.half_height))


def symmetry_rad(o) -> float | None:
    """The turn that maps the object's outline onto itself: pi (a rectangle), pi / 2 (a
    square), None (a disc: every turn)."""
    if o.footprint != "box":
        return None
    return np.pi / 2 if np.isclose(*o.half_xy) else np.pi


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Paper B's camera calibration: the homography (3, 3) from pixels to the table plane of
    the user frame [m] (fitted on a fiducial grid), and the camera's height above the table and
    the table point under it [m], which correct the parallax of points above the table."""

    H: np.ndarray
    camera_height_m: float
    nadir_xy: np.ndarray

    def user_xy(self, uv, z_m) -> np.ndarray:
        """(..., 2) pixels of points at height ``z_m`` [m] -> (..., 2) user-frame x, y [m]."""
        uv = np.asarray(uv, np.float64)
        h = np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], -1) @ self.H.T
        plane = h[..., :2] / h[..., 2:]
        scale = 1 - np.asarray(z_m, np.float64)[..., None] / self.camera_height_m
        return self.nadir_xy + (plane - self.nadir_xy) * scale


def calibrate(camera, rng: np.random.Generator, noise_px: float) -> Calibration:
    """Fit the homography on a 7 x 7 fiducial grid over +-0.25 m of the table, each fiducial's
    pixel found with ``noise_px`` of noise (the Cognex wizard's job in paper B)."""
    from jaxgrasp.perception.camera import homography

    g = np.linspace(-0.25, 0.25, 7)
    xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    uv = camera.pixel(np.c_[xy, np.zeros(len(xy))]) + rng.normal(0, noise_px, xy.shape)
    return Calibration(homography(uv, xy), float(camera.position_m[2]),
                       np.asarray(camera.position_m[:2], np.float64))  # fmt: skip


def object_yaw(frame, sticker_uv, period: float | None) -> float:
    """The object's yaw [rad, user frame] from its outline in a full frame (H, W, 3): the
    region of the colour found just around its sticker at ``sticker_uv``, its smallest
    rotated rectangle's long side (``perception.geometry.long_side_angle``); 0 for a disc."""
    import cv2

    from jaxgrasp.perception.geometry import long_side_angle

    if period is None:
        return 0.0
    img = cv2.GaussianBlur(np.asarray(frame), (3, 3), 0).astype(np.float64)
    u, v = np.round(sticker_uv).astype(int)
    H, W = img.shape[:2]
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    r2 = (jj - u) ** 2 + (ii - v) ** 2
    ring = (r2 >= 9) & (r2 <= 16)  # 3-4 px out: past the sticker, inside every object
    colour = np.median(img[ring], axis=0)
    near = (np.linalg.norm(img - colour, axis=-1) < 40) | (r2 <= 9)
    n, lab = cv2.connectedComponents(near.astype(np.uint8))
    mask = lab == lab[np.clip(v, 0, H - 1), np.clip(u, 0, W - 1)]
    # image y points down: a table angle is minus the image angle
    return float(P.wrap_turn(-long_side_angle(mask.astype(np.uint8)), period))


def with_grasp(program, grasp, start_yaw: float, period: float | None):
    """``program`` as the robot runs it with GraspNet's ``grasp`` (x, y [m], gripper yaw [rad],
    the jaws closing along the gripper's y axis): the pick at the grasp point, the place and the
    turn corrected for what closing the jaws does to the object. The jaws centre the object
    between them (its offset across the jaws vanishes, along them it stays) and a box turns until
    a pair of its faces lies flat on the pads: a square's yaw moves to the gripper's modulo
    pi / 2, a rectangle's modulo pi (only its narrow side fits between paper B's jaws), so the
    gripper turns by the demonstrated turn plus that alignment, and its TCP goes where the
    object's centre, so offset and turned, lands on the demonstrated place position.
    ``start_yaw``: the object's yaw before the pick; ``period``: its symmetry (``symmetry_rad``:
    pi / 2 a square, pi a rectangle, None a disc)."""
    g_xy, g_yaw = np.asarray(grasp[:2], np.float64), float(grasp[2])
    along = np.array([np.cos(g_yaw), np.sin(g_yaw)])  # the pads' direction
    offset = float((np.asarray(program.pick.position_m[:2]) - g_xy) @ along) * along
    align = 0.0 if period is None else float(P.wrap_turn(start_yaw - g_yaw, period))
    turn = program.place.turn_rad + align
    c, s = np.cos(turn), np.sin(turn)
    place = np.asarray(program.place.position_m[:2]) - np.array(
        [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]]
    )
    moved = {0: g_xy, 1: g_xy, 2: place, 3: place}
    steps = []
    for i, st in enumerate(program.steps):
        if i in moved:
            st = dataclasses.replace(st, position_m=(*map(float, moved[i]), st.position_m[2]))
        if i >= 2:
            st = dataclasses.replace(st, turn_rad=turn)
        steps.append(st)
    return dataclasses.replace(program, steps=tuple(steps))


def pose_error(final, target, period) -> tuple[float, float]:
    """Position [mm] and yaw [deg] error of a final object pose (x, y, yaw) against the
    target, the yaw modulo the object's symmetry."""
    d_mm = 1e3 * float(np.hypot(*(np.asarray(final[:2]) - target[:2])))
    d_yaw = 0.0 if period is None else float(P.wrap_turn(final[2] - target[2], period))
    return d_mm, abs(np.degrees(d_yaw))
