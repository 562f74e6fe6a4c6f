"""General serial chains from robot files: FK and Jacobians against Pinocchio (URDF, real robot
descriptions from example-robot-data) and MuJoCo (MJCF, through MuJoCo's own compiler), the DH
round trip, the MJCF export, IK on the Panda judged by Pinocchio, and bad or hostile files."""

import jax
import mujoco
import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp.kinematics import from_dh

ARM_MJCF = """
<mujoco model="test_arm">
  <compiler angle="{angle}" eulerseq="zyx"/>
  <default>
    <joint range="{r170}" limited="true"/>
    <default class="wrist"><joint axis="0 1 0" range="{r120}"/></default>
  </default>
  <worldbody>
    <body name="base" pos="0.1 0 0.05" euler="{e10} 0 0">
      <joint name="j1" axis="0 0 1"/>
      <geom type="cylinder" size="0.04 0.05"/>
      <body name="upper" pos="0 0 0.2" quat="0.9659258 0 0.2588190 0">
        <joint name="j2" axis="0 1 0" pos="0 0 0.02" ref="{ref}"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="fore" pos="0.3 0 0" childclass="wrist" euler="0 {e20} {e30}">
          <joint name="j3"/>
          <joint name="slide" type="slide" axis="1 0 0" range="-0.05 0.1"/>
          <geom type="mesh" mesh="not_there"/>
          <body name="hand" pos="0.2 0 0" axisangle="1 0 0 {e45}">
            <joint name="j4" axis="1 0 0" limited="false"/>
            <site name="tcp" pos="0.05 0.01 0" euler="0 {e90} 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _arm(angle: str) -> str:
    deg = {"r170": "-170 170", "r120": "-120 120", "e10": 10, "ref": 15, "e20": 20, "e30": 30,
           "e45": 45, "e90": 90}  # fmt: skip
    if angle == "radian":
        deg = {k: " ".join(str(np.deg2rad(float(v))) for v in str(x).split())
               for k, x in deg.items()}  # fmt: skip
    return ARM_MJCF.format(angle=angle, **deg)


def _erd() -> str:
    """example-robot-data's robots folder (a test extra; the test is skipped without it)."""
    import importlib.metadata as md

    try:
        dist = md.distribution("example-robot-data")
    except md.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install -e '.[test]')")
    return str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


