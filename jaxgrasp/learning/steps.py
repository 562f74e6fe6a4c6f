"""A training loop that counts steps: each step one jitted call with its own key (from the seed
and the step's number), a checkpoint every few steps, resume from the latest one.

Because a step's minibatch and augmentation come from (seed, step), a run resumed from its
checkpoint ends with the state of an uninterrupted one. Each step is dispatched from Python
(XLA:CPU runs convolutions inside a loop body far slower; see ``detector_train``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp import sharding
from jaxgrasp.learning import checkpoint


def run_steps(
    step: Callable,
    state: Any,
    data: tuple,
    *,
    steps: int,
    seed: int,
    checkpoint_dir=None,
    checkpoint_every: int = 100,
    progress: bool = True,
    desc: str = "train",
    mesh=None,
) -> tuple[Any, np.ndarray]:
    """Run ``state, loss = step(state, *data, key)`` for steps 0..steps-1 (or from the
    checkpoint in ``checkpoint_dir``). ``state`` is a pytree of arrays (parameters, optimiser
    state, ...). ``mesh`` (``jaxgrasp.sharding.batch_mesh()``): state and data are replicated
    on its devices, for a ``step`` that splits its minibatch over them
    (``sharding.constrain_batch``: data-parallel training). Returns (the final state, the loss
    of each step (steps,)); raises FloatingPointError if a loss is not finite."""
    from tqdm.auto import tqdm

    if int(steps) < 1 or int(checkpoint_every) < 1:
        raise ValueError(
            f"steps and checkpoint_every must be >= 1, got {steps}, {checkpoint_every}"
        )
    full = {"state": state, "step": jnp.zeros((), jnp.int32), "losses": jnp.zeros(steps)}
    start, ckpt = 0, None
    if checkpoint_dir is not None:
        ckpt = checkpoint.Checkpoints(checkpoint_dir)
        if ckpt.latest_step() is not None:
            full = ckpt.restore(full)
            start = int(full["step"])
    if mesh is not None:
        full, data = sharding.replicate((full, tuple(data)), mesh)
    state, losses = full["state"], full["losses"]
    base = jax.random.key(seed + 104_729)
    bar = tqdm(range(start, steps), desc=desc, disable=not progress, initial=start, total=steps)
    for k in bar:
        state, value = step(state, *data, jax.random.fold_in(base, k))
        losses = losses.at[k].set(value)
        done = k + 1
        if done % 10 == 0:
            bar.set_postfix(loss=f"{float(value):.3f}")
        if ckpt is not None and (done % checkpoint_every == 0 or done == steps):
            ckpt.save(
                done, {"state": state, "step": jnp.asarray(done, jnp.int32), "losses": losses}
            )
    if ckpt is not None:
        ckpt.close()
    losses = np.asarray(losses)
    if not np.all(np.isfinite(losses)):
        raise FloatingPointError(
            f"{desc}: the training loss is not finite; lower the learning rate"
        )
    return state, losses
