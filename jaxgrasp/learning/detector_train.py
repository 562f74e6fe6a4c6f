"""Training of the learned detectors (a spec: ``ssd.SSDSpec`` or ``yolo.YOLOSpec``): optax,
jitted steps, orbax checkpoints and resume, as ``train.py`` does for the IK MLP.

The training set is held in memory as arrays: images (N, S, S, 3) float in [0, 1] (square,
``image_side`` = S) and ground truth padded to M boxes per image (boxes (N, M, 4) corners in
image fractions, labels (N, M) 0-based classes, valid (N, M)). An epoch visits the minibatches
of a permutation drawn from (seed, epoch), with random horizontal flips, so a run resumed from
its checkpoint ends with exactly the parameters of an uninterrupted one.

Each minibatch is one jitted step dispatched from Python (asynchronously: nothing is read back
inside an epoch). A ``lax.scan`` over the steps would be one call per epoch, but XLA:CPU runs
the convolutions of a loop body far slower than the same step on its own (741 ms against 133 ms
per SSD step, batch 16 at 160 px, 2 cores; experiments/detector_step_timing.py).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import augment, checkpoint, ssd, yolo

OPTIMISERS = ("sgdm", "adam", "rmsprop")  # paper A compares these three
SCHEDULES = ("constant", "cosine")


@dataclasses.dataclass(frozen=True)
class DetectorSettings:
    """Optimisation settings: epochs, minibatch size, learning rate (paper A: SGDM, lr 0.001,
    batch 16, 30 epochs), the optimiser, checkpoint interval [epochs], flips."""

    epochs: int = 30
    batch_size: int = 16
    learning_rate: float = 1e-3
    optimiser: str = "adam"
    momentum: float = 0.9  # SGDM
    checkpoint_every: int = 5
    flip: bool = True  # random horizontal flips
    flip_vertical: bool = False  # and vertical ones (top-down views: any yaw is as likely)
    schedule: str = "constant"  # or "cosine": a 1-epoch linear warm-up, then cosine to 0
    colour_jitter: augment.ColourJitter | None = None  # photometric augmentation, per image
    ground_relight: augment.GroundRelight | None = None  # needs the dataset's foreground masks

    def __post_init__(self):
        for name in ("epochs", "batch_size", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if self.optimiser not in OPTIMISERS:
            raise ValueError(f"optimiser must be one of {OPTIMISERS}, got {self.optimiser!r}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")

    def transform(self, steps_per_epoch: int) -> optax.GradientTransformation:
        lr = self.learning_rate
        if self.schedule == "cosine":
            total = self.epochs * steps_per_epoch
            lr = optax.warmup_cosine_decay_schedule(0.0, lr, min(steps_per_epoch, total // 2),
                                                    total)  # fmt: skip
        if self.optimiser == "sgdm":
            return optax.sgd(lr, momentum=self.momentum)
        if self.optimiser == "rmsprop":
            return optax.rmsprop(lr)
        return optax.adam(lr)


class Dataset(NamedTuple):
    """In-memory training data (module docstring)."""

    images: np.ndarray  # (N, S, S, 3) float32 in [0, 1]
    boxes: np.ndarray  # (N, M, 4) corners, image fractions
    labels: np.ndarray  # (N, M) int, 0-based class
    valid: np.ndarray  # (N, M) bool
    foreground: np.ndarray | None = None  # (N, S, S) bool: any object's mask (ground relight)


def check_dataset(d: Dataset, num_classes: int) -> Dataset:
    """Shapes, dtypes and ranges of a Dataset; ValueError naming the field otherwise."""
    im = np.asarray(d.images)
    if im.ndim != 4 or im.shape[-1] != 3 or im.shape[1] != im.shape[2] or len(im) == 0:
        raise ValueError(f"images must be (N, S, S, 3) with N >= 1, got {im.shape}")
    if not np.issubdtype(im.dtype, np.floating) or not np.all(np.isfinite(im)):
        raise ValueError("images must be finite floats in [0, 1]")
    N = im.shape[0]
    b, lab, v = np.asarray(d.boxes), np.asarray(d.labels), np.asarray(d.valid)
    if b.ndim != 3 or b.shape[0] != N or b.shape[2] != 4:
        raise ValueError(f"boxes must be (N, M, 4) with N = {N}, got {b.shape}")
    if lab.shape != b.shape[:2] or v.shape != b.shape[:2]:
        raise ValueError(f"labels and valid must be {b.shape[:2]}, got {lab.shape}, {v.shape}")
    if np.any(v & ((lab < 0) | (lab >= num_classes))):
        raise ValueError(f"labels must be class indices in [0, {num_classes})")
    bv = b[v.astype(bool)]
    if not np.all(np.isfinite(bv)) or np.any(bv[:, 2:] <= bv[:, :2]):
        raise ValueError("valid boxes must be finite corners with x1 > x0 and y1 > y0")
    fg = d.foreground
    if fg is not None:
        fg = np.asarray(fg)
        if fg.shape != im.shape[:3] or fg.dtype != bool:
            raise ValueError(f"foreground must be bool {im.shape[:3]}, got {fg.dtype} {fg.shape}")
    return Dataset(im.astype(np.float32), b.astype(np.float32), lab.astype(np.int32),
                   v.astype(bool), fg)  # fmt: skip


Spec = ssd.SSDSpec | yolo.YOLOSpec


class DetectorTrainer:
    """Compiles the training step of a (spec, settings); ``fit`` trains or resumes. ``mesh``
    (``jaxgrasp.sharding.batch_mesh()``): data-parallel over its devices (variables, optimiser
    state and the dataset replicated, each minibatch split along the batch; batch statistics
    and gradients over the whole minibatch, reduced by XLA)."""

    def __init__(self, spec: Spec, settings: DetectorSettings, *, mesh=None):
        self.spec, self.s, self.mesh = spec, settings, mesh
        self.model, self.side = spec.model, int(spec.image_side)
        # jitted: flax's init otherwise runs op by op, which takes longer than compiling it
        self._init = jax.jit(self.model.init)
        self._use_steps(1)

    def _use_steps(self, steps_per_epoch: int) -> None:
        # the learning-rate schedule spans the run, so the optimiser depends on the steps
        self.steps_per_epoch = steps_per_epoch
        self.tx = self.s.transform(steps_per_epoch)
        self._step = jax.jit(self._step_impl, donate_argnums=(0, 1))

    def init_state(self, seed: int) -> dict:
        variables = self._init(jax.random.key(seed), jnp.zeros((1, self.side, self.side, 3)))
        return {
            "variables": variables,
            "opt_state": self.tx.init(variables["params"]),
            "epoch": jnp.zeros((), jnp.int32),
            "losses": jnp.zeros((self.s.epochs,), jnp.float32),
        }

    def _step_impl(self, variables, opt_state, data: Dataset, ids, key):
        imgs, bx = data.images[ids], data.boxes[ids]
        if self.s.ground_relight is not None:  # before the flips: the masks are unflipped
            imgs = self.s.ground_relight(jax.random.fold_in(key, 3), imgs, data.foreground[ids])
        if self.s.flip:  # x -> 1 - x for a random half of the batch
            flip = jax.random.bernoulli(key, 0.5, (ids.shape[0],))
            imgs = jnp.where(flip[:, None, None, None], imgs[:, :, ::-1], imgs)
            flipped = jnp.stack([1 - bx[..., 2], bx[..., 1], 1 - bx[..., 0], bx[..., 3]], -1)
            bx = jnp.where(flip[:, None, None], flipped, bx)
        if self.s.flip_vertical:  # y -> 1 - y likewise
            flip = jax.random.bernoulli(jax.random.fold_in(key, 1), 0.5, (ids.shape[0],))
            imgs = jnp.where(flip[:, None, None, None], imgs[:, ::-1], imgs)
            flipped = jnp.stack([bx[..., 0], 1 - bx[..., 3], bx[..., 2], 1 - bx[..., 1]], -1)
            bx = jnp.where(flip[:, None, None], flipped, bx)
        if self.s.colour_jitter is not None:
            imgs = self.s.colour_jitter(jax.random.fold_in(key, 2), imgs)
        assigned = self.spec.assign(bx, data.labels[ids], data.valid[ids])
        imgs, assigned = sharding.constrain_batch((imgs, assigned), self.mesh)

        def f(params):
            outputs, new = self.model.apply(
                {**variables, "params": params}, imgs, train=True, mutable=["batch_stats"]
            )
            return self.spec.loss(outputs, assigned).total, new

        (value, new), grads = jax.value_and_grad(f, has_aux=True)(variables["params"])
        updates, opt_state = self.tx.update(grads, opt_state, variables["params"])
        params = optax.apply_updates(variables["params"], updates)
        return {**variables, **new, "params": params}, opt_state, value

    def _epoch(self, variables, opt_state, key, data: Dataset, steps: int):
        B = self.s.batch_size
        k_perm, k_flip = jax.random.split(key)
        perm = jax.random.permutation(k_perm, data.images.shape[0])[: steps * B].reshape(steps, B)
        flip_keys = jax.random.split(k_flip, steps)
        total = jnp.zeros((), jnp.float32)
        for i in range(steps):
            variables, opt_state, value = self._step(variables, opt_state, data, perm[i],
                                                     flip_keys[i])  # fmt: skip
            total = total + value
        return variables, opt_state, total / steps

    def fit(self, seed: int, data: Dataset, *, checkpoint_dir=None, progress: bool = True,
            on_epoch_end=None) -> tuple[dict, np.ndarray]:  # fmt: skip
        """Train from scratch or resume from ``checkpoint_dir``; returns (variables, the mean
        training loss of each epoch (epochs,)). ``on_epoch_end(epoch)`` runs after any
        checkpoint of that (1-based) epoch."""
        from tqdm import tqdm

        data = check_dataset(data, self.spec.num_classes)
        if self.s.ground_relight is not None and data.foreground is None:
            raise ValueError("ground_relight needs a dataset with foreground masks")
        if data.images.shape[1] != self.side:
            raise ValueError(f"images must be {self.side} px square, got {data.images.shape[1]}")
        steps = len(data.images) // self.s.batch_size
        if steps < 1:
            raise ValueError(
                f"batch_size {self.s.batch_size} is larger than the dataset ({len(data.images)})"
            )
        if steps != self.steps_per_epoch:
            self._use_steps(steps)
        state, start, ckpt = self.init_state(seed), 0, None
        if checkpoint_dir is not None:
            ckpt = checkpoint.Checkpoints(checkpoint_dir)
            if ckpt.latest_step() is not None:
                state = ckpt.restore(state)
                start = int(state["epoch"])
        arrays = Dataset(*(None if x is None else jnp.asarray(x) for x in data))
        variables, opt_state, losses = state["variables"], state["opt_state"], state["losses"]
        if self.mesh is not None:
            variables, opt_state, arrays = sharding.replicate(
                (variables, opt_state, arrays), self.mesh
            )
        base = jax.random.key(seed + 7_919)
        bar = tqdm(range(start, self.s.epochs), desc=f"train detector seed {seed}",
                   disable=not progress, initial=start, total=self.s.epochs)  # fmt: skip
        for epoch in bar:
            key = jax.random.fold_in(base, epoch)
            variables, opt_state, loss = self._epoch(variables, opt_state, key, arrays, steps)
            losses = losses.at[epoch].set(loss)
            bar.set_postfix(loss=f"{float(loss):.3f}")
            done = epoch + 1
            if ckpt is not None and (done % self.s.checkpoint_every == 0 or done == self.s.epochs):
                snapshot = {"variables": variables, "opt_state": opt_state,
                            "epoch": jnp.asarray(done, jnp.int32), "losses": losses}  # fmt: skip
                ckpt.save(done, snapshot)
            if on_epoch_end is not None:
                on_epoch_end(done)
        return variables, np.asarray(losses)
