"""Paper D's self-supervised IK MLP: loss, gradients, training, configs, resume."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import ik_mlp as ik_mlp_experiment
from jaxgrasp.learning import IKMLP, Trainer, TrainSettings, ik_mlp, make_task

from . import dh_oracle


@pytest.fixture(scope="module")
def task():
    return make_task(jg.robots.load("edo"), fixed_joints={3: 0.0, 5: 0.0})


@pytest.fixture(scope="module")
def data(task):
    q, X, o = ik_mlp.dataset(task, jax.random.key(0), 1200)
    return q, X, o


def test_dataset_inside_cube_and_consistent(task, data):
    q, X, o = data
    assert X.shape == (1200, 3) and o.shape == (1200, 3)
    assert np.all(np.asarray(X) >= [-0.5, -0.5, 0.0]) and np.all(np.asarray(X) <= [0.5, 0.5, 1.0])
    np.testing.assert_array_equal(np.asarray(q)[:, [3, 5]], 0.0)
    T = dh_oracle.fk(task.chain, np.asarray(q, np.float64))
    np.testing.assert_allclose(np.asarray(X), T[:, :3, 3], atol=1e-5)
    np.testing.assert_allclose(np.asarray(o), T[:, :3, 2], atol=1e-5)  # approach axis


def test_loss_equals_hand_computation(task, data):
    _, X, o = data
    X, o = X[:5], o[:5]
    model = IKMLP(n_out=4, depth=2, width=16)
    params = model.init(jax.random.key(1), jnp.zeros((1, 6)))
    # by hand: normalise, run the network, map the sigmoid to the joint ranges, NumPy DH oracle
    centre, half = np.array([0.0, 0.0, 0.5]), np.array([0.5, 0.5, 0.5])
    x_in = np.concatenate([(np.asarray(X) - centre) / half, np.asarray(o)], axis=1)
    y = np.asarray(model.apply(params, jnp.asarray(x_in, jnp.float32)))
    lo, hi = np.asarray(task.chain.lower), np.asarray(task.chain.upper)
    q = np.zeros((5, 6))
    q[:, [0, 1, 2, 4]] = lo[[0, 1, 2, 4]] + y * (hi[[0, 1, 2, 4]] - lo[[0, 1, 2, 4]])
    T = dh_oracle.fk(task.chain, q)
    expected = np.mean(
        np.linalg.norm(np.asarray(X) - T[:, :3, 3], axis=1)
        + 1.0
        - np.sum(np.asarray(o) * T[:, :3, 2], axis=1)
    )
    assert abs(float(ik_mlp.loss(model, params, task, X, o)) - expected) < 1e-5
    # the chord variant: ||X - X_hat|| + w ||o - o_hat||, with o_hat the TCP's z axis
    chord = np.mean(
        np.linalg.norm(np.asarray(X) - T[:, :3, 3], axis=1)
        + 0.1 * np.linalg.norm(np.asarray(o) - T[:, :3, 2], axis=1)
    )
    got = ik_mlp.loss(model, params, task, X, o, orientation="chord", orientation_weight=0.1)
    assert abs(float(got) - chord) < 1e-5
    with pytest.raises(ValueError, match="orientation must be one of"):
        ik_mlp.loss(model, params, task, X, o, orientation="angle")
    with pytest.raises(ValueError, match="orientation_loss must be one of"):
        TrainSettings(orientation_loss="angle")
    with pytest.raises(ValueError, match="orientation_weight must be positive"):
        TrainSettings(orientation_weight=0.0)


def test_gradients_reach_every_parameter(task, data):
    _, X, o = data
    for residual in (True, False):
        model = IKMLP(n_out=4, depth=3, width=16, residual=residual)
        params = model.init(jax.random.key(2), jnp.zeros((1, 6)))
        grads = jax.grad(lambda p, m=model: ik_mlp.loss(m, p, task, X[:64], o[:64]))(params)
        for g in jax.tree.leaves(grads):
            assert np.all(np.isfinite(np.asarray(g))) and float(jnp.max(jnp.abs(g))) > 0


def test_quick_training_beats_untrained(task, data):
    _, X, o = data
    train, test = (X[:900], o[:900]), (X[900:], o[900:])
    model = IKMLP(n_out=4, depth=3, width=32)
    trainer = Trainer(model, task, TrainSettings(epochs=40, batch_size=64, learning_rate=3e-3), 900)
    untrained = trainer.init_state(0)["params"]
    pos_untrained = float(jnp.mean(ik_mlp.errors(model, untrained, task, *test)[0]))
    res = trainer.fit(0, train, test, progress=False)
    pos_trained = float(jnp.mean(ik_mlp.errors(model, res.params, task, *test)[0]))
    assert pos_untrained > 500.0  # mm: an untrained net is far from the bound below
    assert pos_trained < 250.0
    assert res.history["train_loss"][-1] < res.history["train_loss"][0]


def test_streaming_mode_trains(task, data):
    _, X, o = data
    model = IKMLP(n_out=4, depth=2, width=16)
    s = TrainSettings(epochs=3, batch_size=128, streaming=True, steps_per_epoch=10)
    res = Trainer(model, task, s, n_train=0).fit(0, (X, o), (X[:200], o[:200]), progress=False)
    assert np.all(np.isfinite(res.history["test_pos_mm"]))


def test_resume_after_kill_gives_the_same_result(task, data, tmp_path):
    _, X, o = data
    # (the model, split and minibatch of test_quick_training_beats_untrained: its compiled epoch
    # and evaluation are reused, another number of epochs compiles nothing)
    train, test = (X[:900], o[:900]), (X[900:], o[900:])
    model = IKMLP(n_out=4, depth=3, width=32)
    trainer = Trainer(model, task, TrainSettings(epochs=6, batch_size=64, checkpoint_every=2), 900)
    ref = trainer.fit(3, train, test, progress=False)

    def kill_at_5(epoch):
        if epoch == 5:
            raise KeyboardInterrupt  # killed after epoch 5; last checkpoint is epoch 4

    with pytest.raises(KeyboardInterrupt):
        trainer.fit(
            3, train, test, checkpoint_dir=str(tmp_path), progress=False, on_epoch_end=kill_at_5
        )
    resumed = trainer.fit(3, train, test, checkpoint_dir=str(tmp_path), progress=False)
    assert resumed.resumed_from_epoch == 4
    for a, b in zip(jax.tree.leaves(ref.params), jax.tree.leaves(resumed.params), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(ref.history["test_pos_mm"], resumed.history["test_pos_mm"])


def test_configs_load_and_reject_unknown_keys(tmp_path):
    for f in sorted(CONFIG_DIR.glob("ik_mlp_*.yaml")):
        cfg = config_lib.load(f, ik_mlp_experiment.Config)
        config_lib.load(f, ik_mlp_experiment.Config, list(cfg.quick))
    paper = CONFIG_DIR / "ik_mlp_paper.yaml"
    with pytest.raises(ValueError, match="unknown key 'train.epoch'"):
        config_lib.load(paper, ik_mlp_experiment.Config, ["train.epoch=3"])
    bad = tmp_path / "bad.yaml"
    bad.write_text(paper.read_text() + "\nlearning_rate: 0.1\n")
    with pytest.raises(ValueError, match="unknown key 'learning_rate'"):
        config_lib.load(bad, ik_mlp_experiment.Config)
    with pytest.raises(ValueError, match="train.epochs must be int"):
        config_lib.load(paper, ik_mlp_experiment.Config, ["train.epochs=many"])
    # floats: 1e-3 is a string to YAML 1.1 (no dot), a number to a user
    lr = config_lib.load(paper, ik_mlp_experiment.Config, ["train.learning_rate=1e-3"])
    assert lr.train.learning_rate == 1e-3 and isinstance(lr.train.learning_rate, float)
    with pytest.raises(ValueError, match="train.learning_rate must be float"):
        config_lib.load(paper, ik_mlp_experiment.Config, ["train.learning_rate=fast"])
    with pytest.raises(ValueError, match="does not exist"):
        config_lib.load(tmp_path / "nope.yaml", ik_mlp_experiment.Config)


def test_bad_task_arguments():
    chain = jg.robots.load("edo")
    with pytest.raises(ValueError, match="fixed_joints keys"):
        make_task(chain, fixed_joints={6: 0.0})
    with pytest.raises(ValueError, match="outside that joint's limits"):
        make_task(chain, fixed_joints={3: 10.0})
    with pytest.raises(ValueError, match="orientation_axis"):
        make_task(chain, orientation_axis="w")
    with pytest.raises(ValueError, match="activation must be one of"):
        IKMLP(n_out=4, activation="swish").init(jax.random.key(0), jnp.zeros((1, 6)))
    with pytest.raises(ValueError, match="batch_size 4096 is larger"):
        Trainer(IKMLP(n_out=6), make_task(chain), TrainSettings(batch_size=4096), n_train=100)


@pytest.mark.parametrize("angle_rad", [1e-5, 1e-4, 0.3])
def test_orientation_error_resolves_small_angles(angle_rad):
    """The approach-axis error is the angle to a vector turned by a known angle (closed form),
    also below float32's arccos resolution (~3.5e-4 rad)."""
    chain = jg.robots.load("edo")
    task = make_task(chain, fixed_joints={3: 0.0, 5: 0.0})
    q, X, o = ik_mlp.dataset(task, jax.random.key(5), 8)
    T = jg.fk(chain, q)  # turn o = TCP z about the TCP x axis (perpendicular to it)
    o_turned = np.cos(angle_rad) * T[:, :3, 2] + np.sin(angle_rad) * T[:, :3, 1]
    _, rot_deg = ik_mlp.errors_from_q(task, q, X, jnp.asarray(o_turned, jnp.float32))
    np.testing.assert_allclose(np.asarray(rot_deg), np.rad2deg(angle_rad), rtol=0.02)


