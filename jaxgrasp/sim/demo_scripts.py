"""Scripted human demonstrations of paper B's pick-and-place task (thesis Sec. 5.2, Fig. 5.12):
where the demonstrator's hand, fingers and the manipulated object are in every frame, and which
action primitive each frame belongs to. ``demo_render`` draws them.

A demonstration follows paper B's task grammar <idle, move, pick, move, place, move, idle>:

* idle: the hand waits out of the overhead camera's view;
* move: the hand travels between a point out of view and the points above the pick and place
  poses; a MoveL-like move is a straight line, a MoveJ-like move a circular arc whose sagitta is
  a fraction of its chord (the curved path of a joint-interpolated arm), each with the
  demonstrator's speed profile;
* pick: the open hand descends onto the object, closes, pauses and lifts it;
* place: the hand carrying the object descends to the place pose, opens, pauses and lifts.

Five demonstrators (``DEMONSTRATORS``) differ in speed, speed profile, hand size and colours,
approach height, pauses, how much their MoveJ paths bend and where they stand (their sleeves'
colour changes from video to video). Everything is
drawn from a ``numpy.random.Generator``, so a seed fixes a demonstration.

Frames: the table frame (z up, origin at the table centre; the demonstrator stands at -y).
The tool centre point (TCP) is the point between the fingertips. Units: metres, radians,
seconds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgrasp.learning.grammar import runs

PRIMITIVES = ("idle", "MoveJ", "MoveL", "pick", "place")
IDLE, MOVEJ, MOVEL, PICK, PLACE = range(5)
# paper B's task grammar; "move" is MoveJ or MoveL
GRAMMAR = ("idle", "move", "pick", "move", "place", "move", "idle")


@dataclasses.dataclass(frozen=True)
class Demonstrator:
    """One person's style. speed_m_s: mean hand speed on a move; profile: the speed profile of
    a move ("minjerk", "trapezoid" or "early": the speed peaks early); hand_scale: hand size
    (1 = an adult's); skin_rgb: colour in [0, 1]; approach_m: height above the
    grasp at which a pick or place starts; pause_s: (lo, hi) pause with the fingers closed or
    opened; arc: (lo, hi) sagitta / chord of a MoveJ path; stand_x_m: where they stand along
    the table's x (their hand waits out of view there)."""

    name: str
    speed_m_s: float
    profile: str
    hand_scale: float
    skin_rgb: tuple
    approach_m: float
    pause_s: tuple
    arc: tuple
    stand_x_m: float

    def __post_init__(self):
        if self.profile not in _PROFILES:
            raise ValueError(f"profile must be one of {sorted(_PROFILES)}, got {self.profile!r}")
        if not (self.speed_m_s > 0 and self.hand_scale > 0 and self.approach_m > 0):
            raise ValueError(f"{self.name}: speed_m_s, hand_scale and approach_m must be > 0")
        if not 0 <= self.arc[0] <= self.arc[1] < 0.5:
            raise ValueError(f"{self.name}: arc must be 0 <= lo <= hi < 0.5, got {self.arc}")


def _minjerk(t):
    return t**3 * (10 - 15 * t + 6 * t**2)


def _trapezoid(t, a=0.25):  # constant acceleration over the first and last quarter
    v = 1.0 / (1.0 - a)
    return np.where(
        t < a,
        v * t**2 / (2 * a),
        np.where(t > 1 - a, 1 - v * (1 - t) ** 2 / (2 * a), v * (t - a / 2)),
    )


def _early(t):
    return _minjerk(t**0.7)


_PROFILES = {"minjerk": _minjerk, "trapezoid": _trapezoid, "early": _early}

DEMONSTRATORS = (
    Demonstrator(
        "d1", 0.28, "minjerk", 1.00, (0.87, 0.68, 0.55), 0.08, (0.1, 0.3), (0.18, 0.32), -0.05
    ),
    Demonstrator(
        "d2", 0.22, "trapezoid", 0.90, (0.62, 0.44, 0.32), 0.10, (0.2, 0.5), (0.15, 0.28), 0.10
    ),
    Demonstrator(
        "d3", 0.34, "early", 1.10, (0.95, 0.80, 0.68), 0.06, (0.0, 0.2), (0.20, 0.35), 0.00
    ),
    Demonstrator(
        "d4", 0.25, "minjerk", 1.05, (0.45, 0.30, 0.22), 0.12, (0.1, 0.4), (0.16, 0.30), -0.12
    ),
    Demonstrator(
        "d5", 0.30, "trapezoid", 0.95, (0.78, 0.58, 0.45), 0.09, (0.15, 0.35), (0.18, 0.34), 0.06
    ),
)


@dataclasses.dataclass(frozen=True)
class DemoObject:
    """An object of the demonstrations: footprint "box" (half extents x, y) or "disc"
    (radius), half height [m], and the radius of the circle that holds its footprint."""

    name: str
    footprint: str
    half_xy: tuple
    half_height: float

    @property
    def radius(self) -> float:
        return float(np.hypot(*self.half_xy)) if self.footprint == "box" else self.half_xy[0]

    def grasp_yaw_and_width(self, object_yaw: float, turn: float) -> tuple[float, float]:
        """The hand's yaw to grasp it at ``object_yaw`` (the fingers close across the narrow
        side, the forearm within 90 deg of pointing at the demonstrator; ``turn`` is the hand's
        own yaw for a disc) and the object's width between the fingers [m]."""
        if self.footprint == "disc":
            return float(turn), 2 * self.half_xy[0]
        hx, hy = self.half_xy
        # closing along the object's short axis: the hand's x is that axis
        axis_yaw, width = (object_yaw + np.pi / 2, 2 * hy) if hy <= hx else (object_yaw, 2 * hx)
        if np.isclose(hx, hy):  # a square: either axis, whichever needs the smaller wrist turn
            axis_yaw = object_yaw
            yaw = (axis_yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4
            return float(yaw), width
        return float((axis_yaw + np.pi / 2) % np.pi - np.pi / 2), width


# paper B's four objects, lying flat (the lfd-grasp cell's sizes, configs/lfd_grasp.yaml)
PAPER_B_OBJECTS = (
    DemoObject("cylinder", "disc", (0.025,), 0.04),
    DemoObject("rectangle", "box", (0.05, 0.02), 0.015),
    DemoObject("round", "disc", (0.035,), 0.012),
    DemoObject("square", "box", (0.03, 0.03), 0.015),
)


@dataclasses.dataclass(frozen=True)
class DemoScript:
    """One demonstration, frame by frame (T frames at ``fps``).

        labels (T,) int: the primitive of each frame (index into PRIMITIVES); tcp_m (T, 3): the
        TCP; hand_yaw (T,) [rad]: the hand's closing axis about z; grip_m (T,): the opening between
        the fingertips; object_pose (T, 4): the manipulated object's (x, y, z, yaw); held (T,) bool:
    the object moves with the hand; layout (K, 3):
        every object's (x, y, yaw) on the table at the start; target: the manipulated object's
        index; place_pose (3,): where the demonstration leaves it (x, y, yaw); moves (3,) int: the
        three moves' primitives (MOVEJ or MOVEL); demonstrator: index into DEMONSTRATORS."""

    labels: np.ndarray
    tcp_m: np.ndarray
    hand_yaw: np.ndarray
    grip_m: np.ndarray
    object_pose: np.ndarray
    held: np.ndarray
    layout: np.ndarray
    target: int
    place_pose: np.ndarray
    moves: np.ndarray
    demonstrator: int
    fps: float

    @property
    def segments(self) -> list[tuple[int, int, int]]:
        """(primitive, first frame, end frame) of each run of equal labels."""
        return runs(self.labels)


def _layout(rng, objects, area, n_free: int = 1):
    """Non-overlapping (x, y, yaw) for every object and ``n_free`` free spots (x, y): each
    placed in turn at random, the whole layout drawn again when one finds no room."""
    radii = [o.radius for o in objects] + [0.05] * n_free
    for _ in range(100):
        placed = []
        for r in radii:
            for _ in range(100):
                xy = rng.uniform([area[0] + r, area[2] + r], [area[1] - r, area[3] - r])
                if all(np.hypot(*(xy - p)) > r + q + 0.015 for p, q in placed):
                    placed.append((xy, r))
                    break
            else:
                break
        if len(placed) == len(radii):
            poses = np.array([[*p, rng.uniform(-np.pi, np.pi)] for p, _ in placed[: len(objects)]])
            return poses, np.array([p for p, _ in placed[len(objects) :]])
    raise RuntimeError("no room on the table for the layout; enlarge workspace_m")


def move_path(start, end, kind: int, s, bulge: float) -> np.ndarray:
    """(len(s), 3) points of a move from ``start`` to ``end`` (3,) at path parameters s in
    [0, 1]: a straight line (MOVEL) or, for MOVEJ, a circular arc in the horizontal plane whose
    sagitta is ``bulge`` x the horizontal chord (signed: > 0 bends to the left of the
    direction of travel), height interpolated linearly."""
    start, end, s = np.asarray(start, float), np.asarray(end, float), np.asarray(s, float)
    line = start + s[:, None] * (end - start)
    if kind == MOVEL or bulge == 0.0:
        return line
    if kind != MOVEJ:
        raise ValueError(f"kind must be MOVEJ or MOVEL, got {kind}")
    chord = end[:2] - start[:2]
    c = float(np.hypot(*chord))
    if c < 1e-9:
        return line
    h = bulge * c  # sagitta; the arc's radius and half angle follow
    R = (c**2 / 4 + h**2) / (2 * abs(h))
    half = np.arcsin(min(1.0, c / (2 * R)))
    if abs(h) > c / 2:  # more than a half circle
        half = np.pi - half
    left = np.array([-chord[1], chord[0]]) / c * np.sign(h)
    centre = (start[:2] + end[:2]) / 2 - left * (R - abs(h))
    a0 = np.arctan2(*(start[:2] - centre)[::-1])
    a = a0 - np.sign(h) * 2 * half * s  # towards the end, bending to the ``left`` side
    out = line.copy()
    out[:, :2] = centre + R * np.stack([np.cos(a), np.sin(a)], -1)
    return out


class _Recorder:
    """Appends frames of (label, tcp, yaw, grip, held) to a growing script."""

    def __init__(self):
        self.rows: list[tuple] = []

    def add(self, label, tcp, yaw, grip, held):
        for k in range(len(tcp)):
            self.rows.append((label, tcp[k], float(yaw[k]), float(grip[k]), bool(held[k])))


def script_demo(
    rng: np.random.Generator,
    demonstrator: int,
    *,
    objects=PAPER_B_OBJECTS,
    fps: float = 20.0,
    workspace_m=(-0.2, 0.2, -0.06, 0.22),
    rest_y_m: float = -0.36,
    target: int | None = None,
) -> DemoScript:
    """One demonstration by DEMONSTRATORS[demonstrator]: a random layout of ``objects`` on the
    table, one of them carried to a free spot and turned by up to 40 deg; each move MoveJ or
    MoveL at random. workspace_m: (x_lo, x_hi, y_lo, y_hi) [m] of the objects and the place
    spot (the far part of the table: every move stays long enough in view); rest_y_m: where
    the hand waits out of view; target: the index of the object carried (None: drawn)."""
    if not 0 <= demonstrator < len(DEMONSTRATORS):
        raise ValueError(f"demonstrator must be in [0, {len(DEMONSTRATORS)}), got {demonstrator}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    d = DEMONSTRATORS[demonstrator]
    prof = _PROFILES[d.profile]
    layout, free = _layout(rng, objects, workspace_m)
    drawn = int(rng.integers(len(objects)))
    if target is not None and not 0 <= target < len(objects):
        raise ValueError(f"target must be in [0, {len(objects)}), got {target}")
    target = drawn if target is None else int(target)
    obj = objects[target]
    moves = rng.choice([MOVEJ, MOVEL], 3)
    yaw_pick, width = obj.grasp_yaw_and_width(layout[target, 2], rng.normal(0, 0.2))
    turn = rng.uniform(-np.radians(40), np.radians(40))
    place = np.array([*free[0], layout[target, 2] + turn])
    z_grasp = obj.half_height
    z_above = z_grasp + d.approach_m * rng.uniform(0.8, 1.2)
    pick_above = np.array([*layout[target, :2], z_above])
    place_above = np.array([*place[:2], z_above])
    open_w = width + rng.uniform(0.03, 0.05) * d.hand_scale
    relaxed = 0.03 * d.hand_scale

    def frames(seconds):
        return max(2, int(round(seconds * fps)))

    def rest():
        return np.array(
            [
                d.stand_x_m + rng.uniform(-0.06, 0.06),
                rest_y_m + rng.uniform(-0.03, 0.02),
                rng.uniform(0.12, 0.18),
            ]
        )

    rec = _Recorder()

    def idle(p, yaw):
        n = frames(rng.uniform(0.6, 1.3))
        drift = p + np.cumsum(rng.normal(0, 0.002, (n, 3)), 0)
        rec.add(IDLE, drift, np.full(n, yaw), np.full(n, relaxed), np.zeros(n, bool))
        return drift[-1]

    def move(kind, a, b, yaw_a, yaw_b, grip_a, grip_b, held):
        length = np.hypot(*(b[:2] - a[:2])) + abs(b[2] - a[2])
        if kind == MOVEJ:
            length *= 1.1
        n = frames(max(0.8, length / (d.speed_m_s * rng.uniform(0.85, 1.15))))
        s = prof(np.arange(1, n + 1) / n)
        bulge = rng.uniform(*d.arc) * rng.choice([-1.0, 1.0])
        rec.add(
            kind,
            move_path(a, b, kind, s, bulge),
            yaw_a + s * (yaw_b - yaw_a),
            grip_a + s * (grip_b - grip_a),
            np.full(n, held),
        )

    def descend_act_lift(label, above, yaw, grip_from, grip_to):
        """pick (close on the object, lift it) or place (open, lift away)."""
        down = np.array([*above[:2], z_grasp])
        n1, n2 = frames(rng.uniform(0.4, 0.6)), frames(0.3)
        n3, n4 = frames(rng.uniform(*d.pause_s)) - 1, frames(rng.uniform(0.4, 0.6))
        s1 = _minjerk(np.arange(1, n1 + 1) / n1)
        s2 = _minjerk(np.arange(1, n2 + 1) / n2)
        s4 = _minjerk(np.arange(1, n4 + 1) / n4)
        carrying = label == PLACE
        path = np.concatenate(
            [
                above + s1[:, None] * (down - above),
                np.repeat([down], n2 + n3, 0),
                down + s4[:, None] * (above - down),
            ]
        )
        grip = np.r_[
            np.full(n1, grip_from),
            grip_from + s2 * (grip_to - grip_from),
            np.full(n3 + n4, grip_to),
        ]
        # held while the fingers are closed on the object
        held = np.r_[np.full(n1, carrying), np.full(n2, carrying), np.full(n3 + n4, not carrying)]
        rec.add(label, path, np.full(len(path), yaw), grip, held)

    yaw_rest = rng.normal(0, 0.15)
    yaw_place = yaw_pick + turn
    p = idle(rest(), yaw_rest)
    move(moves[0], p, pick_above, yaw_rest, yaw_pick, relaxed, open_w, False)
    descend_act_lift(PICK, pick_above, yaw_pick, open_w, width)
    move(moves[1], pick_above, place_above, yaw_pick, yaw_place, width, width, True)
    descend_act_lift(PLACE, place_above, yaw_place, width, open_w)
    end = rest()
    move(moves[2], place_above, end, yaw_place, yaw_rest, open_w, relaxed, False)
    idle(end, yaw_rest)

    labels = np.array([r[0] for r in rec.rows], np.int8)
    tcp = np.array([r[1] for r in rec.rows])
    yaw = np.array([r[2] for r in rec.rows])
    grip = np.array([r[3] for r in rec.rows])
    held = np.array([r[4] for r in rec.rows])
    # the object: at rest until grasped, then rigidly with the hand, then at rest where released
    obj_pose = np.empty((len(labels), 4))
    at = np.array([*layout[target, :2], z_grasp, layout[target, 2]])
    offset_yaw = layout[target, 2] - yaw_pick
    for k in range(len(labels)):
        if held[k]:
            at = np.array([*tcp[k, :2], tcp[k, 2], yaw[k] + offset_yaw])
        obj_pose[k] = at
    obj_pose[:, 2] = np.maximum(obj_pose[:, 2], z_grasp)
    return DemoScript(
        labels,
        tcp,
        yaw,
        grip,
        obj_pose,
        held,
        layout,
        target,
        np.array([*place[:2], obj_pose[-1, 3]]),
        np.asarray(moves, np.int8),
        demonstrator,
        float(fps),
    )


@dataclasses.dataclass(frozen=True)
class DemoGrasps:
    """Grasps a demonstrator showed, as paper B records them for GraspNet (the stickers on
    the hand and the object, seen from above at the moment the fingers close): the object's
    pose (n, 3) (x, y [m], yaw [rad]); the hand's grasp point (n, 2) [m] and closing direction
    (n,) [rad], all in the table frame."""

    object_pose: np.ndarray
    centre: np.ndarray
    closing_yaw: np.ndarray


def demonstrated_grasps(
    rng: np.random.Generator,
    demonstrator: int,
    obj: DemoObject,
    n: int,
    *,
    half_extent_m: float = 0.1,
    centre_sd_m: float = 0.003,
    yaw_sd_deg: float = 4.0,
) -> DemoGrasps:
    """n grasps of ``obj`` by DEMONSTRATORS[demonstrator] at random poses within
    +-``half_extent_m``: the hand closes across the object's narrow side with the smaller wrist
    turn (``DemoObject.grasp_yaw_and_width``, as in the demonstration videos), placed about the
    object's centre with a person's scatter (``centre_sd_m`` x the hand's size, ``yaw_sd_deg``)."""
    if not 0 <= demonstrator < len(DEMONSTRATORS):
        raise ValueError(f"demonstrator must be in [0, {len(DEMONSTRATORS)}), got {demonstrator}")
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    d = DEMONSTRATORS[demonstrator]
    pose = np.c_[rng.uniform(-half_extent_m, half_extent_m, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    yaw = np.array([obj.grasp_yaw_and_width(p[2], rng.normal(0, 0.2))[0] for p in pose])
    yaw = yaw + rng.normal(0, np.radians(yaw_sd_deg), n)
    centre = pose[:, :2] + rng.normal(0, centre_sd_m * d.hand_scale, (n, 2))
    return DemoGrasps(pose, centre, yaw)
