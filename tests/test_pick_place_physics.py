"""jaxgrasp.sim.pick_place in the rendered cell: plans from rendered views and their outcomes in
MuJoCo (the oracle): pushes, pins pushed off, the carry-path search, a blocked descent."""

import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import clutter
from jaxgrasp.sim import scene as S

from .clutter_layouts import lay_across

EGL_OK, EGL_WHY = S.egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")

# MuJoCo is the oracle here: these outcomes (held or lost, where a push leaves a neighbour) are
# those of the MuJoCo pinned in constraints.txt; another version may settle a layout otherwise.
physics_pinned = pytest.mark.physics_pinned


@physics_pinned
def test_push_moves_the_obstacle_away_from_the_target_in_physics():
    from jaxgrasp.sim import pick_place

    cell = clutter.ClutterCell()
    tx, ty = cell.cfg.tray_center
    cell.place({"sponge": (tx, ty, 0.0), "attractor": (tx, ty + 0.06, 0.0)})
    i_t, i_o = cell.class_index("sponge"), cell.class_index("attractor")
    t0, o0 = cell.object_pose(i_t)[:2], cell.object_pose(i_o)[:2]
    obs = jg.grasp.knn_obstacles(
        np.array([t0, o0], np.float32),
        np.array([0.04, 0.018], np.float32),
        0,
        span_radius=0.05,
        k=2,
    )
    assert bool(obs.is_obstacle[0])
    lo = np.array([tx - 0.09, ty - 0.11])
    hi = np.array([tx + 0.09, ty + 0.11])
    p = jg.grasp.plan_push(t0, o0, 0.018, float(obs.overlap[0]), lo, hi)
    push = pick_place.Push(np.asarray(p.start), np.asarray(p.end), "attractor")
    pick_place.pushes.execute_push(cell, pick_place.WorldConfig(), push)
    t1, o1 = cell.object_pose(i_t)[:2], cell.object_pose(i_o)[:2]
    gap0, gap1 = np.linalg.norm(o0 - t0), np.linalg.norm(o1 - t1)
    assert gap1 > gap0 + 0.03  # the obstacle is off the target's circle now
    assert np.linalg.norm(t1 - t0) < 0.01  # and the target stayed where it was
    obs1 = jg.grasp.knn_obstacles(
        np.array([t1, o1], np.float32),
        np.array([0.04, 0.018], np.float32),
        0,
        span_radius=0.05,
        k=2,
    )
    assert not bool(obs1.is_obstacle[0])


@needs_egl
@pytest.mark.slow  # ~55 s of physics on 2 cores
def test_pads_landing_on_a_neighbour_lower_the_clearance_and_push_it():
    """With the corrections the obstacle clearance is the share of the planned pads' footprints
    off other objects. A pen along a beam, 36 mm off its axis: the pads of the
    grasp across the beam (inner faces 24 mm out, 8 mm thick) land on it (clearance < 0.9) and
    the push moves the pen away from the beam. An attractor (r 18 mm) off the beam's side, 45 mm
    along it: inside the kNN circles with the wider obstacle margin (their clearance would be
    0.75), off the pads (clearance 1)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    k = al.INDICATORS.index("obstacle_clearance")
    fixes = frozenset({"orientation", "obstacle"})
    for name, xy in (("correction_pen", (0.38, 0.036)), ("attractor", (0.425, 0.035))):
        world.new_episode(np.random.default_rng(0), 2)
        world.cell.place({"beam": (0.38, 0.0, 0.0), name: (*xy, 0.0)})
        world.target = world.cell.class_index("beam")
        plan = world.plan(fixes, frozenset(), close_view=False)
        assert plan is not None
        if name == "correction_pen":
            assert plan.indicators[k] < 0.9
            assert plan.push is not None and plan.push.label == name
            assert plan.push.end_xy[1] > plan.push.start_xy[1] > 0.0  # away from the beam
            assert not plan.push.over_target and plan.push.then is None
        else:
            assert plan.indicators[k] == 1.0
    world.cell.close()


def _beam_on_blade(world, yaw: float, blade: float) -> None:
    """A new two-object episode: the scissors at (0.38, 0) with yaw ``yaw`` [rad], the target,
    and a beam laid across their blade at angle ``blade`` 30 mm from the crossing, resting on
    it."""
    cell = world.cell
    world.new_episode(np.random.default_rng(0), 2)
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": (0.58, 0.1, 0.0)}, settle_s=0.05)
    lay_across(cell, "beam", 0.03, blade)
    s = cell.class_index("scissors")
    assert cell.resting_on(s) == ["beam"]
    world.target = s


@needs_egl
@physics_pinned
@pytest.mark.slow  # ~55 s of physics
def test_a_neighbour_resting_on_the_target_is_pushed_off_above_it_after_a_slip():
    """The oracle is MuJoCo: a beam laid across one blade of the scissors, 30 mm from their
    crossing, pins that blade: the slip correction's grasp slips with the beam on it. The
    plan's pin push (its top stands a blade's thickness above its class's height, and it
    touches the scissors' mask) runs along the blade, away from the scissors, the pad above
    the blade; after it nothing rests on the scissors and the grasp holds. A beam beside the
    scissors on the tray is no pin (no raised push)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    cell = world.cell
    fixes = frozenset({"slip", "orientation"})
    yaw, blade = 0.4, 0.4 + 0.26  # the scissors' +yaw blade
    s = cell.class_index("scissors")
    held = {}
    for push in (False, True):
        _beam_on_blade(world, yaw, blade)
        plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        pu = plan.push
        pins = [p for p in pu.chain() if p.over_target]  # after any kNN push
        assert len(pins) == 1 and pins[0].label == "beam" and pins[0].z_pad_m > 0.008 + 0.004
        pu = pins[0]
        u = (pu.end_xy - pu.start_xy) / np.linalg.norm(pu.end_xy - pu.start_xy)
        assert u @ np.array([np.cos(blade), np.sin(blade)]) > 0.9  # along the blade, outwards
        if push:
            world.execute_push(pu)  # the pin push alone
            assert cell.resting_on(s) == []
            plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        held[push] = world.grasp(plan).verified
    assert held == {False: False, True: True}
    world.new_episode(np.random.default_rng(0), 2)
    side = (0.38 - 0.05 * np.sin(yaw), 0.05 * np.cos(yaw), yaw)
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": side})
    world.target = s
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    assert plan.push is None or [p.over_target for p in plan.push.chain()] == [False]
    cell.close()