def test_six_joint_full_pose_variant():
    """All joints from position + two TCP axes; the orientation error is the geodesic angle."""
    chain = jg.robots.load("edo")
    task6 = make_task(chain, fixed_joints={}, orientation_axis="zx")
    assert task6.predicted == (0, 1, 2, 3, 4, 5) and task6.n_inputs == 9
    q, X, o = ik_mlp.dataset(task6, jax.random.key(4), 600)
    # at the true joints both error measures are zero (the rebuilt rotation is the TCP's)
    pos_mm, rot_deg = ik_mlp.errors_from_q(task6, q, X, o)
    assert float(jnp.max(pos_mm)) < 1e-3 and float(jnp.max(rot_deg)) < 0.05
    model = IKMLP(n_out=6, depth=2, width=16)
    trainer = Trainer(model, task6, TrainSettings(epochs=5, batch_size=100), 500)
    res = trainer.fit(0, (X[:500], o[:500]), (X[500:], o[500:]), progress=False)
    assert res.history["train_loss"][-1] < res.history["train_loss"][0]
    with pytest.raises(ValueError, match="two distinct"):
        make_task(chain, orientation_axis="zz")


def test_hypotheses_predict_the_candidate_closest_in_fk(task, data):
    _, X, o = data
    X, o = X[:64], o[:64]
    model = IKMLP(n_out=4, depth=2, width=16, hypotheses=3)
    params = model.init(jax.random.key(2), jnp.zeros((1, 6)))
    cand = np.asarray(ik_mlp.candidates_q(model, params, task, X, o), np.float64)  # (64, 3, 6)
    assert cand.shape == (64, 3, 6)
    T = dh_oracle.fk(task.chain, cand.reshape(-1, 6)).reshape(64, 3, 4, 4)
    per = np.linalg.norm(np.asarray(X)[:, None] - T[..., :3, 3], axis=-1) + (
        1.0 - np.sum(np.asarray(o)[:, None] * T[..., :3, 2], axis=-1)
    )
    best = np.argmin(per, axis=1)
    assert len(set(best.tolist())) > 1  # the test means something: different winners
    q = np.asarray(ik_mlp.predict_q(model, params, task, X, o))
    np.testing.assert_allclose(q, cand[np.arange(64), best], atol=1e-6)
    expected = np.mean((1 - ik_mlp.WTA_RELAX) * per.min(1) + ik_mlp.WTA_RELAX * per.mean(1))
    assert abs(float(ik_mlp.loss(model, params, task, X, o)) - expected) < 1e-5
    # the chord variant, winner-take-all over the candidates' ||X - X_hat|| + w ||o - o_hat||
    chord = np.linalg.norm(np.asarray(X)[:, None] - T[..., :3, 3], axis=-1) + 0.1 * np.linalg.norm(
        np.asarray(o)[:, None] - T[..., :3, 2], axis=-1
    )
    expected = np.mean((1 - ik_mlp.WTA_RELAX) * chord.min(1) + ik_mlp.WTA_RELAX * chord.mean(1))
    got = ik_mlp.loss(model, params, task, X, o, orientation="chord", orientation_weight=0.1)
    assert abs(float(got) - expected) < 1e-5
    with pytest.raises(ValueError, match="hypotheses"):
        IKMLP(n_out=4, hypotheses=0).init(jax.random.key(0), jnp.zeros((1, 6)))


