"""Robot programs from demonstrations (paper B): the grammar parser on valid and invalid label
sequences, the program's poses, text and JSON forms, bad input; the FANUC planner: MoveL keeps
the TCP on its line (MuJoCo's kinematics as the oracle), MoveJ moves the joints together, an
unreachable pose is refused before anything moves; (slow: an MJX compile) a pick and place
executed in physics ends at the programmed pose."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from jaxgrasp.learning import program as P
from jaxgrasp.sim import demo_scripts as D
from jaxgrasp.sim import program_exec as X

RUNS = [10, 20, 15, 25, 15, 20, 10]  # frames of <idle, move, pick, move, place, move, idle>


def _labels(seq=(0, 1, 3, 2, 4, 1, 0), runs=RUNS):
    return np.repeat(np.asarray(seq), runs)


def _program(turn=0.5, pick=(0.05, 0.10), place=(-0.12, 0.18)):
    lab = _labels()
    xy = np.full((len(lab), 2), np.nan)
    xy[:30] = pick
    xy[-30:] = place
    return P.program_from_demo(lab, xy, turn_rad=turn, grasp_z_m=0.015, object_name="rectangle")


def test_vocabulary_is_the_demonstrations():
    assert P.PRIMITIVES == D.PRIMITIVES
    assert (P.IDLE, P.MOVEJ, P.MOVEL, P.PICK, P.PLACE) == (D.IDLE, D.MOVEJ, D.MOVEL, D.PICK,
                                                           D.PLACE)  # fmt: skip


def test_parse_valid_sequences():
    runs = P.parse(_labels())
    assert [r[0] for r in runs] == [0, 1, 3, 2, 4, 1, 0]
    assert runs[2][1:] == (30, 45) and runs[-1][2] == sum(RUNS)
    # every move may be either kind; single-frame runs are runs
    assert len(P.parse(_labels((0, 2, 3, 2, 4, 2, 0), [1] * 7))) == 7


@pytest.mark.parametrize(
    "seq,runs,words",
    [
        ((0, 1, 2, 3, 1, 4, 1, 0), [5] * 8, "run 3 .* is MoveL"),  # a move of two kinds
        ((0, 1, 4, 1, 3, 1, 0), [5] * 7, "run 3 .* is place, .* wants pick"),
        ((0, 1, 3, 1, 4), [5] * 5, "ends after 5 runs"),
        ((0, 1, 3, 1, 4, 1, 0, 1), [5] * 8, "run 8 .* follows the grammar's end"),
        ((1, 3, 1, 4, 1, 0), [5] * 6, "run 1 .* is MoveJ, .* wants idle"),
    ],
)
def test_parse_invalid_sequences_name_the_run(seq, runs, words):
    with pytest.raises(P.ProgramError, match=words):
        P.parse(_labels(seq, runs))


def test_parse_bad_input():
    with pytest.raises(P.ProgramError, match="non-empty"):
        P.parse([])
    with pytest.raises(P.ProgramError, match="PRIMITIVES"):
        P.parse([0, 1, 7])  # an unknown primitive
    with pytest.raises(P.ProgramError, match="integers"):
        P.parse([0.0, 1.5])


def test_program_poses_text_and_json():
    prog = _program()
    assert [s.instruction for s in prog.steps] == ["MoveJ", "pick", "MoveL", "place", "MoveJ"]
    np.testing.assert_allclose(prog.pick.position_m, (0.05, 0.10, 0.015))
    np.testing.assert_allclose(prog.steps[0].position_m, (0.05, 0.10, 0.115))
    np.testing.assert_allclose(prog.place.position_m, (-0.12, 0.18, 0.015))
    assert prog.place.turn_rad == 0.5 and prog.steps[4].position_m is None
    text = prog.to_text()
    assert "MoveL  above_place" in text and "X   -120.0" in text and "+28.6 deg" in text
    assert P.from_json(prog.to_json()) == prog


def test_program_from_bad_demonstrations():
    lab = _labels()
    xy = np.full((len(lab), 2), np.nan)
    xy[-30:] = 0.1
    with pytest.raises(P.ProgramError, match="never seen before the pick"):
        P.program_from_demo(lab, xy, turn_rad=0.0, grasp_z_m=0.01, object_name="square")
    with pytest.raises(P.ProgramError, match="object_xy_m"):
        P.program_from_demo(lab, xy[:5], turn_rad=0.0, grasp_z_m=0.01, object_name="square")
    with pytest.raises(P.ProgramError, match="does not|wants"):
        P.program_from_demo(lab[::-1], xy, turn_rad=0.0, grasp_z_m=0.01, object_name="square")


@pytest.mark.parametrize(
    "edit,word",
    [
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d["steps"][1].update(instruction="place"), "grammar"),
        (lambda d: d["steps"][0].update(position_m=[0.0, float("nan"), 0.1]), "position_m"),
        (lambda d: d["steps"][4].update(position_m=[0, 0, 0]), "home"),
        (lambda d: d["steps"][2].update(extra=1), "fields"),
        (lambda d: d.update(approach_m=-0.1), "approach_m"),
        (lambda d: d["steps"].pop(), "steps"),
    ],
)
def test_program_json_is_validated(edit, word):
    d = json.loads(_program().to_json())
    edit(d)
    with pytest.raises(P.ProgramError, match=word):
        P.from_json(json.dumps(d))
    with pytest.raises(P.ProgramError, match="JSON"):
        P.from_json("{not json")


def test_wrap_turn_by_symmetry():
    np.testing.assert_allclose(P.wrap_turn(3.0, np.pi), 3.0 - np.pi)
    np.testing.assert_allclose(P.wrap_turn(1.0, np.pi / 2), 1.0 - np.pi / 2)
    assert P.wrap_turn(2.0, None) == 0.0


# ---------------------------------------------------------------------------------- planning


@pytest.fixture(scope="module")
def plan():
    return X.plan(_program(), 0.2)


def test_movel_keeps_the_tcp_on_its_line_by_mujoco(plan):
    import jaxgrasp as jg

    cell = X.Cell()
    model = mujoco.MjModel.from_xml_string(jg.sim.to_mjcf(cell.chain()))
    data = mujoco.MjData(model)
    T_user_base = np.linalg.inv(np.asarray(cell.T_base_user))
    lines = [m for m in plan.motions if m.instruction == "MoveL"]
    assert len(lines) == 5  # pick down / up, the carry, place down / up
    for m in lines:
        a, b = m.tcp_user[0, :3, 3], m.tcp_user[-1, :3, 3]
        for q in m.q:
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            p = (T_user_base @ np.r_[data.site("tcp").xpos, 1.0])[:3]
            s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            assert np.linalg.norm(p - (a + s * (b - a))) < 1e-3  # within 1 mm of the line
    # the carry's end is the programmed place, above it by the approach height, turned
    carry = lines[2]
    np.testing.assert_allclose(carry.tcp_user[-1, :3, 3], (-0.12, 0.18, 0.115), atol=2e-4)
    yaw = np.arctan2(carry.tcp_user[-1, 1, 0], carry.tcp_user[-1, 0, 0])
    assert abs((yaw - (0.2 + 0.5) + np.pi) % (2 * np.pi) - np.pi) < 1e-3


def test_movej_moves_every_joint_together(plan):
    m = plan.motions[0]
    assert m.instruction == "MoveJ"
    dq = m.q[-1] - m.q[0]
    big = np.abs(dq) > 1e-3
    share = (m.q[:, big] - m.q[0, big]) / dq[big]
    np.testing.assert_allclose(share, np.repeat(share[:, :1], big.sum(), 1), atol=1e-9)
    assert plan.max_tilt_rad < np.radians(1)


def test_equivalent_jaw_yaws_plan_alike(plan):
    other = X.plan(_program(), 0.2 + np.pi)
    for a, b in zip(plan.motions, other.motions, strict=True):
        np.testing.assert_allclose(a.q, b.q, atol=1e-6)


def test_unreachable_pose_is_refused_before_moving():
    far = _program(place=(0.0, -1.2))  # 2.05 m in front of the base: reach is 1.42 m
    with pytest.raises(X.UnreachableError, match="step 3 .*on the MoveL's branch"):
        X.plan(far, 0.0)  # step 3 is a MoveL
    behind = _program(place=(0.0, 1.6))  # reachable, but not on a straight line from the pick
    with pytest.raises(X.UnreachableError, match="step 3 .*branch"):
        X.plan(behind, 0.0)
    with pytest.raises(ValueError, match="grasp_yaw_rad"):
        X.plan(_program(), float("nan"))


# the MoveJ's retry from random starts compiles its own solver (~15 s beside another worker)
@pytest.mark.slow
def test_unreachable_movej_pose_is_refused_after_random_starts():
    far = _program(place=(0.0, -1.2))
    move_j = dataclasses.replace(far.steps[2], instruction="MoveJ")
    far_j = dataclasses.replace(far, steps=(*far.steps[:2], move_j, *far.steps[3:]))
    with pytest.raises(X.UnreachableError, match="step 3 .*out of the FANUC's reach"):
        X.plan(far_j, 0.0)


@pytest.mark.slow
def test_pick_and_place_executed_in_mjx(plan):
    from jaxgrasp.sim.grasp_trials import TrialObject

    trials = X.PickPlaceTrials(TrialObject("box", (0.05, 0.02, 0.015)))
    out = trials.run(np.array([[0.05, 0.10, 0.2]]), [plan])
    assert out.held[0] and out.finite[0]
    np.testing.assert_allclose(out.final_pose[0, :2], (-0.12, 0.18), atol=3e-3)
    assert abs(out.final_pose[0, 2] - 0.7) < np.radians(2)  # picked at 0.2, turned by 0.5
    with pytest.raises(ValueError, match="object_pose"):
        trials.run(np.zeros((2, 3)), [plan])