class _Pinocchio:
    """Pinocchio's model of a URDF, evaluated at our joint vectors (joints ordered as ``names``)."""

    def __init__(self, path: str, tip: str, names: list[str]):
        self.pin = pytest.importorskip("pinocchio")
        self.model = self.pin.buildModelFromUrdf(path)
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(tip)
        joints = [self.model.joints[self.model.getJointId(name)] for name in names]
        self.idx_q, self.idx_v = [j.idx_q for j in joints], [j.idx_v for j in joints]

    def _q(self, q):
        qp = self.pin.neutral(self.model)
        qp[self.idx_q] = q
        return qp

    def pose(self, q):
        """The tip's placement (pinocchio.SE3) at q."""
        self.pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.fid].copy()

    def jacobian(self, q):
        """(6, n) at the tip, world-aligned axes: the geometric Jacobian."""
        qp = self._q(q)
        self.pin.computeJointJacobians(self.model, self.data, qp)
        self.pin.updateFramePlacements(self.model, self.data)
        J = self.pin.getFrameJacobian(self.model, self.data, self.fid,
                                      self.pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
        return J[:, self.idx_v]

    def solved(self, q_ik, q_target, lower, upper) -> bool:
        """Whether q_ik reaches q_target's pose at 0.1 mm / 1e-3 rad, inside the limits."""
        got, want = self.pose(q_ik), self.pose(q_target)
        pos = np.linalg.norm(got.translation - want.translation)
        rot = np.linalg.norm(self.pin.log3(want.rotation.T @ got.rotation))
        inside = np.all(q_ik >= lower - 1e-6) and np.all(q_ik <= upper + 1e-6)
        return bool(pos <= 1e-4 and rot <= 1e-3 and inside)


URDFS = {  # (file below example-robot-data's robots/, tip link)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "panda_finger": ("panda_description/urdf/panda.urdf", "panda_leftfinger"),  # a prismatic joint
}


@pytest.mark.parametrize("robot", list(URDFS))
def test_urdf_fk_and_jacobian_equal_pinocchio(robot, x64):
    rel, tip = URDFS[robot]
    path = f"{_erd()}/{rel}"
    chain, names = jg.robots.from_urdf(path, tip_link=tip)
    ref = _Pinocchio(path, tip, names)
    assert ("prismatic" in chain.joint_types) == (robot == "panda_finger")
    rng = np.random.default_rng(0)
    q = rng.uniform(np.asarray(chain.lower), np.asarray(chain.upper), (20, chain.n_joints))
    T, J = np.asarray(jg.fk(chain, q)), np.asarray(jg.jacobian(chain, q))
    for k in range(len(q)):
        np.testing.assert_allclose(T[k], ref.pose(q[k]).homogeneous, atol=1e-9)
        np.testing.assert_allclose(J[k], ref.jacobian(q[k]), atol=1e-9)


@pytest.mark.parametrize("angle", ["degree", "radian"])
def test_mjcf_fk_equals_mujoco(angle, x64):
    """Defaults, childclass, euler / quat / axisangle frames, a joint anchor, a ref, a slide
    joint and a site as the tip, in degrees and radians; the mesh geom is dropped, not read."""
    xml = _arm(angle)
    chain, names = jg.robots.from_mjcf(xml, tip="tcp")
    assert names == ["j1", "j2", "j3", "slide", "j4"]
    assert chain.joint_types == ("revolute",) * 3 + ("prismatic", "revolute")
    np.testing.assert_allclose(np.asarray(chain.upper)[:3], np.deg2rad([170, 170, 120]), atol=1e-6)
    ref = xml.replace('<geom type="mesh" mesh="not_there"/>', '<geom type="sphere" size="0.01"/>')
    ref = ref.replace("<compiler ", '<compiler boundmass="1e-6" boundinertia="1e-10" ')
    m = mujoco.MjModel.from_xml_string(ref)
    d = mujoco.MjData(m)
    q = np.random.default_rng(1).uniform(np.asarray(chain.lower), np.asarray(chain.upper), (25, 5))
    T = np.asarray(jg.fk(chain, q))
    for k in range(len(q)):
        d.qpos[:] = q[k]
        mujoco.mj_kinematics(m, d)
        want = np.eye(4)
        want[:3, :3], want[:3, 3] = d.site_xmat[0].reshape(3, 3), d.site_xpos[0]
        np.testing.assert_allclose(T[k], want, atol=1e-9)


def test_dh_chains_convert_exactly(x64):
    for name in jg.robots.names():
        c = jg.robots.load(name)
        s = from_dh(c)
        q = np.random.default_rng(2).uniform(np.asarray(c.lower), np.asarray(c.upper), (40, 6))
        np.testing.assert_allclose(np.asarray(jg.fk(s, q)), np.asarray(jg.fk(c, q)), atol=1e-12)
        np.testing.assert_allclose(
            np.asarray(jg.jacobian(s, q)), np.asarray(jg.jacobian(c, q)), atol=1e-12
        )
    dh = dict(d=[0.1, 0.0, 0.2], a=[0.0, 0.05, 0.3], alpha=[0.0, -1.2, 0.4], sign=[1, -1, 1])
    craig = jg.dh_chain(**dh, offset=[0.1, 0.2, -0.3], convention="modified")
    q = np.random.default_rng(3).uniform(-2, 2, (40, 3))
    s = from_dh(craig)
    np.testing.assert_allclose(np.asarray(jg.fk(s, q)), np.asarray(jg.fk(craig, q)), atol=1e-12)


def test_serial_chain_exports_to_mujoco(x64):
    """The general chain -> jg.sim.to_mjcf -> MuJoCo's kinematics at the ``tcp`` site."""
    chain, _ = jg.robots.from_mjcf(_arm("degree"), tip="tcp")
    m = mujoco.MjModel.from_xml_string(jg.sim.to_mjcf(chain))
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    q = np.random.default_rng(4).uniform(np.asarray(chain.lower), np.asarray(chain.upper), (20, 5))
    T = np.asarray(jg.fk(chain, q))
    for k in range(len(q)):
        d.qpos[:] = q[k]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(T[k, :3, 3], d.site_xpos[sid], atol=1e-9)
        np.testing.assert_allclose(T[k, :3, :3], d.site_xmat[sid].reshape(3, 3), atol=1e-9)


@pytest.mark.slow  # ~60 s on 2 cores; the UR5 and MJCF IK checks stay in the default run
def test_ik_on_the_panda_judged_by_pinocchio():
    """7 joints (redundant): targets from q uniform inside the limits; success checked with
    Pinocchio's FK of the returned q at 0.1 mm / 1e-3 rad and inside the limits."""
    path = f"{_erd()}/panda_description/urdf/panda.urdf"
    chain, names = jg.robots.from_urdf(path, tip_link="panda_hand")
    ref = _Pinocchio(path, "panda_hand", names)
    lo, hi = np.asarray(chain.lower), np.asarray(chain.upper)
    q = np.random.default_rng(5).uniform(lo, hi, (200, 7)).astype(np.float32)
    res = jg.ik(chain, jg.fk(chain, q), key=jax.random.key(0))
    q_ik = np.asarray(res.q, np.float64)
    ok = sum(ref.solved(q_ik[k], q[k], lo, hi) for k in range(len(q)))
    assert ok / len(q) >= 0.99, ok


HOSTILE = {
    "billion laughs": """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>
<robot name="&lol2;"><link name="a"/></robot>""",
    "external entity": """<?xml version="1.0"?>
<!DOCTYPE r [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<robot name="&xxe;"><link name="a"/></robot>""",
}


def _urdf(joints: str, links=("a", "b", "c")) -> str:
    return "<robot name='t'>" + "".join(f"<link name='{x}'/>" for x in links) + joints + "</robot>"


J_AB = ("<joint name='ab' type='revolute'><parent link='a'/><child link='b'/>"
        "<limit lower='-1' upper='1'/></joint>")  # fmt: skip


@pytest.mark.parametrize(
    "text, match",
    [
        (HOSTILE["billion laughs"], "refused"),
        (HOSTILE["external entity"], "refused"),
        ("<robot><link name='a'", "not well-formed"),
        ("<mujoco/>", "not a URDF"),
        ("not/a/file.urdf", "path to a file or an XML string"),
        (_urdf(J_AB, links=("a", "b")).replace("upper='1'", "upper='nan'"), "finite"),
        (_urdf(J_AB, links=("a", "b")).replace("lower='-1'", "lower='2'"), "lower must be <="),
        (_urdf(J_AB.replace("revolute", "floating"), links=("a", "b")), "only fixed"),
        (_urdf(J_AB.replace("</joint>", "<mimic joint='x'/></joint>"), links=("a", "b")),
         "mimic"),
        (_urdf(J_AB + J_AB.replace("'ab'", "'ab2'")), "two parent joints"),
        (_urdf(J_AB.replace("<origin", "<x").replace("type='revolute'>",
                                                       "type='revolute'><origin xyz='0 inf 0'/>"),
               links=("a", "b")), "finite"),
    ],
)  # fmt: skip
def test_bad_urdf_is_named(text, match):
    with pytest.raises(ValueError, match=match):
        jg.robots.from_urdf(text)


def test_bad_links_are_named():
    good = _urdf(J_AB, links=("a", "b"))
    with pytest.raises(ValueError, match="base_link 'x' is not a link"):
        jg.robots.from_urdf(good, base_link="x")
    with pytest.raises(ValueError, match="tip_link 'y' is not a link"):
        jg.robots.from_urdf(good, tip_link="y")
    with pytest.raises(ValueError, match="is not below base_link"):
        jg.robots.from_urdf(good, base_link="b", tip_link="a")
    two_roots = _urdf(J_AB)  # c hangs nowhere
    with pytest.raises(ValueError, match="root links"):
        jg.robots.from_urdf(two_roots)
    fixed_only = _urdf(J_AB.replace("revolute", "fixed"), links=("a", "b"))
    with pytest.raises(ValueError, match="no moving joint"):
        jg.robots.from_urdf(fixed_only)
    chain, names = jg.robots.from_urdf(good)
    assert names == ["ab"] and chain.joint_types == ("revolute",)
    np.testing.assert_allclose(np.asarray(chain.axis), [[1.0, 0.0, 0.0]])  # URDF's default


def test_bad_mjcf_is_named():
    with pytest.raises(ValueError, match="not an MJCF"):
        jg.robots.from_mjcf("<robot/>", tip="x")
    with pytest.raises(ValueError, match="includes other files"):
        jg.robots.from_mjcf("<mujoco><include file='../../etc/passwd'/></mujoco>", tip="x")
    with pytest.raises(ValueError, match="refused"):
        jg.robots.from_mjcf(HOSTILE["external entity"].replace("robot", "mujoco"), tip="x")
    with pytest.raises(ValueError, match="neither a body nor a site"):
        jg.robots.from_mjcf(_arm("degree"), tip="nope")
    ball = _arm("degree").replace(
        '<joint name="j1" axis="0 0 1"/>', '<joint name="j1" type="ball" range="0 90"/>'
    )
    with pytest.raises(ValueError, match="ball or free"):
        jg.robots.from_mjcf(ball, tip="tcp")
    with pytest.raises(ValueError, match="not below base"):
        jg.robots.from_mjcf(_arm("degree"), tip="base", base="hand")


@pytest.mark.slow  # ~2-3 min on 2 cores (two 7-DOF solves with 16 seeds)
def test_posture_term_pulls_a_redundant_arm_towards_its_rest_configuration():
    """Panda (7 joints): targets made from configurations near its rest pose. Without the
    posture term the solver returns whichever of the self-motion's solutions a seed reaches;
    with it (null-space pull, seed 0 at rest, the converged seed nearest rest chosen) the
    solutions lie closer to rest, and every target is still solved."""
    path = f"{_erd()}/panda_description/urdf/panda.urdf"
    chain, _ = jg.robots.from_urdf(path, tip_link="panda_hand")
    rest = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], np.float32)
    rng = np.random.default_rng(6)
    q = np.clip(rest + rng.normal(0, 0.25, (100, 7)), np.asarray(chain.lower) + 0.01,
                np.asarray(chain.upper) - 0.01).astype(np.float32)  # fmt: skip
    T = jg.fk(chain, q)
    plain = jg.ik(chain, T, key=jax.random.key(0))
    posture = jg.ik(chain, T, key=jax.random.key(0), q_rest=rest)
    assert bool(np.all(plain.success)) and bool(np.all(posture.success))
    d_plain = np.linalg.norm(np.asarray(plain.q) - rest, axis=1)
    d_posture = np.linalg.norm(np.asarray(posture.q) - rest, axis=1)
    assert d_posture.mean() < 0.5 * d_plain.mean()
    with pytest.raises(ValueError, match="posture_weight"):
        jg.ik(chain, T, key=jax.random.key(0), q_rest=rest, posture_weight=0.0)
    with pytest.raises(ValueError, match="q_rest"):
        jg.ik(chain, T, key=jax.random.key(0), q_rest=rest[:6])
    with pytest.raises(ValueError, match="q_rest must be finite"):
        jg.ik(chain, T, key=jax.random.key(0), q_rest=np.full(7, np.nan, np.float32))