def test_target_pose_and_refine(task, data):
    """target_pose: a right-handed rotation whose task axis is o, at X. refine: 0 steps returns
    the MLP's prediction; with all H candidates each seeds its own LM run and the returned one
    has the lowest pos_err + 0.2 rot_err of the H runs (checked against refining each alone)."""
    q, X, o = data
    X, o = X[:48], o[:48]
    T = np.asarray(ik_mlp.target_pose(task, X, o), np.float64)
    R = T[:, :3, :3]
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-5
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-5)
    np.testing.assert_allclose(R[:, :, 2], np.asarray(o), atol=1e-6)
    np.testing.assert_allclose(T[:, :3, 3], np.asarray(X), atol=1e-7)
    model = IKMLP(n_out=4, depth=2, width=16, hypotheses=3)
    params = model.init(jax.random.key(2), jnp.zeros((1, 6)))
    # (144 targets in every jg.ik call below: 48 x 3 candidates, one compiled kernel)
    X144, o144 = data[1][:144], data[2][:144]
    r0 = ik_mlp.refine(model, params, task, X144, o144, steps=0)
    np.testing.assert_allclose(r0.q, ik_mlp.predict_q(model, params, task, X144, o144), atol=1e-6)
    r = ik_mlp.refine(model, params, task, X, o, steps=2, candidates="all")
    cand = ik_mlp.candidates_q(model, params, task, X, o)  # (48, 3, n)
    # each candidate refined on its own, by one jg.ik call over the (3, 48) candidates
    singles = jg.ik(
        task.chain,
        jnp.broadcast_to(ik_mlp.target_pose(task, X, o), (3, 48, 4, 4)),
        key=jax.random.key(0),
        q_init=jnp.swapaxes(cand, 0, 1),
        num_seeds=1,
        max_iters=2,
        pos_tol=1e-7,
        rot_tol=1e-6,
        fixed_joints=(3, 5),
        q_fixed=task.q_fixed,
        orientation_axis=2,
    )
    score = np.asarray(singles.pos_err + 0.2 * singles.rot_err).T  # (48, 3)
    np.testing.assert_allclose(r.pos_err + 0.2 * r.rot_err, score.min(axis=1), rtol=1e-4, atol=1e-7)
    with pytest.raises(ValueError, match="candidates must be"):
        ik_mlp.refine(model, params, task, X, o, steps=1, candidates="some")
    with pytest.raises(ValueError, match="repair must be"):
        ik_mlp.refine(model, params, task, X, o, steps=1, repair=-1)
    with pytest.raises(ValueError, match="repair_pos_tol"):
        ik_mlp.refine(model, params, task, X, o, steps=1, repair=2, repair_pos_tol=0.0)
    with pytest.raises(ValueError, match="X must be"):
        ik_mlp.target_pose(task, X, o[:, :2])


