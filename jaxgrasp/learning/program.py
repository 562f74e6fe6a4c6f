"""From a recognised demonstration to a robot program (paper B, Secs. 4.3 and 5.5): the
demonstration's primitives, checked against the task grammar, become the robot's MoveJ / MoveL
/ pick / place instructions with poses in the user frame.

Input: the per-frame primitives of one demonstration (after the vote or the grammar decoding),
where the object's sticker was seen in each frame (user frame [m], NaN where it was not) and the
object's turn between the start and the end [rad]. The labels must parse as paper B's task
grammar <idle, move, pick, move, place, move, idle>: seven runs of frames in that order, a move
being MoveJ or MoveL throughout; anything else raises ``ProgramError`` (a ValueError) saying
where, and no program is made.

The program (``Program``), as paper B's robot runs it:

1. ``MoveJ`` / ``MoveL`` (as demonstrated) to ``approach_m`` above the pick position;
2. ``pick`` at the object's position at the grasp height (down, close, up); the grasp's yaw is
   chosen when the program runs, by GraspNet on the live image (paper B, Sec. 5.4);
3. ``MoveJ`` / ``MoveL`` to ``approach_m`` above the place position, turning by the demonstrated
   turn;
4. ``place`` at the place position (down, open, up);
5. ``MoveJ`` / ``MoveL`` to the robot's home pose.

The pick position is where the object's sticker was seen before the pick began (the object at
rest, the hand not yet over it); the place position where it was seen after the place ended.
Text (``to_text``, a readable listing in mm and deg) and JSON (``to_json`` / ``from_json``,
validated: a file is untrusted input) forms.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

# paper B's primitives, in the order the recognisers label them
PRIMITIVES = ("idle", "MoveJ", "MoveL", "pick", "place")
IDLE, MOVEJ, MOVEL, PICK, PLACE = range(5)
# the task grammar's slots: the primitives each run may be
GRAMMAR_SLOTS = (
    (IDLE,),
    (MOVEJ, MOVEL),
    (PICK,),
    (MOVEJ, MOVEL),
    (PLACE,),
    (MOVEJ, MOVEL),
    (IDLE,),
)
INSTRUCTIONS = ("MoveJ", "MoveL", "pick", "place")
TARGETS = ("above_pick", "pick", "above_place", "place", "home")
_FORMAT = "jaxgrasp-robot-program-1"


class ProgramError(ValueError):
    """A demonstration that gives no program (it does not parse, or the object was not seen),
    or a program file that is not one."""


@dataclasses.dataclass(frozen=True)
class Step:
    """One instruction: ``instruction`` (one of INSTRUCTIONS); ``target`` (one of TARGETS);
    ``position_m`` (x, y, z) in the user frame [m] (None for home: the robot's own pose);
    ``turn_rad``: the object's turn from the pick to this step [rad]; ``frames``: the
    demonstration's frames it comes from (first, end)."""

    instruction: str
    target: str
    position_m: tuple | None
    turn_rad: float
    frames: tuple


@dataclasses.dataclass(frozen=True)
class Program:
    """A pick-and-place program: its steps (the five of the module docstring), the object's
    name, the approach height [m] and where it came from (``source``: free text)."""

    steps: tuple
    object_name: str
    approach_m: float
    source: str = ""

    @property
    def pick(self) -> Step:
        return self.steps[1]

    @property
    def place(self) -> Step:
        return self.steps[3]

    def to_text(self) -> str:
        """A listing: one line per instruction, positions in mm and turns in deg."""
        head = f"# program for {self.object_name}"
        lines = [head + (f" (from {self.source})" if self.source else ""),
                 f"# user frame [mm, deg]; approach {1e3 * self.approach_m:.0f} mm"]  # fmt: skip
        for k, s in enumerate(self.steps, 1):
            where = (
                "home"
                if s.position_m is None
                else " ".join(
                    f"{a} {1e3 * v:8.1f}" for a, v in zip("XYZ", s.position_m, strict=True)
                )
            )
            extra = ""
            if s.instruction == "pick":
                extra = "  grasp yaw: GraspNet at run time"
            elif s.target in ("above_place", "place"):
                extra = f"  turn {math.degrees(s.turn_rad):+6.1f} deg"
            lines.append(f"{k:2d}: {s.instruction:6s} {s.target:12s} {where}{extra}"
                         f"  # frames {s.frames[0]}-{s.frames[1]}")  # fmt: skip
        return "\n".join(lines) + "\n"

    def to_json(self) -> str:
        d = {
            "format": _FORMAT,
            "object_name": self.object_name,
            "approach_m": self.approach_m,
            "source": self.source,
            "steps": [dataclasses.asdict(s) for s in self.steps],
        }
        return json.dumps(d, indent=2)


def from_json(text: str) -> Program:
    """The Program of ``to_json``'s text; anything else raises ProgramError naming the field."""
    try:
        d = json.loads(text)
    except (TypeError, ValueError) as e:
        raise ProgramError(f"not JSON: {e}") from None
    if not isinstance(d, dict) or d.get("format") != _FORMAT:
        raise ProgramError(f"format must be {_FORMAT!r}")
    name, approach, steps = d.get("object_name"), d.get("approach_m"), d.get("steps")
    if not isinstance(name, str) or not _finite(approach) or not approach > 0:
        raise ProgramError("object_name must be a string and approach_m a positive number")
    if not isinstance(steps, list) or len(steps) != len(TARGETS):
        raise ProgramError(f"steps must list {len(TARGETS)} steps")
    out = []
    for k, (s, target) in enumerate(zip(steps, TARGETS, strict=True)):
        if not isinstance(s, dict) or set(s) != {f.name for f in dataclasses.fields(Step)}:
            raise ProgramError(f"steps[{k}] must have exactly the fields of a Step")
        want = (
            ("pick",)
            if target == "pick"
            else ("place",)
            if target == "place"
            else ("MoveJ", "MoveL")
        )
        if s["instruction"] not in want or s["target"] != target:
            raise ProgramError(f"steps[{k}] must be {'/'.join(want)} to {target} "
                               "(the task grammar)")  # fmt: skip
        pos = s["position_m"]
        if target == "home":
            if pos is not None:
                raise ProgramError(f"steps[{k}].position_m must be null (home)")
        elif not (isinstance(pos, list) and len(pos) == 3 and all(map(_finite, pos))):
            raise ProgramError(f"steps[{k}].position_m must be 3 finite numbers")
        frames = s["frames"]
        if not (_finite(s["turn_rad"]) and isinstance(frames, list) and len(frames) == 2
                and all(isinstance(f, int) for f in frames)):  # fmt: skip
            raise ProgramError(f"steps[{k}]: turn_rad must be finite and frames two integers")
        out.append(Step(s["instruction"], target, None if pos is None else tuple(map(float, pos)),
                        float(s["turn_rad"]), tuple(frames)))  # fmt: skip
    return Program(tuple(out), name, float(approach), str(d.get("source", "")))


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def parse(labels) -> list[tuple[int, int, int]]:
    """(T,) primitives -> the seven runs (primitive, first frame, end frame) of the task
    grammar, or ProgramError naming the first run that does not fit."""
    lab = np.asarray(labels)
    if lab.ndim != 1 or len(lab) == 0:
        raise ProgramError(f"labels must be a non-empty (T,) sequence, got shape {lab.shape}")
    if not np.issubdtype(lab.dtype, np.integer) or lab.min() < 0 or lab.max() >= len(PRIMITIVES):
        raise ProgramError(f"labels must be integers in [0, {len(PRIMITIVES)}) (PRIMITIVES)")
    edges = np.flatnonzero(np.diff(lab)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(lab)]
    found = [(int(lab[s]), int(s), int(e)) for s, e in zip(starts, ends, strict=True)]
    for k, slot in enumerate(GRAMMAR_SLOTS):
        if k >= len(found):
            raise ProgramError(f"the demonstration ends after {len(found)} runs; the grammar "
                               f"<{_grammar_text()}> needs {len(GRAMMAR_SLOTS)}")  # fmt: skip
        label, s, e = found[k]
        if label not in slot:
            want = " or ".join(PRIMITIVES[c] for c in slot)
            raise ProgramError(f"run {k + 1} (frames {s}-{e}) is {PRIMITIVES[label]}, the grammar "
                               f"<{_grammar_text()}> wants {want} there")  # fmt: skip
    if len(found) > len(GRAMMAR_SLOTS):
        label, s, e = found[len(GRAMMAR_SLOTS)]
        raise ProgramError(f"run {len(GRAMMAR_SLOTS) + 1} (frames {s}-{e}, {PRIMITIVES[label]}) "
                           f"follows the grammar's end <{_grammar_text()}>")  # fmt: skip
    return found


def _grammar_text() -> str:
    return ", ".join("move" if len(s) > 1 else PRIMITIVES[s[0]] for s in GRAMMAR_SLOTS)


def program_from_demo(
    labels,
    object_xy_m,
    *,
    turn_rad: float,
    grasp_z_m: float,
    object_name: str,
    approach_m: float = 0.1,
    source: str = "",
) -> Program:
    """The program of one demonstration (see the module docstring).

    Args:
      labels: (T,) primitives (indices into PRIMITIVES).
      object_xy_m: (T, 2) the object sticker's position in the user frame [m], NaN where unseen.
      turn_rad: the object's turn between the start and the end of the demonstration [rad].
      grasp_z_m: the grasp height in the user frame [m] (paper B: half the object's height).
      object_name: the object's name; approach_m: the approach height above pick and place.
    """
    runs = parse(labels)
    xy = np.asarray(object_xy_m, np.float64)
    if xy.shape != (len(np.asarray(labels)), 2):
        raise ProgramError(f"object_xy_m must be ({len(np.asarray(labels))}, 2), got {xy.shape}")
    if not (math.isfinite(turn_rad) and math.isfinite(grasp_z_m) and approach_m > 0):
        raise ProgramError("turn_rad and grasp_z_m must be finite and approach_m > 0")
    pick_start, place_end = runs[2][1], runs[4][2]
    pick_xy = _resting(xy[:pick_start], "before the pick")
    place_xy = _resting(xy[place_end:], "after the place")
    up = grasp_z_m + approach_m
    move = [PRIMITIVES[runs[k][0]] for k in (1, 3, 5)]
    steps = (
        Step(move[0], "above_pick", (*pick_xy, up), 0.0, runs[1][1:]),
        Step("pick", "pick", (*pick_xy, grasp_z_m), 0.0, runs[2][1:]),
        Step(move[1], "above_place", (*place_xy, up), float(turn_rad), runs[3][1:]),
        Step("place", "place", (*place_xy, grasp_z_m), float(turn_rad), runs[4][1:]),
        Step(move[2], "home", None, float(turn_rad), runs[5][1:]),
    )
    return Program(steps, object_name, float(approach_m), source)


def _resting(xy: np.ndarray, when: str) -> tuple[float, float]:
    seen = np.all(np.isfinite(xy), axis=1)
    if not seen.any():
        raise ProgramError(f"the object's sticker was never seen {when}")
    return tuple(float(v) for v in np.median(xy[seen], axis=0))


def wrap_turn(turn_rad, period_rad: float | None):
    """A turn reduced to (-period / 2, period / 2] for an object of that rotational symmetry
    (pi for a rectangle, pi / 2 for a square; None: a disc, any turn is no turn)."""
    if period_rad is None:
        return np.zeros_like(np.asarray(turn_rad, np.float64))
    t = np.asarray(turn_rad, np.float64)
    return t - period_rad * np.round(t / period_rad)
