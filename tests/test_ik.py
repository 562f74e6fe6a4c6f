import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp as jg

from .conftest import ROBOTS, random_q

N_TARGETS = 300


@pytest.mark.parametrize("name", ROBOTS)
def test_reaches_random_targets(name):
    c = jg.robots.load(name)
    q_true = random_q(c, N_TARGETS, seed=21).astype(np.float32)
    T = jg.fk(c, q_true)
    res = jg.ik(c, T, key=jax.random.key(0))
    assert res.q.shape == (N_TARGETS, 6) and res.success.shape == (N_TARGETS,)
    assert np.mean(res.success) >= 0.99
    # success means what it says, checked independently of the solver's own errors
    pos, rot = jg.se3.pose_error(T, jg.fk(c, res.q))
    ok = np.asarray(res.success)
    assert np.all(np.asarray(pos)[ok] <= 1.05e-4) and np.all(np.asarray(rot)[ok] <= 1.05e-3)
    q = np.asarray(res.q)
    assert np.all(q >= np.asarray(c.lower)) and np.all(q <= np.asarray(c.upper))


def test_unreachable_and_nonfinite_targets_fail_cleanly():
    c = jg.robots.load("edo")
    # (N_TARGETS of them, as above: the same shapes reuse the solver compiled there)
    T = np.tile(np.asarray(jg.fk(c, jnp.full(6, 0.2))), (N_TARGETS, 1, 1))  # reachable
    T[0] = np.eye(4)
    T[0, :3, 3] = [3.0, 0.0, 0.0]  # 3 m away: out of reach
    T[1, 0, 3] = np.nan
    T[2, 0, 0] = np.inf
    res = jg.ik(c, T, key=jax.random.key(1))
    np.testing.assert_array_equal(res.success, [False] * 3 + [True] * (N_TARGETS - 3))
    assert np.all(np.isfinite(np.asarray(res.q)))
    # the unreachable target ends at the closest reachable point: about 3 m - reach away
    assert 1.5 < float(res.pos_err[0]) < 2.5


def test_deterministic_for_a_key():
    c = jg.robots.load("prbt6")
    T = jg.fk(c, random_q(c, N_TARGETS, seed=22))  # (shapes as above: no new compile)
    a, b = jg.ik(c, T, key=jax.random.key(5)), jg.ik(c, T, key=jax.random.key(5))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.iterations, b.iterations)


def test_fixed_joints_paper_d():
    """Paper D fixes q4 = 0 and sets q6 from the object; targets made with those values."""
    c = jg.robots.load("edo")
    q_true = random_q(c, 100, seed=23).astype(np.float32)
    q_true[:, 3] = 0.0
    res = jg.ik(c, jg.fk(c, q_true), key=jax.random.key(2), fixed_joints=(3, 5), q_fixed=q_true)
    np.testing.assert_array_equal(np.asarray(res.q)[:, 3], 0.0)
    np.testing.assert_array_equal(np.asarray(res.q)[:, 5], q_true[:, 5])
    assert np.mean(res.success) >= 0.97  # 4 free joints: fewer solutions, same bar on the pose


def test_position_only_accepts_points():
    c = jg.robots.load("ur5e")
    p = np.asarray(jg.fk(c, random_q(c, 50, seed=24)))[:, :3, 3]
    res = jg.ik(c, p, key=jax.random.key(3), position_only=True)
    assert np.all(res.success)
    pos = np.linalg.norm(np.asarray(jg.fk(c, res.q))[:, :3, 3] - p, axis=-1)
    assert pos.max() <= 1.05e-4


def test_q_init_at_solution_converges_immediately():
    c = jg.robots.load("fanuc_m10ia")
    q = random_q(c, N_TARGETS, seed=25).astype(np.float32)  # (shapes as above: no new compile)
    res = jg.ik(c, jg.fk(c, q), key=jax.random.key(4), q_init=q)
    assert np.all(res.success) and np.all(np.asarray(res.iterations) == 0)