@pytest.mark.slow  # ~36 s of physics; the blocked descent stays in the default run
@needs_egl
@physics_pinned
def test_two_neighbours_resting_on_the_target_are_pushed_off_in_turn():
    """The oracle is MuJoCo: a beam across one blade of the scissors and a correction pen
    across the other: the cycle's push pushes one pin, looks again, and pushes the other, so
    that nothing rests on the scissors (ground truth contacts) and the grasp holds. At the
    gripper's own squeeze: twice it (the thin-target default) presses this 13 mm-wide grasp of
    the blades out of the pads in the carry (1.5 holds; docs/action-learning.md, the squeeze)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(
        clutter.ClutterCell(), pick_place.WorldConfig(slip_squeeze_gain=1.0)
    )
    cell = world.cell
    fixes = frozenset({"slip", "orientation"})
    yaw = 0.4
    world.new_episode(np.random.default_rng(0), 3)
    layout = {"scissors": (0.38, 0.0, yaw), "beam": (0.58, 0.1, 0.0)}
    cell.place({**layout, "correction_pen": (0.58, -0.1, 0.0)}, settle_s=0.05)
    lay_across(cell, "beam", 0.03, yaw + 0.26)
    lay_across(cell, "correction_pen", 0.035, yaw - 0.26)
    s = cell.class_index("scissors")
    assert cell.resting_on(s) == ["beam", "correction_pen"]
    world.target = s
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    world.push(plan)
    assert world.pin_pushes >= 2  # one pin each, then a look that may push again
    assert cell.resting_on(s) == []
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    assert world.grasp(plan).verified
    cell.close()


@pytest.mark.slow  # ~40 s of physics beside another test worker
@needs_egl
def test_a_target_dropped_in_the_carry_is_found_by_the_slip_search():
    """A target on the table between the tray and the bin (where a carry drops it) is outside
    the tray view: not detected without corrections, found and localised (to within 1 cm of
    the ground truth) with the slip correction's search of the carry path."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    world.cell.place({"wrench": (0.13, 0.25, 0.5), "sponge": (0.38, 0.0, 0.0)})
    world.target = world.cell.class_index("wrench")
    truth = world.cell.object_pose(world.target)[:2]
    assert world.plan(frozenset(), frozenset(), close_view=False) is None
    plan = world.plan(frozenset({"slip"}), frozenset({"slip"}), close_view=False)
    assert plan is not None
    assert np.linalg.norm(np.asarray(plan.info["truth_xy"]) - truth) < 1e-9
    assert np.linalg.norm(np.asarray(plan.grasp.xy) - truth) < 0.01
    world.cell.close()


@needs_egl
@physics_pinned
def test_a_descent_blocked_by_a_neighbour_is_an_obstacle_failure():
    """The oracle is MuJoCo: the grasp of lone pliers (10 mm thick; with the slip and
    orientation corrections, a grasp that holds them) is planned, then the layout
    changes under it. A beam (24 mm tall) beside the pliers under one pad: the descent stops
    on the beam's top, more than 10 mm above the commanded height, the jaws close on nothing
    above the pliers, and the failure is an obstacle. The pliers moved 60 mm away (nothing
    under the pads): the descent reaches its height (within the position servo's lag), the jaws
    close on nothing, and the failure is the position. The lone pliers: the descent reaches
    its height and the grasp holds."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    cell = world.cell
    t = cell.class_index("pliers")
    pliers, away = (0.38, 0.0, 0.3), (0.58, 0.1, 0.0)
    fixes = frozenset({"slip", "orientation"})  # the grasp that holds lone pliers
    out = {}
    for name in ("lone", "beam_under_a_pad", "moved"):
        world.new_episode(np.random.default_rng(0), 2)
        cell.place({"pliers": pliers, "beam": away})
        world.target = t
        plan = world.plan(fixes, frozenset(), close_view=False)
        assert plan is not None
        g, yaw = plan.grasp, plan.grasp.yaw
        if name == "beam_under_a_pad":  # the beam's long axis across the jaws' axis
            jaw = np.array([-np.sin(yaw), np.cos(yaw)])  # the gripper's y axis (closing)
            d = 0.5 * g.opening + cell.gripper.pad_half[1] + 0.004
            cell.place({"pliers": pliers, "beam": (*(np.asarray(g.xy) + d * jaw), yaw)})
        if name == "moved":
            cell.place({"pliers": (0.38, -0.06, 0.3), "beam": away})
        out[name] = world.grasp(plan)
    lift = {k: o.info["descent_z"] - o.info["descent_z_cmd"] for k, o in out.items()}
    assert out["lone"].verified and lift["lone"] < 0.008
    assert not out["moved"].verified and out["moved"].cause == "position"
    assert lift["moved"] < 0.008
    o = out["beam_under_a_pad"]
    assert not o.verified and o.cause == "obstacle"
    assert lift["beam_under_a_pad"] > 0.01 and o.info["opening_close"] < 0.003
    cell.close()
