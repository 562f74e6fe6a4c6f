"""``jaxgrasp bench train-many``: K IK-MLP trainings at once (``learning.train_many``, vmapped)
against the same K trainings one after another, on one device.

Paper D's residual + sine MLP (5 x 81) on the e.DO task, 256-pose minibatches; each K is K
learning rates. Times are of one training epoch (after a warm-up epoch that compiles), median
of repeats, ``block_until_ready``: sequential = K x one model's epoch (``train.run_epoch``, the
compiled epoch every Trainer of this shape shares), at once = one epoch of K stacked models
(``train_many.run_epochs``). Speed-up = sequential / at once.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

import jaxgrasp as jg


def _median_seconds(fn, repeats: int) -> float:
    # one warm-up (compile), then the median of ``repeats`` synchronised calls
    from jaxgrasp.bench.kinematics import median_seconds_jax

    return median_seconds_jax(fn, repeats=repeats, min_seconds=0.0)


def run(
    ks: tuple[int, ...] = (1, 2, 4, 8, 16),
    n_train: int = 4800,
    batch_size: int = 256,
    repeats: int = 5,
    progress: bool = True,
) -> dict:
    """Rows {"k", "sequential_s", "at_once_s", "speedup", "model_epochs_per_s"} per K."""
    from tqdm.auto import tqdm

    from jaxgrasp.io import versions
    from jaxgrasp.learning import ik_mlp, train, train_many

    if not ks or min(ks) < 1:
        raise ValueError(f"ks must be positive, got {ks}")
    task = ik_mlp.make_task(jg.robots.load("edo"), fixed_joints={3: 0.0, 5: 0.0})
    model = ik_mlp.IKMLP(n_out=4, depth=5, width=81, residual=True, activation="sine")
    _, X, o = ik_mlp.dataset(task, jax.random.key(0), n_train)
    base = train.TrainSettings(epochs=100, batch_size=batch_size, learning_rate=3e-3)
    trainer = train.Trainer(model, task, base, n_train)
    key = jax.random.key(1)
    one = trainer.init_state(0)
    t_one = _median_seconds(
        lambda: train.run_epoch(
            model, trainer.shape, None, task, one["params"], one["opt_state"], key, X, o
        )[2],
        repeats,
    )
    rows = []
    for k in tqdm(ks, desc="train-many", disable=not progress):
        lrs = jnp.geomspace(1e-3, 1e-2, k)
        trainers = [
            train.Trainer(model, task, dataclasses.replace(base, learning_rate=float(lr)), n_train)
            for lr in lrs
        ]
        states = [t.init_state(i) for i, t in enumerate(trainers)]
        params = jax.tree.map(lambda *x: jnp.stack(x), *[s["params"] for s in states])
        opt = jax.tree.map(lambda *x: jnp.stack(x), *[s["opt_state"] for s in states])
        keys = jax.random.split(key, k)
        t_k = _median_seconds(
            lambda p=params, s=opt, ks_=keys: train_many.run_epochs(
                model, trainer.shape, task, p, s, ks_, X, o
            )[2],
            repeats,
        )
        rows.append({
            "k": int(k),
            "sequential_s": k * t_one,
            "at_once_s": t_k,
            "speedup": k * t_one / t_k,
            "model_epochs_per_s": k / t_k,
        })  # fmt: skip
    return {
        "benchmark": "train-many",
        "device": f"{jax.devices()[0].platform}: {jax.devices()[0].device_kind}",
        "model": "IK MLP residual + sine, 5 x 81 (paper D)",
        "n_train": n_train,
        "batch_size": batch_size,
        "steps_per_epoch": trainer.steps_per_epoch,
        "repeats": repeats,
        "one_model_epoch_s": t_one,
        "rows": rows,
        "versions": versions(),
    }


def format_table(r: dict) -> str:
    lines = [
        f"device: {r['device']}; {r['model']}, {r['n_train']} poses, minibatch "
        f"{r['batch_size']} ({r['steps_per_epoch']} steps per epoch); one model's epoch "
        f"{r['one_model_epoch_s']:.3g} s",
        "| K models | K epochs one after another [s] | K at once (vmap) [s] | speed-up "
        "| model epochs/s |",
        "|---:|---:|---:|---:|---:|",
    ]
    for row in r["rows"]:
        lines.append(
            f"| {row['k']} | {row['sequential_s']:.3g} | {row['at_once_s']:.3g} | "
            f"{row['speedup']:.2f}x | {row['model_epochs_per_s']:.3g} |"
        )
    return "\n".join(lines)
