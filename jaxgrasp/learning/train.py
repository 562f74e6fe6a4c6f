"""Training of the self-supervised IK MLP: optax, jitted epochs, orbax checkpoints, resume.

One epoch is one jitted call (a ``lax.scan`` over minibatches), so the host only touches the
device once per epoch (for the progress bar and the per-epoch metrics). Every
``checkpoint_every`` epochs the whole training state (parameters, optimiser state, epoch, the
metrics so far) is saved with orbax; a run started again with the same checkpoint folder resumes
from the last checkpoint and, since minibatch order and streamed poses depend only on
(seed, epoch, step), ends with exactly the parameters of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import checkpoint, ik_mlp


@dataclasses.dataclass(frozen=True)
class TrainSettings:
    """Optimisation settings (units: epochs, samples, learning rate per step)."""

    epochs: int = 300
    batch_size: int = 256
    learning_rate: float = 1e-3
    final_lr_fraction: float = 0.01  # cosine decay to this fraction of learning_rate
    streaming: bool = False  # draw fresh poses every step instead of a fixed training set
    steps_per_epoch: int = 50  # streaming only
    checkpoint_every: int = 50  # epochs
    # the loss's orientation term (ik_mlp.ORIENTATION_LOSSES): eq. 5's "cosine" or "chord"
    orientation_loss: str = "cosine"
    orientation_weight: float = 1.0  # [m] per unit of the orientation term (eq. 5: 1)

    def __post_init__(self):
        for name in ("epochs", "batch_size", "steps_per_epoch", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (self.learning_rate > 0 and np.isfinite(self.learning_rate)):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not 0 <= self.final_lr_fraction <= 1:
            raise ValueError(f"final_lr_fraction must be in [0, 1], got {self.final_lr_fraction}")
        if not (self.orientation_weight > 0 and np.isfinite(self.orientation_weight)):
            raise ValueError(f"orientation_weight must be positive, got {self.orientation_weight}")
        if self.orientation_loss not in ik_mlp.ORIENTATION_LOSSES:
            raise ValueError(
                f"orientation_loss must be one of {ik_mlp.ORIENTATION_LOSSES}, "
                f"got {self.orientation_loss!r}"
            )


# what ``fit`` records per epoch: the mean training loss, the test set's mean position error [mm]
# and mean orientation error [deg]
HISTORY_COLUMNS = ("train_loss", "test_pos_mm", "test_rot_deg")


@dataclasses.dataclass
class TrainResult:
    params: dict
    history: dict[str, np.ndarray]  # HISTORY_COLUMNS -> (epochs,)
    resumed_from_epoch: int


def adam_cosine(learning_rate, final_lr_fraction, decay_steps) -> optax.GradientTransformation:
    """Adam whose step size decays along a cosine from ``learning_rate`` to
    ``final_lr_fraction * learning_rate`` over ``decay_steps`` steps, then stays there
    (``optax.cosine_decay_schedule``'s formula, written out so that all three may be traced
    arrays: ``optax.inject_hyperparams`` keeps them in the optimiser state)."""

    def schedule(count):
        count = jnp.minimum(count, decay_steps)
        cosine = 0.5 * (1 + jnp.cos(jnp.pi * count / decay_steps))
        return learning_rate * ((1 - final_lr_fraction) * cosine + final_lr_fraction)

    return optax.adam(schedule)


def optimizer(settings: TrainSettings, steps_per_epoch: int) -> optax.GradientTransformation:
    """The trainer's optimiser: ``adam_cosine`` with its hyperparameters injected (arrays in
    the optimiser state, so trainings that differ only in them share one compiled epoch)."""
    return optax.inject_hyperparams(adam_cosine)(
        learning_rate=settings.learning_rate,
        final_lr_fraction=settings.final_lr_fraction,
        decay_steps=float(settings.epochs * steps_per_epoch),
    )


class EpochShape(NamedTuple):
    """What a compiled epoch depends on besides array shapes (hashable, static under jit); the
    learning rate and its decay are not in it: they are arrays of the optimiser state."""

    batch_size: int
    steps_per_epoch: int
    streaming: bool
    orientation_loss: str
    orientation_weight: float


def _loss(model, shape: EpochShape, task, params, X, o, w=None):
    return ik_mlp.loss(
        model, params, task, X, o, w, shape.orientation_loss, shape.orientation_weight
    )


@partial(jax.jit, static_argnames=("model", "shape", "mesh"))
def run_epoch(model, shape: EpochShape, mesh, task, params, opt_state, key, X, o):
    """One epoch of minibatch steps (a ``lax.scan``): (params, opt_state, mean loss). Shared by
    every Trainer of the same model and EpochShape: another learning rate does not recompile."""
    B = shape.batch_size
    # the update reads the hyperparameters from opt_state; these values only build the function
    tx = optax.inject_hyperparams(adam_cosine)(
        learning_rate=1.0, final_lr_fraction=0.0, decay_steps=1.0
    )
    grad_fn = jax.value_and_grad(partial(_loss, model, shape, task))

    def step(carry, k_step):
        params, opt_state = carry
        if shape.streaming:  # fresh poses; those outside the cube get zero weight
            _, Xb, ob, inside = ik_mlp.sample_poses(task, k_step, 2 * B)
            Xb, ob, wb = sharding.constrain_batch((Xb, ob, inside.astype(Xb.dtype)), mesh)
            value, grads = grad_fn(params, Xb, ob, wb)
        else:
            Xb, ob = sharding.constrain_batch((X[k_step], o[k_step]), mesh)
            value, grads = grad_fn(params, Xb, ob)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), value

    if shape.streaming:
        xs = jax.random.split(key, shape.steps_per_epoch)
    else:
        perm = jax.random.permutation(key, X.shape[0])
        xs = perm[: shape.steps_per_epoch * B].reshape(shape.steps_per_epoch, B)
    (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), xs)
    return params, opt_state, jnp.mean(losses)


@partial(jax.jit, static_argnames=("model",))
def evaluate(model, task, params, X, o):
    """(mean position error [mm], mean orientation error [deg]) on poses X (N, 3), o (N, k)."""
    pos_mm, rot_deg = ik_mlp.errors(model, params, task, X, o)
    return jnp.mean(pos_mm), jnp.mean(rot_deg)


def check_poses(task: ik_mlp.Task, train: tuple, test: tuple) -> None:
    """ValueError naming ``train`` or ``test`` unless each is (X (N, 3), o (N, k)), finite."""
    k = task.n_inputs - 3
    for name, (X, o) in (("train", train), ("test", test)):
        if X.ndim != 2 or X.shape[1] != 3 or o.shape != X.shape[:1] + (k,):
            raise ValueError(f"{name} must be (X (N, 3), o (N, {k})), got {X.shape}, {o.shape}")
        if not (np.all(np.isfinite(np.asarray(X))) and np.all(np.isfinite(np.asarray(o)))):
            raise ValueError(f"{name} poses must be finite")


class Trainer:
    """Trains one model on one task with one TrainSettings; ``fit`` can be called for several
    seeds, and Trainers that differ only in ``learning_rate`` / ``final_lr_fraction`` share the
    compiled epoch (``run_epoch``).

    ``mesh`` (``jaxgrasp.sharding.batch_mesh()``): data-parallel training over its devices:
    parameters, optimiser state and the training set replicated, every minibatch split along
    the batch, the gradients summed across devices by XLA (the same steps as on one device, to
    float32 rounding; batch_size should be a multiple of the device count)."""

    def __init__(
        self,
        model: ik_mlp.IKMLP,
        task: ik_mlp.Task,
        settings: TrainSettings,
        n_train: int,
        *,
        mesh=None,
    ):
        self.model, self.task, self.s, self.mesh = model, task, settings, mesh
        steps = settings.steps_per_epoch if settings.streaming else n_train // settings.batch_size
        if steps < 1:
            raise ValueError(
                f"batch_size {settings.batch_size} is larger than the training set ({n_train})"
            )
        self.steps_per_epoch = steps
        self.shape = EpochShape(
            settings.batch_size,
            steps,
            settings.streaming,
            settings.orientation_loss,
            float(settings.orientation_weight),
        )
        self.tx = optimizer(settings, steps)

    def init_state(self, seed: int) -> dict:
        x0 = jnp.zeros((1, self.task.n_inputs), self.task.q_fixed.dtype)
        params = self.model.init(jax.random.key(seed), x0)
        E = self.s.epochs
        return {
            "params": params,
            "opt_state": self.tx.init(params),
            "epoch": jnp.zeros((), jnp.int32),
            "history": {name: jnp.zeros((E,), jnp.float32) for name in HISTORY_COLUMNS},
        }

    def _epoch(self, params, opt_state, key, X, o):
        return run_epoch(self.model, self.shape, self.mesh, self.task, params, opt_state, key, X, o)

    def _eval(self, params, X, o):
        return evaluate(self.model, self.task, params, X, o)

    def fit(
        self,
        seed: int,
        train: tuple,
        test: tuple,
        *,
        checkpoint_dir: str | None = None,
        progress: bool = True,
        on_epoch_end: Callable[[int], None] | None = None,
    ) -> TrainResult:
        """Train from scratch, or resume from ``checkpoint_dir`` if it holds a checkpoint.

        Args:
          seed: initialisation and data-order seed.
          train, test: (X (N, 3), o (N, 3)) arrays (train is ignored when streaming).
          checkpoint_dir: folder for orbax checkpoints (None: no checkpoints).
          on_epoch_end: called with the finished epoch number (1-based), after any checkpoint.
        """
        from tqdm import tqdm

        state = self.init_state(seed)
        ckpt, start = None, 0
        if checkpoint_dir is not None:
            ckpt = checkpoint.Checkpoints(checkpoint_dir)
            if ckpt.latest_step() is not None:
                state = ckpt.restore(state)
                start = int(state["epoch"])
        X_tr, o_tr = train
        X_te, o_te = test
        check_poses(self.task, train, test)
        params, opt_state, history = state["params"], state["opt_state"], state["history"]
        if self.mesh is not None:
            params, opt_state, X_tr, o_tr, X_te, o_te = sharding.replicate(
                (params, opt_state, X_tr, o_tr, X_te, o_te), self.mesh
            )
        base_key = jax.random.key(seed + 1_000_003)
        bar = tqdm(
            range(start, self.s.epochs),
            desc=f"train seed {seed}",
            disable=not progress,
            initial=start,
            total=self.s.epochs,
        )
        t_start = time.perf_counter()
        for epoch in bar:
            key = jax.random.fold_in(base_key, epoch)
            params, opt_state, train_loss = self._epoch(params, opt_state, key, X_tr, o_tr)
            pos, rot = self._eval(params, X_te, o_te)
            values = dict(zip(HISTORY_COLUMNS, (train_loss, pos, rot), strict=True))
            history = {
                k: h.at[epoch].set(values[k].astype(jnp.float32)) for k, h in history.items()
            }
            if not np.isfinite(float(train_loss)):
                raise FloatingPointError(
                    f"training diverged at epoch {epoch + 1} (loss not finite)"
                )
            bar.set_postfix(
                loss=f"{float(train_loss):.4f}",
                pos_mm=f"{float(pos):.1f}",
                rot_deg=f"{float(rot):.2f}",
            )
            done = epoch + 1
            if ckpt is not None and (done % self.s.checkpoint_every == 0 or done == self.s.epochs):
                state = {
                    "params": params,
                    "opt_state": opt_state,
                    "epoch": jnp.asarray(done, jnp.int32),
                    "history": history,
                }
                ckpt.save(done, state)
            if not progress and (done % self.s.checkpoint_every == 0 or done == self.s.epochs):
                # without a bar (logs of unattended runs), a line per checkpoint interval
                print(
                    f"train seed {seed}: epoch {done}/{self.s.epochs},"
                    f" loss {float(train_loss):.4f}, test {float(pos):.2f} mm /"
                    f" {float(rot):.3f} deg, {time.perf_counter() - t_start:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            if on_epoch_end is not None:
                on_epoch_end(done)
        if ckpt is not None:
            ckpt.close()
        return TrainResult(
            params=params,
            history={k: np.asarray(h) for k, h in history.items()},
            resumed_from_epoch=start,
        )
