"""K trainings of one IK MLP at once on one device: settings that differ in the learning rate,
its decay and the seed, vmapped into one jitted epoch.

The paper's 5 x 81 MLP leaves a device mostly idle: one step is a few small matrix products.
Stacking K models' parameters and optimiser states along a new leading axis and ``jax.vmap``-ing
``train.run_epoch`` over it turns K small problems into one K times larger, at much less than K
times the cost (the measured speed-up is in docs/sweeps.md, ``jaxgrasp bench train-many``). The
learning rate and its decay are arrays in each model's optimiser state
(``optax.inject_hyperparams``), so they differ along the axis like the parameters; everything
else (model, batch size, epochs, the loss) must agree.

Each member k trains exactly as ``Trainer(model, task, settings[k], n).fit(seeds[k], ...)``
would (same initialisation, same minibatch order; equal to float32 rounding of the batched
products). A member whose loss stops being finite is frozen at its last finite parameters and
reported (``diverged_at_epoch``); the others go on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning import checkpoint, ik_mlp
from jaxgrasp.learning.train import (
    HISTORY_COLUMNS,
    EpochShape,
    Trainer,
    TrainSettings,
    check_poses,
    evaluate,
    run_epoch,
)

# the fields in which the K settings may differ (arrays of the optimiser state)
INJECTED = ("learning_rate", "final_lr_fraction")


@dataclasses.dataclass
class ManyResult:
    """One member's training: its parameters, per-epoch history (HISTORY_COLUMNS -> (epochs,),
    NaN after a divergence), the epoch its loss stopped being finite (None: it never did)."""

    params: dict
    history: dict[str, np.ndarray]
    diverged_at_epoch: int | None
    resumed_from_epoch: int


@partial(jax.jit, static_argnames=("model", "shape"))
def run_epochs(model, shape: EpochShape, task, params, opt_state, keys, X, o):
    """``run_epoch`` for K stacked models (leading axis of params, opt_state and keys (K,)) on
    the same data: (params, opt_state, mean losses (K,))."""
    one = lambda p, s, k: run_epoch(model, shape, None, task, p, s, k, X, o)  # noqa: E731
    return jax.vmap(one)(params, opt_state, keys)


@partial(jax.jit, static_argnames=("model",))
def evaluate_many(model, task, params, X, o):
    """``evaluate`` for K stacked models: (mean position errors [mm] (K,), [deg] (K,))."""
    return jax.vmap(lambda p: evaluate(model, task, p, X, o))(params)


def _check_compatible(settings: Sequence[TrainSettings]) -> None:
    ref = dataclasses.replace(settings[0], **dict.fromkeys(INJECTED, 1.0))
    for k, s in enumerate(settings[1:], 1):
        other = dataclasses.replace(s, **dict.fromkeys(INJECTED, 1.0))
        if other != ref:
            diff = [f.name for f in dataclasses.fields(ref)
                    if getattr(ref, f.name) != getattr(other, f.name)]  # fmt: skip
            raise ValueError(
                f"settings[{k}] differs from settings[0] in {diff}: only {list(INJECTED)} may "
                "differ between trainings run at once"
            )


def fit_many(
    model: ik_mlp.IKMLP,
    task: ik_mlp.Task,
    settings: Sequence[TrainSettings],
    seeds: Sequence[int],
    train: tuple,
    test: tuple,
    *,
    checkpoint_dir: str | None = None,
    progress: bool = True,
) -> list[ManyResult]:
    """Train K = len(settings) models at once (module docstring).

    Args:
      model, task: as for ``Trainer``.
      settings: K TrainSettings equal but for ``learning_rate`` and ``final_lr_fraction``.
      seeds: K initialisation and data-order seeds (``Trainer.fit``'s ``seed``).
      train, test: (X (N, 3), o (N, k)) arrays shared by all K (train ignored when streaming).
      checkpoint_dir: orbax checkpoints of the stacked state; a rerun resumes from the last.

    Returns:
      K ManyResult, in the order of ``settings``.
    """
    from tqdm import tqdm

    K = len(settings)
    if K < 1 or len(seeds) != K:
        raise ValueError(f"settings and seeds must be non-empty and as long, got {K}, {len(seeds)}")
    _check_compatible(settings)
    check_poses(task, train, test)
    n_train = int(train[0].shape[0])
    trainers = [Trainer(model, task, s, n_train) for s in settings]
    shape, epochs = trainers[0].shape, settings[0].epochs
    states = [t.init_state(int(s)) for t, s in zip(trainers, seeds, strict=True)]
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *states)
    stacked["diverged"] = jnp.full((K,), -1, jnp.int32)  # epoch of divergence, -1: none
    ckpt, start = None, 0
    if checkpoint_dir is not None:
        ckpt = checkpoint.Checkpoints(checkpoint_dir)
        if ckpt.latest_step() is not None:
            stacked = ckpt.restore(stacked)
            start = int(stacked["epoch"][0])
    params, opt_state, history = stacked["params"], stacked["opt_state"], stacked["history"]
    diverged = np.asarray(stacked["diverged"])
    base_keys = [jax.random.key(int(s) + 1_000_003) for s in seeds]  # as Trainer.fit
    X_tr, o_tr = train
    X_te, o_te = test
    bar = tqdm(range(start, epochs), desc=f"train {K} at once", disable=not progress,
               initial=start, total=epochs)  # fmt: skip
    for epoch in bar:
        keys = jnp.stack([jax.random.fold_in(k, epoch) for k in base_keys])
        new_p, new_s, loss = run_epochs(model, shape, task, params, opt_state, keys, X_tr, o_tr)
        ok = np.isfinite(np.asarray(loss)) & (diverged < 0)
        diverged = np.where(~np.isfinite(np.asarray(loss)) & (diverged < 0), epoch + 1, diverged)
        keep = jnp.asarray(ok)

        def take(new, old, keep=keep):  # a diverged member keeps its last finite state
            return jnp.where(keep.reshape(keep.shape + (1,) * (new.ndim - 1)), new, old)

        params = jax.tree.map(take, new_p, params)
        opt_state = jax.tree.map(take, new_s, opt_state)
        pos, rot = evaluate_many(model, task, params, X_te, o_te)
        nan = jnp.float32(jnp.nan)
        values = {n: jnp.where(keep, v.astype(jnp.float32), nan)
                  for n, v in zip(HISTORY_COLUMNS, (loss, pos, rot), strict=True)}  # fmt: skip
        history = {n: h.at[:, epoch].set(values[n]) for n, h in history.items()}
        bar.set_postfix(best_pos_mm=f"{float(np.nanmin(np.asarray(values['test_pos_mm']))):.1f}")
        done = epoch + 1
        every = settings[0].checkpoint_every
        if ckpt is not None and (done % every == 0 or done == epochs):
            state = {
                "params": params,
                "opt_state": opt_state,
                "epoch": jnp.full((K,), done, jnp.int32),
                "history": history,
                "diverged": jnp.asarray(diverged, jnp.int32),
            }
            ckpt.save(done, state)
    if ckpt is not None:
        ckpt.close()
    return [
        ManyResult(
            params=jax.tree.map(lambda x, k=k: x[k], params),
            history={n: np.asarray(h[k]) for n, h in history.items()},
            diverged_at_epoch=None if diverged[k] < 0 else int(diverged[k]),
            resumed_from_epoch=start,
        )
        for k in range(K)
    ]
