"""Paper A's action learning (Sec. III.C, eqs. 18-23): cycles of plan -> act -> observe -> reflect,
gated by an environment assessment beta in 0..100 against a pass grade beta_p, with a memory of
every attempt that the next plans consult ("learning from previous errors").

This module is the loop and its bookkeeping only; perception, planning and physics come in
through the ``World`` protocol, so the cycle logic can be tested on constructed worlds.

The eight indicators (paper A's Table 2 is missing from the text; these are the quantities the
paper's pipeline produces), each scored in [0, 1]:

=========================  =========================================================================
detection_confidence       the detector's confidence in the target (paper A's YOLO confidence)
localisation_consistency   the target's stereo-pair agreement: its right-image position against the
                           left one shifted by the disparity of its depth (eqs. 1-6)
depth_validity             share of the target's region with a valid disparity (eqs. 9-12)
orientation_certainty      how far the target's axis lies from a class boundary of eq. 17 (1 for
                           round targets, whose orientation does not matter)
obstacle_clearance         1 - the worst kNN circle overlap over the finger span (Figs. 13, 16);
                           for a grasp line picked from candidates (the corrections), the share
                           of its two pads' footprints free of other objects
reachability               the arm reaches the pre-grasp pose (jg.ik) and the opening fits
previous_outcome           1 on a first attempt; after a failure, 1 only if the plan now corrects
                           the failure's cause
grasp_quality              the antipodal score of the best grasp line on the target's contour, or
                           of the planned one (the corrections; a rim or balanced grasp: how well
                           its line runs along the contact normals, ``contact_quality``)
=========================  =========================================================================

beta = sum_i w_i n_i (eq. 18) with weights summing to 100; a plan acts (grasps) only if beta >=
beta_p (eq. 19: p_t = beta and delta and epsilon => a_t); after the act, detection runs again to
verify the grasp (eq. 21: o_t, r_t in {0, 1}); r_t = 1 stops the cycles.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from typing import Protocol

import numpy as np

INDICATORS = (
    "detection_confidence",
    "localisation_consistency",
    "depth_validity",
    "orientation_certainty",
    "obstacle_clearance",
    "reachability",
    "previous_outcome",
    "grasp_quality",
)
DEFAULT_WEIGHTS = {
    "detection_confidence": 15.0,
    "localisation_consistency": 15.0,
    "depth_validity": 10.0,
    "orientation_certainty": 10.0,
    "obstacle_clearance": 20.0,
    "reachability": 10.0,
    "previous_outcome": 10.0,
    "grasp_quality": 10.0,
}
CAUSES = ("position", "orientation", "obstacle", "slip", "not_detected", "unreachable")
# What action learning does when an indicator is weak (score < WEAK) and beta < beta_p: the
# correction of the failure cause the indicator warns of (None: nothing to do but look again).
REMEDIES = {
    "detection_confidence": "position",
    "localisation_consistency": "position",
    "depth_validity": "position",
    "orientation_certainty": "orientation",
    "obstacle_clearance": "obstacle",
    "reachability": None,
    "previous_outcome": None,
    "grasp_quality": "orientation",
}
WEAK = 0.5


def weight_vector(weights: dict[str, float] | None = None) -> np.ndarray:
    """(8,) weights in INDICATORS order, rescaled to sum to 100. Unknown or missing names, and
    negative or all-zero weights, raise ValueError."""
    w = dict(DEFAULT_WEIGHTS if weights is None else weights)
    unknown = set(w) - set(INDICATORS)
    missing = set(INDICATORS) - set(w)
    if unknown or missing:
        raise ValueError(
            f"weights must name exactly {list(INDICATORS)}; unknown {sorted(unknown)}, "
            f"missing {sorted(missing)}"
        )
    v = np.array([float(w[k]) for k in INDICATORS])
    if not np.all(np.isfinite(v)) or np.any(v < 0) or v.sum() <= 0:
        raise ValueError(f"weights must be finite, >= 0 and not all 0, got {w}")
    return 100.0 * v / v.sum()


def assess(indicators, weights: np.ndarray | None = None) -> np.ndarray:
    """beta (eq. 18) of (..., 8) indicator scores in [0, 1] (INDICATORS order) -> (...) in
    [0, 100]. Non-finite scores count as 0 (a missing measurement earns nothing); scores outside
    [0, 1] raise ValueError."""
    n = np.asarray(indicators, np.float64)
    if n.shape[-1:] != (len(INDICATORS),):
        raise ValueError(f"indicators must have shape (..., {len(INDICATORS)}), got {n.shape}")
    n = np.where(np.isfinite(n), n, 0.0)
    if np.any(n < -1e-9) or np.any(n > 1 + 1e-9):
        raise ValueError("indicator scores must lie in [0, 1]")
    w = weight_vector() if weights is None else np.asarray(weights, np.float64)
    return n @ w


@dataclasses.dataclass
class Plan:
    """What a cycle would do: the indicator scores (INDICATORS order), the target's grasp
    (world-side parameters, opaque to the loop), an obstacle to push first (or None) and the
    corrections applied (causes learned from earlier failures)."""

    indicators: np.ndarray
    grasp: object = None
    push: object = None
    corrections: frozenset = frozenset()
    info: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Outcome:
    """What observing after an act gives: verified (the target is gone from the tray and the
    gripper held something) and, on failure, the diagnosed cause (one of CAUSES)."""

    verified: bool
    cause: str | None = None
    info: dict = dataclasses.field(default_factory=dict)


class World(Protocol):
    """The cell as the loop sees it (perception, planning and physics behind it)."""

    def plan(self, corrections: frozenset, failures: frozenset, *, close_view: bool) -> Plan | None:
        """Perceive the tray and plan a grasp of the target (None: target not detected);
        ``failures``: the causes of this episode's failed grasps so far (for the
        previous_outcome indicator)."""

    def push(self, plan: Plan) -> None:
        """Push the plan's obstacle away from the target."""

    def grasp(self, plan: Plan) -> Outcome:
        """Execute the plan's grasp, then observe (re-detect) and diagnose."""


