"""Paper D's pipeline from a grasp on the table to the e.DO's joints: the self-supervised IK MLP
(joints 1, 2, 3, 5; joint 4 = 0) for every waypoint of a request, optionally refined by
``ik_mlp.refine``, joint 6 from the jaw's turn (``grasp.assembly.joint6_for_jaw``).

A request's waypoints (paper D's sequence): the reaching pose ``REACH_ABOVE_M`` above the grasp,
the grasp, the same pose above it again (the lift), and the handover location. Every waypoint is
a vertical grasp (the TCP's approach axis down). The jaw keeps the grasp's turn until the
handover, where it turns to the arm's radial direction, so that a tool held across the jaw
points away from the plane of joints 2, 3 and 5 (paper D's handover). Units: metres, radians.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg
from jaxgrasp.grasp.assembly import GraspTarget, joint6_for_jaw
from jaxgrasp.learning import ik_mlp
from jaxgrasp.sim.assembly_cell import REACH_ABOVE_M

DOWN = (0.0, 0.0, -1.0)  # the approach axis of a vertical grasp, base frame
WAYPOINTS = ("reach", "grasp", "lift", "handover")


class ArmJoints(NamedTuple):
    """Joints for k targets and how far their TCP is from them (jg.fk).

    Attributes:
      q: (k, 6) joint angles [rad].
      pos_err_m: (k,) distance of the TCP from the target position [m].
      rot_err_rad: (k,) angle between the TCP's approach axis and the target's [rad].
    """

    q: np.ndarray
    pos_err_m: np.ndarray
    rot_err_rad: np.ndarray


def waypoints(grasp: GraspTarget, handover_m) -> tuple[np.ndarray, np.ndarray]:
    """The request's four TCP positions (4, 3) [m] (``WAYPOINTS`` order) and jaw yaws (4,)
    [rad] (NaN: any, joint 6 at 0)."""
    p = np.asarray(grasp.position_m, np.float64)
    h = np.asarray(handover_m, np.float64)
    finite = np.all(np.isfinite(p)) and np.all(np.isfinite(h))
    if p.shape != (3,) or h.shape != (3,) or not finite:
        raise ValueError(f"grasp position and handover_m must be finite (3,) points [m], got "
                         f"{p!r} and {h!r}")  # fmt: skip
    above = p + [0.0, 0.0, REACH_ABOVE_M]
    yaw = grasp.jaw_yaw_rad
    return np.stack([above, p, above, h]), np.array([yaw, yaw, yaw, np.arctan2(h[1], h[0])])


def arm_joints(model: ik_mlp.IKMLP, params, task: ik_mlp.Task, positions_m, jaw_yaw_rad,
               refine_steps: int = 0) -> ArmJoints:  # fmt: skip
    """The e.DO's joints for vertical grasps at ``positions_m`` (k, 3) [m] with the jaw turned
    to ``jaw_yaw_rad`` (k,) [rad]: the MLP's prediction (paper D), refined by ``refine_steps``
    Levenberg-Marquardt steps of ``ik_mlp.refine`` where > 0, then joint 6 set for the jaw
    (which moves neither the TCP's position nor its approach axis)."""
    X = np.asarray(positions_m, np.float64)
    yaw = np.asarray(jaw_yaw_rad, np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or not np.all(np.isfinite(X)):
        raise ValueError(f"positions_m must be finite (k, 3) [m], got shape {X.shape}")
    if yaw.shape != X.shape[:1]:
        raise ValueError(f"jaw_yaw_rad must be ({X.shape[0]},), got {yaw.shape}")
    if tuple(task.predicted) != (0, 1, 2, 4) or task.axes != (2,):
        raise ValueError("task must be paper D's: joints 1, 2, 3, 5 predicted, the z axis given")
    if int(refine_steps) < 0:
        raise ValueError(f"refine_steps must be >= 0, got {refine_steps}")
    dt = task.q_fixed.dtype
    Xj = jnp.asarray(X, dt)
    o = jnp.broadcast_to(jnp.asarray(DOWN, dt), Xj.shape)
    if refine_steps == 0:
        q = ik_mlp.predict_q(model, params, task, Xj, o)
    else:
        q = ik_mlp.refine(model, params, task, Xj, o, steps=int(refine_steps)).q
    q = q.at[:, 5].set(joint6_for_jaw(task.chain, q, jnp.asarray(yaw, dt)))
    T = jg.fk(task.chain, q)
    pos_err = jnp.linalg.norm(T[:, :3, 3] - Xj, axis=-1)
    z = T[:, :3, 2]
    rot_err = jnp.arctan2(jnp.linalg.norm(jnp.cross(z, o), axis=-1), jnp.sum(z * o, axis=-1))
    return ArmJoints(np.asarray(q, np.float64), np.asarray(pos_err, np.float64),
                     np.asarray(rot_err, np.float64))  # fmt: skip


class TruthDetector:
    """A ``jg.perception.Detector`` that reads the cell's segmentation render instead of the
    image: every visible label of paper D's parts at confidence 1 (distractors never). The
    pipeline's upper bound, and its tests' stand-in for a trained SSD."""

    def __init__(self, cell, min_visible_px: int = 40):
        from jaxgrasp.sim import assembly_cell as ac

        self.cell, self.min_visible_px = cell, int(min_visible_px)
        m = cell.model
        self._labels = {}  # geom id -> (object index, label)
        for i, obj in enumerate(ac.OBJECTS):
            for k, label in enumerate(obj.labels):
                if obj.name in ac.PART_NAMES:
                    self._labels[m.geom(f"obj{i}_p{k}").id] = (i, label)

    def detect(self, rgb) -> list:
        from jaxgrasp.perception.detect import Detection
        from jaxgrasp.sim.detection_data import annotation

        seg = self.cell.render(segmentation=True)
        out, masks = [], {}
        for g, key in self._labels.items():
            hit = seg == g
            if hit.any():
                masks[key] = masks.get(key, False) | hit
        for (_, label), mask in masks.items():
            if int(mask.sum()) >= self.min_visible_px:
                a = annotation(label, mask)
                out.append(Detection(label, 1.0, mask, tuple(a["bbox"])))
        return out


@dataclasses.dataclass(frozen=True)
class Choice:
    """How ``choose`` takes a part's boxes (the defaults: configs/assembly_handover.yaml's,
    chosen on validation layouts).

    Attributes:
      min_confidence: a round part's box must reach this confidence.
      min_pair_confidence: a tool's handle and shank boxes must reach this geometric mean.
      separation_tolerance: where a homography is given, a tool's handle and shank box centres
        must lie this fraction of the tool's handle-to-shank distance (the catalogue's) from
        it on the table.
    """

    min_confidence: float = 0.5
    min_pair_confidence: float = 0.15
    separation_tolerance: float = 0.3

    def __post_init__(self):
        if not (0 < self.min_confidence <= 1 and 0 < self.min_pair_confidence <= 1
                and 0 < self.separation_tolerance < 1):  # fmt: skip
            raise ValueError("choice: min_confidence and min_pair_confidence must be in (0, 1], "
                             "separation_tolerance in (0, 1)")  # fmt: skip


@functools.cache
def _handle_to_shank_m() -> dict[str, float]:
    """Each tool's distance [m] from its handle's to its shank's centre (the catalogue's)."""
    from jaxgrasp.sim.assembly_parts import PARTS, label_centres

    out = {}
    for obj in PARTS:
        c = label_centres(obj, np.zeros(3), np.eye(3))
        if f"{obj.name}_handle" in c:
            out[obj.name] = float(np.hypot(*(c[f"{obj.name}_handle"] - c[f"{obj.name}_shank"])))
    return out


def choose(detections: list, part: str, H_img_table=None, choice: Choice = Choice()) -> dict | None:  # noqa: B008
    """The detections a grasp of ``part`` needs: for a tool {"handle", "shank"}, otherwise
    {"part"} (the most confident box of that class, at least ``choice.min_confidence``); None
    when the part is not seen. A tool's pair is the handle and shank boxes of the highest
    geometric-mean confidence (at least ``choice.min_pair_confidence``) whose centres, mapped
    onto the table by ``H_img_table`` where given, lie the tool's handle-to-shank distance
    apart (within ``choice.separation_tolerance`` of it): a handle box on one object and a
    shank box on another are not a tool."""
    from jaxgrasp.perception.camera import apply_homography
    from jaxgrasp.sim.assembly_cell import OBJECTS, PART_NAMES

    if part not in PART_NAMES:
        raise ValueError(f"part must be one of paper D's {list(PART_NAMES)}, got {part!r}")
    if f"{part}_handle" not in OBJECTS[PART_NAMES.index(part)].labels:  # a round part
        found = [d for d in detections if d.label == part and d.confidence >= choice.min_confidence]
        return {"part": max(found, key=lambda d: d.confidence)} if found else None
    handles = [d for d in detections if d.label == f"{part}_handle"]
    shanks = [d for d in detections if d.label == f"{part}_shank"]
    sep = _handle_to_shank_m()[part]
    best, best_score = None, choice.min_pair_confidence
    for h in handles:
        for s in shanks:
            score = float(np.sqrt(h.confidence * s.confidence))
            if score < best_score:
                continue
            if H_img_table is not None:
                xy = apply_homography(H_img_table, np.array([h.bbox_centre, s.bbox_centre], float))
                if abs(np.hypot(*(xy[0] - xy[1])) - sep) > choice.separation_tolerance * sep:
                    continue
            best, best_score = {"handle": h, "shank": s}, score
    return best


def grasp_from_boxes(chosen: dict, part: str, H_img_table) -> GraspTarget:
    """Paper D's grasp from the chosen boxes' centres mapped onto the table by the homography
    ``H_img_table`` (fixed z: the part's grasp height ``assembly_cell.GRASP_Z_M``)."""
    from jaxgrasp.grasp import assembly as A
    from jaxgrasp.perception.camera import apply_homography
    from jaxgrasp.sim.assembly_cell import BELT_RADIUS_M, GRASP_Z_M

    def xy(det):
        return apply_homography(H_img_table, np.asarray(det.bbox_centre, np.float64))

    z = GRASP_Z_M[part]
    if "handle" in chosen:
        return A.tool_grasp(xy(chosen["handle"]), xy(chosen["shank"]), z)
    if part == "belt":
        return A.rim_grasp(xy(chosen["part"]), BELT_RADIUS_M, z)
    return A.centre_grasp(xy(chosen["part"]), z)


class IKNet(NamedTuple):
    """A trained IK MLP: the flax module, its parameters, paper D's task."""

    model: ik_mlp.IKMLP
    params: object
    task: ik_mlp.Task


class DescentFrame(NamedTuple):
    """Detection during the descent: the TCP's height above the table [m], whether the requested
    part was found, and whether every box chosen lies on it (the ground truth of the render)."""

    tcp_height_m: float
    found: bool
    right_part: bool


class RequestOutcome(NamedTuple):
    """One request, from the standby image to the handover.

    Attributes:
      part: the part asked for.
      found: the detector found it (a tool: its handle and a shank).
      chosen_objects: the objects under the chosen boxes (ground truth; a distractor's name
        there is a distractor taken).
      grasp: the grasp planned from the boxes (None: not found).
      grasp_error_m: its distance on the table from the grasp the part's true pose gives.
      tcp_pos_err_m, tcp_rot_err_rad: the executed joints' TCP error at the grasp waypoint
        (the IK's error: paper D's 15 mm / 1.5 deg).
      tcp_true_err_m: the TCP at the grasp waypoint from the grasp the part's true pose gives
        (perception and IK together; NaN where the part is not on the table).
      handover: what the execution did (None: not executed).
      descent: detection during the descent, frame by frame.
    """

    part: str
    found: bool
    chosen_objects: tuple
    grasp: GraspTarget | None
    grasp_error_m: float
    tcp_pos_err_m: float
    tcp_rot_err_rad: float
    tcp_true_err_m: float
    handover: object
    descent: tuple


def objects_under(cell, chosen: dict) -> tuple:
    """The name of the object with most pixels in each chosen box (the segmentation render;
    None: only table)."""
    from jaxgrasp.sim.assembly_cell import OBJECTS

    seg = cell.render(segmentation=True)
    body_of = cell.model.geom_bodyid
    names = {cell.model.body(f"obj{i}").id: o.name for i, o in enumerate(OBJECTS)}
    out = []
    for det in chosen.values():
        x, y, w, h = det.bbox
        ids = seg[y : y + h, x : x + w].ravel()
        bodies = [names.get(int(body_of[g])) for g in ids[ids >= 0]]
        bodies = [b for b in bodies if b is not None]
        out.append(max(set(bodies), key=bodies.count) if bodies else None)
    return tuple(out)


def serve_request(cell, detector, H_img_table, part: str, net: IKNet, *, refine_steps: int = 0,
                  descent_frames: int = 4, choice: Choice = Choice(),  # noqa: B008
                  watch=None) -> RequestOutcome:  # fmt: skip
    """Paper D's request on the cell as laid out: detect at standby, choose the part's boxes
    (``choose`` with ``choice``), map them onto the table, the joints of the four waypoints
    (the MLP, refined by ``refine_steps`` where > 0), execute, detecting ``descent_frames``
    times during the descent. A part not found is reported and nothing is grasped; boxes that
    lie on another object (a distractor taken) are reported with no execution (``handover``
    None). ``watch(phase, t)``: passed to ``AssemblyCell.grasp_and_hand_over`` (a recording)."""
    from jaxgrasp.sim.assembly_cell import PART_NAMES, true_grasp

    if part not in PART_NAMES:
        raise ValueError(f"part must be one of paper D's {list(PART_NAMES)}, got {part!r}")
    chosen = choose(detector.detect(cell.render()), part, H_img_table, choice)
    if chosen is None:
        nan = float("nan")
        return RequestOutcome(part, False, (), None, nan, nan, nan, nan, None, ())
    under = objects_under(cell, chosen)
    grasp = grasp_from_boxes(chosen, part, H_img_table)
    P, yaw = waypoints(grasp, cell.cfg.handover)
    joints = arm_joints(net.model, net.params, net.task, P, yaw, refine_steps)
    err = true_err = float("nan")
    if part in cell.placed:
        truth = true_grasp(cell, part).position_m
        err = float(np.hypot(*(grasp.position_m[:2] - truth[:2])))
        tcp = cell.tcp_pose(joints.q[1])[:3, 3]
        true_err = float(np.linalg.norm(tcp - truth))
    stride = max(1, round(1.0 / cell.model.opt.timestep) // max(1, descent_frames))
    frames: list[DescentFrame] = []
    step = [0]

    def look(_t):
        step[0] += 1
        if descent_frames and step[0] % stride == 0:
            c = choose(detector.detect(cell.render()), part, H_img_table, choice)
            right = c is not None and all(n == part for n in objects_under(cell, c))
            z = float(cell.tcp_pose(cell.q_arm)[2, 3])
            frames.append(DescentFrame(z, c is not None, right))

    if part in cell.placed and all(n == part for n in under):
        handover = cell.grasp_and_hand_over(part, *joints.q, frames=look, watch=watch)
    else:  # the boxes lie on something else: whatever the arm took, the part is not handed over
        handover = None
    return RequestOutcome(part, True, under, grasp, err, float(joints.pos_err_m[1]),
                          float(joints.rot_err_rad[1]), true_err, handover,
                          tuple(frames))  # fmt: skip
