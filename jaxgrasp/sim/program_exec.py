"""Paper B's robot programs run on the FANUC M-10iA: every instruction planned in joint space
and checked before anything moves, then the pick and place executed in MJX.

Planning (``plan``, or ``plan_batch`` for many programs at once: each instruction one batched
``jg.ik`` call for all of them): each instruction's end pose is solved by ``jg.ik`` (the tool
pointing down, the grasp's yaw about the vertical);

* ``MoveJ``: joint interpolation between the two IK solutions (each joint's share of the way
  follows one smooth profile, so all joints arrive together: paper B's MoveJ);
* ``MoveL``: the TCP on the Cartesian straight line (and the yaw turning evenly), IK at
  ``Cell.waypoints`` waypoints along it, one start each: the line's end solved from the line's
  start, every waypoint from the joint-space line between the two, so that the solutions stay
  on the start's branch (as a continuation would, in one batched call); the line is refused if
  a waypoint fails, leaves the joint limits, jumps between branches (a joint step above
  ``max_joint_step_rad``) or leaves the line by more than ``line_tolerance_m``;
* ``pick`` / ``place``: MoveL down by the approach height, close / open, MoveL up.

A program with a pose the arm cannot reach raises ``UnreachableError`` (a ProgramError, a
ValueError) naming the step, before any motion. A parallel-jaw grasp at yaw a is the one at
a + pi: the planner takes the one needing the smaller wrist turn.

Execution (``PickPlaceTrials``): the planned TCP path drives the free-floating parallel-jaw
gripper of ``grasp_trials`` (its x, y, z and yaw; the fingers close at the pick and open at the
place), the object a free body on the table; batched over programs with one MJX rollout. The
arm's own dynamics are not simulated: the FANUC's kinematics decide the path (the TCP's tilt
along a MoveJ, which the gripper does not follow, is reported by ``Plan.max_tilt_rad``).

Frames: the user frame is paper B's taught frame on the table (z up, origin on the table top);
``Cell.T_base_user`` places it in the robot's base frame. Units: metres, radians, seconds.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning.program import Program, ProgramError


class UnreachableError(ProgramError):
    """A program step the arm cannot execute (reach, joint limits, a MoveL off its branch)."""


def _user_frame() -> np.ndarray:
    # the robot stands at the table's far side (+y of the user frame), facing the demonstrator:
    # user x = base y, user y = base -x; the table top 0.2 m above the base's floor plate
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = [0.85, 0.0, 0.2]
    return T


@dataclasses.dataclass(frozen=True)
class Cell:
    """The FANUC cell: the TCP 0.15 m beyond the flange (the gripper's pads), the user frame in
    the base frame, the home pose (q_home: joints [rad], TCP near user (0, 0.5, 0.4) m, out of the
    camera's view), speeds (MoveL [m/s], MoveJ [rad/s] of the joint that moves most), the MoveL
    waypoints per line, the stages of its continuation and its checks, the gripper's close /
    open time [s]."""

    T_base_user: tuple = tuple(map(tuple, _user_frame()))
    tool_m: float = 0.15
    q_home: tuple = (0.0, -0.775, -1.121, 0.0, -1.225, 1.571)
    linear_speed_m_s: float = 0.25
    joint_speed_rad_s: float = 1.0
    waypoints: int = 32
    stages: int = 4
    line_tolerance_m: float = 0.001
    max_joint_step_rad: float = 0.1
    grip_s: float = 0.4

    def chain(self):
        import jaxgrasp as jg

        tool = np.eye(4)
        tool[2, 3] = self.tool_m
        return jg.robots.load("fanuc_m10ia").with_tool(tool)


def tcp_down(xyz_m, yaw_rad) -> np.ndarray:
    """(..., 4, 4) TCP poses with the tool pointing down (TCP z = -z) at ``xyz_m`` (..., 3),
    turned by ``yaw_rad`` (...) about the vertical (TCP x at the yaw)."""
    p = np.asarray(xyz_m, np.float64)
    y = np.broadcast_to(np.asarray(yaw_rad, np.float64), p.shape[:-1])
    c, s = np.cos(y), np.sin(y)
    T = np.zeros(p.shape[:-1] + (4, 4))
    T[..., 0, 0], T[..., 1, 0] = c, s
    T[..., 0, 1], T[..., 1, 1] = s, -c
    T[..., 2, 2] = -1.0
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


class Motion(NamedTuple):
    """One planned segment: the instruction it executes and the program step (index, target);
    t (K,) [s] from the segment's start; q (K, n) joints [rad]; tcp_user (K, 4, 4) the TCP in
    the user frame (FK of q); closed (K,) bool: the gripper's command."""

    instruction: str
    step: int
    target: str
    t: np.ndarray
    q: np.ndarray
    tcp_user: np.ndarray
    closed: np.ndarray


class Plan(NamedTuple):
    """The motions of a program in order; max_line_error_m: the largest distance of a MoveL's
    TCP from its line; max_tilt_rad: the largest angle of the tool from the vertical."""

    motions: list
    max_line_error_m: float
    max_tilt_rad: float

    @property
    def duration_s(self) -> float:
        return float(sum(m.t[-1] for m in self.motions))


def _profile(s):
    return 3 * s**2 - 2 * s**3  # smooth start and stop


class _Planner:
    """Plans B programs at once: every instruction is one batched jg.ik call for all of them;
    a program that fails keeps its message in ``failed`` (the others go on)."""

    def __init__(self, cell: Cell, B: int, key):
        self.cell, self.chain, self.B = cell, cell.chain(), B
        self.T_base_user = np.asarray(cell.T_base_user, np.float64)
        self.T_user_base = np.linalg.inv(self.T_base_user)
        self.key = key
        self.failed: list[str | None] = [None] * B
        self.line_error = np.zeros(B)

    def fk_user(self, q) -> np.ndarray:
        import jaxgrasp as jg

        return self.T_user_base @ np.asarray(jg.fk(self.chain, jnp.asarray(q)))

    def _fail(self, b: int, message: str, active) -> None:
        if active[b] and self.failed[b] is None:
            self.failed[b] = message

    def solve(self, T_user, q_seed, what: str, active, *, branch: bool = False) -> np.ndarray:
        """IK of (B, K, 4, 4) user-frame poses seeded at q_seed (B, n) or (B, K, n); failures
        count for the ``active`` (B,) programs (the others take another path). Each pose is
        solved from its seed alone (the seed's branch); ``branch`` off, a pose that fails so is
        solved again from random starts as well, taking the solution nearest the seed."""
        import jaxgrasp as jg

        self.key, sub = jax.random.split(self.key)
        K, W = T_user.shape[1], self.cell.waypoints
        seed = q_seed if q_seed.ndim == 3 else np.repeat(q_seed[:, None], K, 1)
        if K < W:  # padded to the lines' batch shape (one compile)
            T_user = np.concatenate([T_user, np.repeat(T_user[:, -1:], W - K, 1)], 1)
            seed = np.concatenate([seed, np.repeat(seed[:, -1:], W - K, 1)], 1)
        T = self.T_base_user @ T_user
        r = jg.ik(self.chain, jnp.asarray(T), key=sub, q_init=jnp.asarray(seed), num_seeds=1)
        q_found, ok = np.asarray(r.q, np.float64), np.asarray(r.success)
        if not branch and not ok.all():  # random starts too, the solution nearest the seed
            wide = jg.ik(self.chain, jnp.asarray(T), key=sub, q_init=jnp.asarray(seed),
                         q_rest=jnp.asarray(seed))  # fmt: skip
            q_found = np.where(ok[..., None], q_found, np.asarray(wide.q, np.float64))
            ok = ok | np.asarray(wide.success)
        ok = ok[:, :K]
        for b in np.flatnonzero(~ok.all(1)):
            p = T_user[b, int(np.argmin(ok[b])), :3, 3]
            why = (
                (
                    "cannot be reached on the MoveL's branch (reach, joint limits or a wrist "
                    "flip on the way)"
                )
                if branch
                else "is out of the FANUC's reach or joint limits"
            )
            self._fail(b, f"{what}: the pose at user ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m "
                          f"{why}", active)  # fmt: skip
        return self._nearest_turn(q_found[:, :K], seed[:, :K])

    def _nearest_turn(self, q, seed) -> np.ndarray:
        """Each joint of q (B, K, n) moved by whole turns to lie nearest its seed (B, K, n)
        within the limits: a joint with more than one turn of range (the FANUC's J6) has
        several angles for one pose, and a path must not jump between them."""
        lo, hi = (np.asarray(v, np.float64) for v in (self.chain.lower, self.chain.upper))
        near = seed + _wrap(q - seed)
        return np.where((near >= lo) & (near <= hi), near, q)

    def move_j(self, q_a, q_b, closed, label) -> list:
        c = self.cell
        span = np.max(np.abs(q_b - q_a), axis=1)  # (B,)
        K = max(2, int(np.ceil(span.max() / c.joint_speed_rad_s / 0.02)) + 1)
        s = _profile(np.linspace(0, 1, K))
        q = q_a[:, None] + s[None, :, None] * (q_b - q_a)[:, None]
        tcp = self.fk_user(q)
        t = np.linspace(0, 1, K)[None] * np.maximum(span / c.joint_speed_rad_s, 0.02)[:, None]
        return [Motion("MoveJ", *label, t[b], q[b], tcp[b], np.full(K, closed))
                for b in range(self.B)]  # fmt: skip

    def move_l(self, q_a, T_b, closed, label, what, active) -> list:
        c = self.cell
        T_a = self.fk_user(q_a)
        p_a, p_b = T_a[:, :3, 3], T_b[:, :3, 3]
        yaw_a = np.arctan2(T_a[:, 1, 0], T_a[:, 0, 0])
        yaw_b = yaw_a + _wrap(np.arctan2(T_b[:, 1, 0], T_b[:, 0, 0]) - yaw_a)
        K = c.waypoints
        s = _profile(np.linspace(0, 1, K))
        line = p_a[:, None] + s[None, :, None] * (p_b - p_a)[:, None]
        T_line = tcp_down(line, yaw_a[:, None] + s * (yaw_b - yaw_a)[:, None])
        # a continuation in stages: a few points along the line, each solved from the one
        # before on its branch, then every waypoint seeded between the stages' solutions
        at = np.linspace(0, K - 1, c.stages + 1).round().astype(int)
        q_at = [q_a]
        for k in at[1:]:
            q_at.append(self.solve(T_line[:, k : k + 1], q_at[-1], what, active, branch=True)[:, 0])
        q_at = np.stack(q_at, 1)  # (B, stages + 1, n)
        seed = np.stack([np.stack([np.interp(s, s[at], q_at[b, :, j])
                                   for j in range(q_at.shape[2])], -1)
                         for b in range(self.B)])  # fmt: skip
        q = self.solve(T_line, seed, what, active, branch=True)
        tcp = self.fk_user(q)
        step = np.max(np.abs(np.diff(np.concatenate([q_a[:, None], q], 1), axis=1)), axis=(1, 2))
        out = []
        length = np.linalg.norm(p_b - p_a, axis=1)
        for b in range(self.B):
            err = _distance_to_segment(tcp[b, :, :3, 3], p_a[b], p_b[b]).max()
            if step[b] > c.max_joint_step_rad:
                self._fail(b, f"{what}: the MoveL leaves its branch (a joint step of "
                              f"{step[b]:.2f} rad between waypoints)", active)  # fmt: skip
            elif err > c.line_tolerance_m:
                self._fail(b, f"{what}: the TCP leaves the line by {1e3 * err:.2f} mm", active)
            if active[b]:
                self.line_error[b] = max(self.line_error[b], err)
            t = np.linspace(0, max(length[b] / c.linear_speed_m_s, 0.02), K)
            out.append(Motion("MoveL", *label, t, q[b], tcp[b], np.full(K, closed)))
        return out

    def dwell(self, q, closed, label) -> list:
        K = max(2, int(self.cell.grip_s / 0.02) + 1)
        qs = np.repeat(q[:, None], K, 1)
        tcp = self.fk_user(qs)
        t = np.linspace(0, self.cell.grip_s, K)
        name = "close" if closed else "open"
        return [Motion(name, *label, t, qs[b], tcp[b], np.full(K, closed)) for b in range(self.B)]


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _distance_to_segment(p, a, b) -> np.ndarray:
    d = b - a
    L2 = float(d @ d)
    s = np.clip(((p - a) @ d) / L2, 0, 1) if L2 > 0 else np.zeros(len(p))
    return np.linalg.norm(p - (a + s[:, None] * d), axis=1)


def plan(program: Program, grasp_yaw_rad: float, cell: Cell = Cell(), *, seed: int = 0) -> Plan:
    """The motions of ``program`` with the pick's gripper yaw ``grasp_yaw_rad`` (user frame;
    GraspNet's), or UnreachableError before any motion. See the module docstring."""
    out = plan_batch([program], [grasp_yaw_rad], cell, seed=seed)[0]
    if isinstance(out, UnreachableError):
        raise out
    return out


def plan_batch(programs, grasp_yaws_rad, cell: Cell = Cell(), *, seed: int = 0) -> list:
    """``plan`` for B programs at once (each instruction one batched IK call for all): a list
    of B Plans, with an UnreachableError in place of each program that cannot run."""
    yaws = np.asarray(grasp_yaws_rad, np.float64).reshape(-1)
    if len(yaws) != len(programs) or not programs:
        raise ValueError(f"grasp_yaws_rad must hold one yaw per program ({len(programs)}), got "
                         f"{len(yaws)}")  # fmt: skip
    if not np.all(np.isfinite(yaws)):
        raise ValueError(f"grasp_yaw_rad must be finite, got {yaws}")
    B = len(programs)
    P = _Planner(cell, B, jax.random.key(seed))
    q_home = np.broadcast_to(np.asarray(cell.q_home, np.float64), (B, len(cell.q_home))).copy()
    tcp_home = P.fk_user(q_home[:1])[0]
    yaw_home = float(np.arctan2(tcp_home[1, 0], tcp_home[0, 0]))
    # of the two equivalent jaw yaws, the nearer the home pose's (the smaller wrist turn)
    yaw_pick = yaw_home + _wrap(2 * (yaws - yaw_home)) / 2
    yaw_place = yaw_pick + np.array([p.place.turn_rad for p in programs])
    pos = np.array([[s.position_m for s in p.steps[:4]] for p in programs])  # (B, 4, 3)
    up_pick, down_pick = tcp_down(pos[:, 0], yaw_pick), tcp_down(pos[:, 1], yaw_pick)
    up_place, down_place = tcp_down(pos[:, 2], yaw_place), tcp_down(pos[:, 3], yaw_place)
    motions: list[list] = [[] for _ in range(B)]
    q = q_home

    def extend(per_program):
        nonlocal q
        for b, m in enumerate(per_program):
            motions[b].append(m)
        q = np.stack([m.q[-1] for m in per_program])

    def go(k, T_to, closed, what, instruction=None, q_to=None):
        """Step k's move (its own MoveJ / MoveL, or ``instruction``) to T_to (B, 4, 4) (or,
        for a MoveJ, to the joints q_to)."""
        label = (k, programs[0].steps[k].target)
        linear = np.array([(instruction or p.steps[k].instruction) == "MoveL" for p in programs])
        if (~linear).any():
            if q_to is None:
                q_to = P.solve(T_to[:, None], q, what, ~linear)[:, 0]
            joint = P.move_j(q, q_to, closed, label)
        if linear.any():
            line = P.move_l(q, T_to, closed, label, what, linear)
        extend([line[b] if linear[b] else joint[b] for b in range(B)])

    go(0, up_pick, False, "step 1 (move above the pick)")
    go(1, down_pick, False, "step 2 (pick: down)", "MoveL")
    extend(P.dwell(q, True, (1, "pick")))
    go(1, up_pick, True, "step 2 (pick: up)", "MoveL")
    go(2, up_place, True, "step 3 (move above the place)")
    go(3, down_place, True, "step 4 (place: down)", "MoveL")
    extend(P.dwell(q, False, (3, "place")))
    go(3, up_place, False, "step 4 (place: up)", "MoveL")
    # a MoveL home keeps the jaws' yaw (of the two equivalent ones, the nearer the home's):
    # the pose's position is what home means, and a half turn of the wrist on the way is none
    T_now, T_home = P.fk_user(q), P.fk_user(q_home)
    yaw_now = np.arctan2(T_now[:, 1, 0], T_now[:, 0, 0])
    yaw_home_b = yaw_now + _wrap(2 * (yaw_home - yaw_now)) / 2
    go(4, tcp_down(T_home[:, :3, 3], yaw_home_b), False, "step 5 (move home)", q_to=q_home)
    out = []
    for b in range(B):
        if P.failed[b] is not None:
            out.append(UnreachableError(P.failed[b]))
            continue
        tilt = max(float(np.max(np.arccos(np.clip(-m.tcp_user[:, 2, 2], -1, 1))))
                   for m in motions[b])  # fmt: skip
        out.append(Plan(motions[b], float(P.line_error[b]), tilt))
    return out


class Execution(NamedTuple):
    """Outcomes of executed plans (B,): the object's final pose (B, 3) x, y [m], yaw [rad] in
    the user frame; held (B,): the object was up between the fingers when the carry ended;
    finite (B,): the simulation stayed finite."""

    final_pose: np.ndarray
    held: np.ndarray
    finite: np.ndarray


class PickPlaceTrials:
    """Plans of one object type executed in MJX, batched: the gripper of
    ``grasp_trials.trial_mjcf`` follows each plan's TCP (position and yaw; fingers closed where
    the plan says), the object starts at its pose on the table (the user frame's z = 0).

    ``run(object_pose (B, 3), plans)`` -> ``Execution``. Plans shorter than the longest hold
    their last pose.
    """

    def __init__(self, obj, *, gripper=None, friction: float = 0.8, timestep: float = 0.004):
        import mujoco
        from mujoco import mjx

        from jaxgrasp.sim import grasp_trials as G

        self.obj, self.gripper = obj, gripper or G.Gripper()
        self.mj_model = mujoco.MjModel.from_xml_string(
            G.trial_mjcf(obj, gripper=self.gripper, friction=friction, timestep=timestep)
        )
        self.model = mjx.put_model(self.mj_model)
        self.dt = float(timestep)
        self._run = jax.jit(self._rollout)

    def controls(self, p: Plan) -> tuple[np.ndarray, int]:
        """(N, 6) actuator targets of a plan at every physics step, and the step at which the
        carry ends (the place's descent begins)."""
        t_all, tcp, closed, t0, carry_end = [], [], [], 0.0, None
        for m in p.motions:
            if m.target == "place" and m.instruction == "MoveL" and carry_end is None:
                carry_end = t0
            t_all.append(t0 + m.t)
            tcp.append(m.tcp_user)
            closed.append(m.closed)
            t0 += m.t[-1]
        t_all, tcp, closed = np.concatenate(t_all), np.concatenate(tcp), np.concatenate(closed)
        t_all = t_all + 1e-9 * np.arange(len(t_all))  # strictly increasing for interp
        steps = np.arange(int(np.ceil(t0 / self.dt)) + 1) * self.dt
        xyz = np.stack([np.interp(steps, t_all, tcp[:, k, 3]) for k in range(3)], -1)
        yaw = np.unwrap(np.arctan2(tcp[:, 1, 0], tcp[:, 0, 0]))
        g = self.gripper
        squeeze = 0.5 * g.max_opening + 0.02  # beyond contact: the error is the squeeze
        # the fingers move over the dwell: their command ramps with the share of it closed
        finger = squeeze * np.interp(steps, t_all, closed.astype(float))
        ctrl = np.stack(
            [
                xyz[:, 0],
                xyz[:, 1],
                xyz[:, 2] - 0.3,  # the gripper body's z offset
                np.interp(steps, t_all, yaw),
                finger,
                finger,
            ],
            -1,
        )
        return ctrl, int(round(carry_end / self.dt))

    def _rollout(self, object_pose, ctrl, carry_end):
        from mujoco import mjx

        hh = self.obj.half_height

        def one(pose, c, k_end):
            d = mjx.make_data(self.model)
            qpos = d.qpos.at[0:4].set(c[0, :4]).at[4:6].set(0.0)
            qpos = qpos.at[6:9].set(jnp.stack([pose[0], pose[1], hh + 1e-4]))
            qpos = qpos.at[9:13].set(
                jnp.stack([jnp.cos(pose[2] / 2), 0.0, 0.0, jnp.sin(pose[2] / 2)])
            )
            d = d.replace(qpos=qpos, ctrl=c[0])

            def step(carry, inp):
                d, z_end = carry
                i, u = inp
                d = mjx.step(self.model, d.replace(ctrl=u))
                z_end = jnp.where(i == k_end, d.qpos[8], z_end)
                return (d, z_end), None

            (d, z_end), _ = jax.lax.scan(step, (d, jnp.zeros(())), (jnp.arange(len(c)), c))
            q = d.qpos[9:13]
            yaw = 2 * jnp.arctan2(q[3], q[0])  # the object stays upright on the table
            finite = jnp.all(jnp.isfinite(d.qpos))
            return jnp.stack([d.qpos[6], d.qpos[7], yaw]), z_end > hh + 0.03, finite

        return jax.vmap(one)(object_pose, ctrl, carry_end)

    def run(self, object_pose, plans: list, *, batch: int | None = None,
            duration_s: float | None = None) -> Execution:  # fmt: skip
        """Execute ``plans`` (B of them) from ``object_pose`` (B, 3). batch: pad the rollout to
        this many environments (one compiled shape for every call); duration_s: simulate this
        long (default: the longest plan, rounded up to whole seconds)."""
        pose = np.asarray(object_pose, np.float64)
        if pose.ndim != 2 or pose.shape[1] != 3 or len(pose) != len(plans) or not plans:
            raise ValueError(
                f"object_pose must be (B, 3) for the B = {len(plans)} plans, got {pose.shape}"
            )
        cs = [self.controls(p) for p in plans]
        longest = max(len(c) for c, _ in cs)
        if duration_s is None:  # padded to whole seconds: few distinct lengths, few compiles
            block = int(round(1.0 / self.dt))
            N = block * int(np.ceil(longest / block))
        else:
            N = int(np.ceil(duration_s / self.dt)) + 1
            if N < longest:
                raise ValueError(f"duration_s {duration_s} is shorter than a plan "
                                 f"({longest * self.dt:.2f} s)")  # fmt: skip
        ctrl = np.stack([np.vstack([c, np.repeat(c[-1:], N - len(c), 0)]) for c, _ in cs])
        ends = np.array([k for _, k in cs])
        B = len(plans)
        if batch is not None and batch > B:  # the spare environments repeat the first
            pose = np.concatenate([pose, np.repeat(pose[:1], batch - B, 0)])
            ctrl = np.concatenate([ctrl, np.repeat(ctrl[:1], batch - B, 0)])
            ends = np.concatenate([ends, np.repeat(ends[:1], batch - B)])
        final, held, finite = self._run(
            jnp.asarray(pose, jnp.float32), jnp.asarray(ctrl, jnp.float32), jnp.asarray(ends)
        )
        return Execution(np.asarray(final, np.float64)[:B], np.asarray(held)[:B],
                         np.asarray(finite)[:B])  # fmt: skip