@dataclasses.dataclass
class Attempt:
    """One cycle's record (what the memory stores)."""

    episode: int
    cycle: int
    label: str
    beta: float
    beta_p: float
    action: str  # what the cycle did: "grasp", "push+grasp", "replan+grasp", "look", ...
    verified: bool
    cause: str | None
    corrections: tuple
    indicators: tuple
    info: dict = dataclasses.field(default_factory=dict)  # the outcome's (diagnostics)


class Memory:
    """Every attempt, and per target class the failure causes seen so far: a cause seen on a
    class is corrected from the first cycle of that class's later episodes."""

    def __init__(self):
        self.attempts: list[Attempt] = []
        self._causes: dict[str, Counter] = {}

    def record(self, a: Attempt) -> None:
        self.attempts.append(a)
        if a.cause is not None:
            self._causes.setdefault(a.label, Counter())[a.cause] += 1

    def learned(self, label: str) -> frozenset:
        return frozenset(self._causes.get(label, {}))


@dataclasses.dataclass
class EpisodeResult:
    success: bool
    cycles: int  # cycles used (1 .. cycle limit)
    success_cycle: int | None  # the cycle that succeeded (1-based), None on failure
    attempts: list[Attempt]


def run_episode(
    world: World,
    *,
    label: str,
    episode: int,
    cycle_limit: int,
    beta_p: float,
    learning: bool,
    memory: Memory,
    weights: np.ndarray | None = None,
    fixed_corrections: frozenset = frozenset(),
) -> EpisodeResult:
    """The cycles of one episode.

    With ``learning`` (action learning): the plan applies the corrections the memory holds for
    this class and this episode's failures; an overlapping obstacle is pushed first and the
    tray re-perceived; a weak indicator (score < WEAK) adds the correction of the failure it
    warns of (REMEDIES) and the cycle plans again; the grasp runs only if beta >= beta_p; a
    cycle whose beta stays below beta_p ends without a grasp, and the next one looks again from
    a close view above the target.
    Without ``learning``: every cycle perceives and grasps as planned, whatever beta is, with
    no pushes and only ``fixed_corrections`` (default none; all of CAUSES gives the ablation
    "the refined planner without the loop"); beta is still computed and recorded.
    """
    if cycle_limit < 1:
        raise ValueError(f"cycle_limit must be >= 1, got {cycle_limit}")
    if not 0 <= beta_p <= 100:
        raise ValueError(f"beta_p must be in [0, 100], got {beta_p}")
    attempts: list[Attempt] = []
    this_episode: set[str] = set()  # causes corrected from now on (learning only)
    failures: set[str] = set()  # causes of this episode's failed grasps
    close_view = False
    for cycle in range(1, cycle_limit + 1):

        def record(beta, action, verified, cause, plan=None, info=None, cycle=cycle):
            used = plan.corrections if plan is not None else corrections  # noqa: B023 (latest)
            rec = Attempt(
                episode, cycle, label, beta, beta_p, action, verified, cause,
                tuple(sorted(used)), tuple(plan.indicators) if plan is not None else (),
                dict(info or {}),
            )  # fmt: skip
            attempts.append(rec)
            memory.record(rec)

        if learning:
            corrections = memory.learned(label) | frozenset(this_episode)
        else:
            corrections = frozenset(fixed_corrections)
        plan = world.plan(corrections, frozenset(failures), close_view=close_view)
        action = "none"
        if plan is None:
            record(0.0, action, False, "not_detected")
            close_view = learning
            continue
        beta = float(assess(plan.indicators, weights))
        if learning and plan.push is not None:
            world.push(plan)
            action = "push"
            plan = world.plan(corrections, frozenset(failures), close_view=close_view)
            if plan is None:
                record(beta, action, False, "not_detected")
                close_view = True
                continue
            beta = float(assess(plan.indicators, weights))
        if learning:
            # plan again with the remedies of the weak indicators, in the same cycle
            remedies = {
                REMEDIES[k]
                for k, v in zip(INDICATORS, plan.indicators, strict=True)
                if v < WEAK and REMEDIES[k] is not None
            }
            if not remedies <= corrections:
                this_episode |= remedies
                corrections = corrections | frozenset(remedies)
                again = world.plan(corrections, frozenset(failures), close_view=close_view)
                if again is not None:
                    plan, action = again, ("push+replan" if action == "push" else "replan")
                    beta = float(assess(plan.indicators, weights))
        if learning and beta < beta_p:
            record(beta, action if action != "none" else "look", False, None, plan)
            close_view = True
            continue
        out = world.grasp(plan)
        action = "grasp" if action == "none" else action + "+grasp"
        record(beta, action, out.verified, None if out.verified else out.cause, plan, out.info)
        if out.verified:
            return EpisodeResult(True, cycle, cycle, attempts)
        if out.cause is not None:
            failures.add(out.cause)
        if learning and out.cause is not None:
            this_episode.add(out.cause)  # reflect: the next plan corrects this cause
            close_view = out.cause in ("position", "not_detected")
    return EpisodeResult(False, cycle_limit, None, attempts)
