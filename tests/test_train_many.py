"""Injected hyperparameters (no recompile across learning rates) and K IK-MLP trainings at once."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxgrasp as jg
from jaxgrasp.learning import ik_mlp, train, train_many
from jaxgrasp.learning.ik_mlp import IKMLP, make_task
from jaxgrasp.learning.train import Trainer, TrainSettings

MODEL = IKMLP(n_out=4, depth=2, width=16)
BASE = TrainSettings(epochs=4, batch_size=64, learning_rate=3e-3, checkpoint_every=2)


@pytest.fixture(scope="module")
def task():
    return make_task(jg.robots.load("edo"), fixed_joints={3: 0.0, 5: 0.0})


@pytest.fixture(scope="module")
def data(task):
    _, X, o = ik_mlp.dataset(task, jax.random.key(0), 800)
    return (X[:640], o[:640]), (X[640:], o[640:])


def test_adam_cosine_is_optax_adam_with_its_cosine_schedule():
    """The written-out schedule with injected hyperparameters against optax's own: the same
    steps over and past the decay."""
    ref = optax.adam(optax.cosine_decay_schedule(0.1, decay_steps=5, alpha=0.2))
    ours = optax.inject_hyperparams(train.adam_cosine)(
        learning_rate=0.1, final_lr_fraction=0.2, decay_steps=5.0
    )
    p_ref = p_ours = {"w": jnp.array([1.0, -2.0, 0.5])}
    s_ref, s_ours = ref.init(p_ref), ours.init(p_ours)
    for i in range(8):
        g = {"w": jnp.array([0.3, -0.1, 2.0]) * (i + 1)}
        u, s_ref = ref.update(g, s_ref, p_ref)
        p_ref = optax.apply_updates(p_ref, u)
        u, s_ours = ours.update(g, s_ours, p_ours)
        p_ours = optax.apply_updates(p_ours, u)
        np.testing.assert_allclose(p_ours["w"], p_ref["w"], rtol=1e-6)


def test_k_trainings_at_once_equal_k_separate_ones(task, data):
    """fit_many over three learning rates and two seeds, and a fourth member that diverges:
    each of the three has the history and parameters of its own Trainer.fit (trainers that
    differ only in the learning rate share one compiled epoch); the diverging one is frozen at
    its last finite parameters and reported, without touching the others."""
    # Adam's steps are about the learning rate: 3e38 overflows float32 within an epoch
    settings = [dataclasses.replace(BASE, learning_rate=lr) for lr in (1e-3, 3e-3, 1e-2, 3e38)]
    seeds = [0, 1, 0, 0]
    many = train_many.fit_many(MODEL, task, settings, seeds, *data, progress=False)
    for k, (s, seed) in enumerate(zip(settings[:3], seeds, strict=False)):
        before = train.run_epoch._cache_size()
        alone = Trainer(MODEL, task, s, 640).fit(seed, *data, progress=False)
        if k > 0:
            assert train.run_epoch._cache_size() == before  # no compile for another lr
        assert many[k].diverged_at_epoch is None
        for name in train.HISTORY_COLUMNS:
            np.testing.assert_allclose(many[k].history[name], alone.history[name], rtol=2e-4)
        leaves = zip(jax.tree.leaves(many[k].params), jax.tree.leaves(alone.params), strict=True)
        for a, b in leaves:
            np.testing.assert_allclose(a, b, atol=2e-5)
    # the members did differ: another learning rate, another seed
    assert not np.allclose(many[0].history["train_loss"], many[1].history["train_loss"])
    assert not np.allclose(many[0].history["train_loss"], many[2].history["train_loss"])
    bad = many[3]
    assert bad.diverged_at_epoch is not None
    assert np.all(np.isnan(bad.history["train_loss"][bad.diverged_at_epoch - 1 :]))
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(bad.params))


def test_resume_after_kill_and_bad_settings(task, data, tmp_path, monkeypatch):
    # (four members, as above: the compiled epochs are reused)
    settings = [dataclasses.replace(BASE, learning_rate=lr) for lr in (1e-3, 3e-3, 1e-2, 3e-2)]
    seeds = [0, 1, 0, 1]
    whole = train_many.fit_many(MODEL, task, settings, seeds, *data, progress=False)
    calls = []
    real = train_many.run_epochs

    def killed_after_two(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(train_many, "run_epochs", killed_after_two)
    with pytest.raises(KeyboardInterrupt):
        train_many.fit_many(MODEL, task, settings, seeds, *data, checkpoint_dir=str(tmp_path),
                            progress=False)  # fmt: skip
    monkeypatch.setattr(train_many, "run_epochs", real)
    resumed = train_many.fit_many(MODEL, task, settings, seeds, *data,
                                  checkpoint_dir=str(tmp_path), progress=False)  # fmt: skip
    assert resumed[0].resumed_from_epoch == 2
    for a, b in zip(whole, resumed, strict=True):
        for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params), strict=True):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match=r"settings\[1\] differs from settings\[0\] in \['batch"):
        train_many.fit_many(MODEL, task, [BASE, dataclasses.replace(BASE, batch_size=32)],
                            [0, 0], *data, progress=False)  # fmt: skip
    (X, o), test = data
    with pytest.raises(ValueError, match="train poses must be finite"):
        bad = np.asarray(X).copy()
        bad[0, 0] = np.nan
        train_many.fit_many(MODEL, task, settings, seeds, (bad, o), test, progress=False)
    with pytest.raises(ValueError, match=r"test must be \(X \(N, 3\)"):
        train_many.fit_many(MODEL, task, settings, seeds, (X, o), (X, o[:, :2]), progress=False)
    with pytest.raises(ValueError, match="as long"):
        train_many.fit_many(MODEL, task, [BASE], [0, 1], *data, progress=False)