# the repair's own jg.ik compiles (~12 s each beside another test worker)
@pytest.mark.slow
def test_refine_repair_solves_the_worst_and_keeps_batch_axes(task, data):
    """refine(repair=cap): the cap worst targets above tolerance are solved again, the others
    keep their k-step result; the batch axes given come back."""
    _, X, o = data
    model = IKMLP(n_out=4, depth=2, width=16, hypotheses=3)
    params = model.init(jax.random.key(2), jnp.zeros((1, 6)))
    X, o = X[:48], o[:48]
    r = ik_mlp.refine(model, params, task, X, o, steps=2, candidates="all")
    # repair: the `cap` worst targets still above tolerance are solved again by jg.ik's
    # multi-seed LM (an untrained network leaves nearly all of them above it after 2 steps);
    # every other target keeps its 2-step result
    cap = 6
    rr = ik_mlp.refine(model, params, task, X, o, steps=2, candidates="all", repair=cap)
    above = (np.asarray(r.pos_err) > 1e-5) | (np.asarray(r.rot_err) > 1e-4)
    assert above.sum() > cap
    score = np.asarray(r.pos_err + 0.2 * r.rot_err)
    fixed = np.argsort(-np.where(above, score, -1.0))[:cap]
    rest = np.setdiff1d(np.arange(48), fixed)
    np.testing.assert_array_equal(np.asarray(rr.q)[rest], np.asarray(r.q)[rest])
    # the repaired ones are solved, by an FK oracle independent of the solver's own errors
    T_hat = dh_oracle.fk(task.chain, np.asarray(rr.q, np.float64)[fixed])
    np.testing.assert_allclose(T_hat[:, :3, 3], np.asarray(X)[fixed], atol=1e-4)
    cos = np.sum(T_hat[:, :3, 2] * np.asarray(o)[fixed], axis=-1)
    assert np.all(cos > np.cos(1e-3))
    r2d = ik_mlp.refine(
        model, params, task, X.reshape(6, 8, 3), o.reshape(6, 8, 3), steps=2, repair=6
    )
    assert r2d.q.shape == (6, 8, 6) and np.all(np.isfinite(np.asarray(r2d.q)))