def test_batch_shapes():
    # (a batch shape is flattened: 40 targets and 1 seed, the kernel of the tests of single
    # targets below; the single target with a guess, test_a_target_solves_alone's)
    c = jg.robots.load("edo")
    T = jg.fk(c, jnp.zeros((5, 8, 6)))
    res = jg.ik(c, T, key=jax.random.key(0), num_seeds=1)
    assert res.q.shape == (5, 8, 6) and res.pos_err.shape == (5, 8)
    assert res.success.shape == res.iterations.shape == (5, 8)
    flat = jg.ik(c, T.reshape(40, 4, 4), key=jax.random.key(0), num_seeds=1)
    np.testing.assert_array_equal(np.asarray(res.q).reshape(40, 6), flat.q)
    one = jg.ik(c, T[0, 0], key=jax.random.key(0), q_init=jnp.zeros(6), num_seeds=1)
    assert one.q.shape == (6,) and one.pos_err.shape == () and bool(one.success)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(T_target=np.zeros((5, 3, 4))), r"T_target must have shape \(\.\.\., 4, 4\)"),
        (dict(T_target=np.zeros((5, 3))), "or \\(\\.\\.\\., 3\\) with position_only"),
        (dict(q_init=np.zeros((5, 5))), "q_init must have shape"),
        (dict(q_init=np.zeros((4, 6))), "q_init must broadcast"),
        (dict(fixed_joints=(6,)), "fixed_joints must hold indices"),
        (dict(fixed_joints=(0, 1, 2, 3, 4, 5)), "nothing left to solve for"),
        (dict(q_fixed=np.zeros(3)), "q_fixed must have shape"),
        (dict(pos_tol=0.0), "pos_tol must be a positive"),
        (dict(rot_tol=np.nan), "rot_tol must be a positive"),
        (dict(num_seeds=0), "num_seeds must be >= 1"),
    ],
)
def test_bad_input_raises(kwargs, match):
    c = jg.robots.load("edo")
    args = dict(T_target=np.tile(np.eye(4), (5, 1, 1)), key=jax.random.key(0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        jg.ik(c, **args)


def test_no_recompilation_when_values_change():
    c1, c2 = jg.robots.load("edo"), jg.robots.load("ur5e")
    T = jg.fk(c1, jnp.zeros((40, 6)))
    jg.ik(c1, T, key=jax.random.key(0), num_seeds=1)
    before = importlib.import_module("jaxgrasp.kinematics.ik")._ik_kernel._cache_size()
    for s in range(2):
        jg.ik(c2, T + 0.01 * s, key=jax.random.key(s), num_seeds=1, pos_tol=2e-4)
        jg.ik(c2, T, key=jax.random.key(0), num_seeds=1, max_iters=3 + s)  # a traced bound
        # another batch shape of as many targets, with a guess
        jg.ik(c2, T.reshape(4, 10, 4, 4), key=jax.random.key(s), num_seeds=1, q_init=jnp.zeros(6))
    assert importlib.import_module("jaxgrasp.kinematics.ik")._ik_kernel._cache_size() == before


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_issue_bar_10k_targets(name):
    """The IK bar: >= 99.5% of 10,000 random reachable targets at 0.1 mm and 0.001 rad."""
    c = jg.robots.load(name)
    T = jg.fk(c, random_q(c, 10_000, seed=31).astype(np.float32))
    res = jg.ik(c, T, key=jax.random.key(0))
    assert float(np.mean(res.success)) >= 0.995


def test_orientation_axis_only():
    """Paper D's task: position + approach axis; a spin of the target about its own z axis must
    not matter."""
    c = jg.robots.load("edo")
    q_true = random_q(c, 100, seed=26).astype(np.float32)
    q_true[:, 3] = 0.0
    q_true[:, 5] = 0.0
    T = np.asarray(jg.fk(c, q_true))
    spin = np.array([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], np.float32)
    res = jg.ik(c, T @ spin, key=jax.random.key(6), fixed_joints=(3, 5), orientation_axis=2)
    assert np.mean(res.success) >= 0.97
    T_sol = np.asarray(jg.fk(c, res.q))
    ok = np.asarray(res.success)
    cos = np.sum(T_sol[:, :3, 2] * T[:, :3, 2], axis=-1)
    assert np.all(np.arccos(np.clip(cos[ok], -1, 1)) <= 1.05e-3)
    assert np.all(np.linalg.norm(T_sol[ok, :3, 3] - T[ok, :3, 3], axis=-1) <= 1.05e-4)
    with pytest.raises(ValueError, match="orientation_axis must be"):
        jg.ik(c, T, key=jax.random.key(0), orientation_axis=3)


def test_nonfinite_q_init_and_q_fixed_never_give_nan():
    # (shapes of test_reaches_random_targets and test_fixed_joints_paper_d: no new compile)
    c = jg.robots.load("edo")
    T = jg.fk(c, random_q(c, N_TARGETS, seed=27).astype(np.float32))
    q_init = np.full((N_TARGETS, 6), np.nan, np.float32)
    q_init[0, 2] = np.inf
    q_init[1] = 0.3  # a guess, for contrast: only the non-finite ones are ignored
    res = jg.ik(c, T, key=jax.random.key(8), q_init=q_init)
    assert np.all(np.isfinite(np.asarray(res.q))) and np.mean(res.success) >= 0.99
    # non-finite entries of a guess are ignored (those joints of seed 0 stay random): an
    # all-NaN guess gives what no guess gives, to the bit; the real guess changes the answer
    blind = jg.ik(c, T, key=jax.random.key(8))
    np.testing.assert_array_equal(np.asarray(res.q)[2:], np.asarray(blind.q)[2:])
    np.testing.assert_array_equal(np.asarray(res.q)[0], np.asarray(blind.q)[0])
    assert not np.array_equal(np.asarray(res.q)[1], np.asarray(blind.q)[1])
    q = random_q(c, 100, seed=28).astype(np.float32)
    q[:, 3] = 0.0
    q_fixed = q.copy()
    q_fixed[1, 3] = np.inf
    res = jg.ik(c, jg.fk(c, q), key=jax.random.key(8), fixed_joints=(3, 5), q_fixed=q_fixed)
    assert np.all(np.isfinite(np.asarray(res.q)))
    assert not bool(res.success[1])
    assert np.mean(np.delete(np.asarray(res.success), 1)) >= 0.97


def test_unconverged_run_returns_its_best_iterate():
    """With a tolerance no float32 iterate can meet, ik still returns the lowest-cost iterate, not
    its start: three LM steps from 10 mrad off a solution land within 10 um (Gauss-Newton's
    quadratic convergence), though no target counts as a success."""
    c = jg.robots.load("edo")
    # (40 targets, 1 seed and a guess: test_a_target_solves_alone's batch, no new compile)
    q_true = c.lower + jax.random.uniform(jax.random.key(3), (40, 6)) * (c.upper - c.lower)
    q_true = jnp.clip(q_true, c.lower + 0.1, c.upper - 0.1)
    T = jg.fk(c, q_true)
    start = jg.fk(c, q_true + 0.01)
    start_err = jnp.linalg.norm(start[:, :3, 3] - T[:, :3, 3], axis=-1)
    r = jg.ik(
        c,
        T,
        key=jax.random.key(0),
        q_init=q_true + 0.01,
        num_seeds=1,
        max_iters=3,
        pos_tol=1e-12,
        rot_tol=1e-12,
    )
    assert not bool(jnp.any(r.success))
    assert float(jnp.min(start_err)) > 1e-3
    assert float(jnp.max(r.pos_err)) < 1e-5


def test_a_target_solves_as_it_would_alone():
    """The batch is worked in rounds of the targets still searching (gathered and scattered
    back): every target's iterations and answer must be those of solving it on its own."""
    c = jg.robots.load("edo")
    q_true = random_q(c, 40, seed=27).astype(np.float32)
    rng = np.random.default_rng(27)
    q_init = np.clip(q_true + rng.normal(0.0, 0.6, q_true.shape), c.lower, c.upper)
    T = np.array(jg.fk(c, q_true))
    T[[5, 17, 33], :3, 3] = [3.0, 0.0, 0.0]  # out of reach: they search to max_iters
    # one seed started at q_init, short steps (0.1 rad, so that they take several rounds) that
    # keep cutting the error: no restart, so the answer does not depend on the per-target key
    kw = dict(key=jax.random.key(3), num_seeds=1, max_iters=60, max_step=0.1)
    batch = jg.ik(c, T, q_init=q_init.astype(np.float32), **kw)
    alone = [jg.ik(c, T[i : i + 1], q_init=q_init[i : i + 1].astype(np.float32), **kw)
             for i in range(len(T))]  # fmt: skip
    it_alone = np.array([int(r.iterations[0]) for r in alone])
    assert len(set(it_alone.tolist())) > 5  # targets that take different numbers of rounds
    assert set(it_alone[[5, 17, 33]].tolist()) == {60}
    # (a target that stalls restarts from its random key's sequence: compare the others)
    reachable = np.setdiff1d(np.flatnonzero(it_alone < 30), [5, 17, 33])
    assert len(reachable) >= 30
    np.testing.assert_array_equal(np.asarray(batch.iterations)[reachable], it_alone[reachable])
    q_alone = np.concatenate([np.asarray(r.q) for r in alone])
    np.testing.assert_allclose(np.asarray(batch.q)[reachable], q_alone[reachable], atol=1e-5)
    assert np.all(np.asarray(batch.success)[reachable])
    assert not np.any(np.asarray(batch.success)[[5, 17, 33]])