IK_BAR = {  # robot -> (file below example-robot-data's robots/, tip link)
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
}


@pytest.mark.slow  # 10,000 targets per robot, four robots: ~4 min on 2 cores
@pytest.mark.parametrize("robot", list(IK_BAR))
def test_ik_bar_on_robot_files_judged_by_pinocchio(robot):
    """>= 99.9% of 10,000 random reachable targets (q uniform inside the limits) at 0.1 mm /
    1e-3 rad within the limits, judged by Pinocchio's FK of the returned joints."""
    rel, tip = IK_BAR[robot]
    path = f"{_erd()}/{rel}"
    chain, names = jg.robots.from_urdf(path, tip_link=tip)
    ref = _Pinocchio(path, tip, names)
    lo, hi = np.asarray(chain.lower), np.asarray(chain.upper)
    q = np.random.default_rng(11).uniform(lo, hi, (10_000, chain.n_joints))
    res = jg.ik(chain, jg.fk(chain, q.astype(np.float32)), key=jax.random.key(0))
    q_ik = np.asarray(res.q, np.float64)
    ok = sum(ref.solved(q_ik[k], q[k], lo, hi) for k in range(len(q)))
    print(f"{robot}: {ok} of {len(q)} targets solved")
    assert ok / len(q) >= 0.999, ok


def test_a_cycle_is_named():
    """a -> b and b -> a: no root at all, or, below a separate root, a cycle on the way up."""
    ba = J_AB.replace("'ab'", "'ba'").replace("parent link='a'", "parent link='B'")
    ba = ba.replace("child link='b'", "child link='a'").replace("link='B'", "link='b'")
    with pytest.raises(ValueError, match="0 root links"):
        jg.robots.from_urdf(_urdf(J_AB + ba, links=("a", "b")))
    with pytest.raises(ValueError, match="cycle"):
        jg.robots.from_urdf(_urdf(J_AB + ba, links=("a", "b", "root")), base_link="root",
                            tip_link="a")  # fmt: skip


SMALL = _urdf(
    J_AB.replace("<limit", "<origin xyz='0 0 0.3'/><axis xyz='0 0 1'/><limit")
    + "<joint name='bc' type='revolute'><parent link='b'/><child link='c'/>"
    "<origin xyz='0.4 0 0' rpy='1.5707963 0 0'/><axis xyz='0 0 1'/>"
    "<limit lower='-2' upper='2'/></joint>"
    + "<joint name='cd' type='prismatic'><parent link='c'/><child link='d'/>"
    "<origin xyz='0.1 0 0'/><axis xyz='1 0 0'/><limit lower='0' upper='0.2'/></joint>",
    links=("a", "b", "c", "d"),
)


def test_serial_chain_link_frames_and_ik_options():
    """link_frames ends at the last joint's frame (the flange: fk with an identity tool);
    IK on a serial chain with a prismatic joint, position-only, with a fixed joint (kept at its
    value exactly), from random reachable targets."""
    chain, names = jg.robots.from_urdf(SMALL)
    assert names == ["ab", "bc", "cd"] and chain.joint_types[-1] == "prismatic"
    rng = np.random.default_rng(8)
    q = rng.uniform(np.asarray(chain.lower), np.asarray(chain.upper), (64, 3)).astype(np.float32)
    frames = np.asarray(jg.link_frames(chain, q))
    assert frames.shape == (64, 4, 4, 4)
    np.testing.assert_allclose(frames[:, 0], np.broadcast_to(np.eye(4), (64, 4, 4)))
    np.testing.assert_allclose(frames[:, -1], np.asarray(jg.fk(chain.flange(), q)), atol=1e-6)
    p = np.asarray(jg.fk(chain, q))[:, :3, 3]
    res = jg.ik(chain, p, key=jax.random.key(1), position_only=True, fixed_joints=(2,), q_fixed=q)
    assert float(np.mean(res.success)) >= 0.95
    np.testing.assert_array_equal(np.asarray(res.q)[:, 2], q[:, 2])  # the slide stays put
    got = np.asarray(jg.fk(chain, res.q))[:, :3, 3]
    ok = np.asarray(res.success)
    assert np.all(np.linalg.norm(got - p, axis=1)[ok] <= 1e-4 + 1e-6)
