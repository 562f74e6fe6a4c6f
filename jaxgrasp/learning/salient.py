"""Training of the salient-object segmenter (paper C, Sec. 3.1.2): the ``u2net.U2Net`` on
square crops and their masks, with paper C's augmentation (``augment.MaskAugment``). The
trained network runs on frames through ``jaxgrasp.experiments.salient_segmenter``.

Training counts steps, not epochs: each step draws its minibatch from (seed, step), so a run
resumed from its checkpoint ends with the parameters of an uninterrupted one. Each step is one
jitted call dispatched from Python (see ``detector_train``: XLA:CPU runs convolutions inside a
loop body far slower).

Shapes: crops (N, S, S, 3) uint8 RGB; masks (N, S, S) bool; S a multiple of 32.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp import sharding
from jaxgrasp.learning import augment, checkpoint, u2net


@dataclasses.dataclass(frozen=True)
class SalientSettings:
    """Steps, minibatch size, peak learning rate (Adam; a linear warm-up over the first 5% of
    the steps, then cosine to zero), checkpoint interval [steps] and the augmentation (None:
    none)."""

    steps: int = 600
    batch_size: int = 8
    learning_rate: float = 2e-3
    checkpoint_every: int = 50
    augment: augment.MaskAugment | None = None

    def __post_init__(self):
        for name in ("steps", "batch_size", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")


def check_crops(images: np.ndarray, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """images (N, S, S, 3) uint8 and masks (N, S, S) bool with S a multiple of 32, or a
    ValueError naming the argument."""
    im, mk = np.asarray(images), np.asarray(masks)
    if im.ndim != 4 or im.shape[-1] != 3 or im.shape[1] != im.shape[2] or len(im) == 0:
        raise ValueError(f"images must be (N, S, S, 3) with N >= 1, got {im.shape}")
    if im.dtype != np.uint8:
        raise ValueError(f"images must be uint8, got {im.dtype}")
    if im.shape[1] % 32:
        raise ValueError(f"images' side must be a multiple of 32, got {im.shape[1]}")
    if mk.shape != im.shape[:3] or mk.dtype != bool:
        raise ValueError(f"masks must be bool {im.shape[:3]}, got {mk.dtype} {mk.shape}")
    return im, mk


class SalientTrainer:
    """Compiles the training step of a (model, settings); ``fit`` trains or resumes. ``mesh``
    (``jaxgrasp.sharding.batch_mesh()``): data-parallel over its devices (variables, optimiser
    state and the crops replicated, each minibatch split along the batch)."""

    def __init__(self, model: u2net.U2Net, settings: SalientSettings, *, mesh=None):
        self.model, self.s, self.mesh = model, settings, mesh
        self._init = jax.jit(self.model.init, static_argnames="train")
        warmup = max(1, settings.steps // 20)
        lr = optax.warmup_cosine_decay_schedule(
            0.0, settings.learning_rate, warmup, max(settings.steps, warmup + 1)
        )
        self.tx = optax.adam(lr)
        self._step = jax.jit(self._step_impl, donate_argnums=(0, 1))

    def init_variables(self, seed: int, side: int) -> dict:
        return self._init(jax.random.key(seed), jnp.zeros((1, side, side, 3)), train=False)

    def _step_impl(self, variables, opt_state, images, masks, key):
        k_batch, k_aug = jax.random.split(key)
        ids = jax.random.choice(k_batch, images.shape[0], (self.s.batch_size,), replace=False)
        x = images[ids].astype(jnp.float32) / 255.0
        y = masks[ids].astype(jnp.float32)
        if self.s.augment is not None:
            x, y = self.s.augment(k_aug, x, y)
        x, y = sharding.constrain_batch((x, y), self.mesh)

        def f(params):
            (fused, sides), new = self.model.apply(
                {**variables, "params": params}, x, train=True, mutable=["batch_stats"]
            )
            return u2net.deep_supervision_loss(fused, sides, y), new

        (value, new), grads = jax.value_and_grad(f, has_aux=True)(variables["params"])
        updates, opt_state = self.tx.update(grads, opt_state, variables["params"])
        params = optax.apply_updates(variables["params"], updates)
        return {**variables, **new, "params": params}, opt_state, value

    def fit(
        self,
        seed: int,
        images: np.ndarray,
        masks: np.ndarray,
        *,
        init: dict | None = None,
        checkpoint_dir=None,
        progress: bool = True,
        desc: str = "train U2Net",
        on_step_end=None,
    ) -> tuple[dict, np.ndarray]:
        """Train from ``init`` (variables, e.g. a generic model to fine-tune; None: fresh ones
        from ``seed``), or resume from ``checkpoint_dir``. Returns (variables, the training loss
        of each step (steps,)). ``on_step_end(step)`` runs after any checkpoint of that
        (1-based) step."""
        from tqdm import tqdm

        im, mk = check_crops(images, masks)
        if self.s.batch_size > len(im):
            raise ValueError(f"batch_size {self.s.batch_size} is larger than the set ({len(im)})")
        if init is None:
            variables = self.init_variables(seed, im.shape[1])
        else:  # a copy: the step donates its arguments, and ``init`` stays the caller's
            variables = jax.tree.map(jnp.array, init)
        state = {
            "variables": variables,
            "opt_state": self.tx.init(variables["params"]),
            "step": jnp.zeros((), jnp.int32),
            "losses": jnp.zeros((self.s.steps,), jnp.float32),
        }
        start, ckpt = 0, None
        if checkpoint_dir is not None:
            ckpt = checkpoint.Checkpoints(checkpoint_dir)
            if ckpt.latest_step() is not None:
                state = ckpt.restore(state)
                start = int(state["step"])
        variables, opt_state, losses = state["variables"], state["opt_state"], state["losses"]
        im_d, mk_d = jnp.asarray(im), jnp.asarray(mk)
        if self.mesh is not None:
            variables, opt_state, im_d, mk_d = sharding.replicate(
                (variables, opt_state, im_d, mk_d), self.mesh
            )
        base = jax.random.key(seed + 104_729)
        bar = tqdm(
            range(start, self.s.steps),
            desc=desc,
            disable=not progress,
            initial=start,
            total=self.s.steps,
        )
        for step in bar:
            variables, opt_state, value = self._step(
                variables, opt_state, im_d, mk_d, jax.random.fold_in(base, step)
            )
            losses = losses.at[step].set(value)
            done = step + 1
            if done % 10 == 0:
                bar.set_postfix(loss=f"{float(value):.3f}")
            if ckpt is not None and (done % self.s.checkpoint_every == 0 or done == self.s.steps):
                ckpt.save(
                    done,
                    {
                        "variables": variables,
                        "opt_state": opt_state,
                        "step": jnp.asarray(done, jnp.int32),
                        "losses": losses,
                    },
                )
            if on_step_end is not None:
                on_step_end(done)
        if ckpt is not None:
            ckpt.close()
        losses = np.asarray(losses)
        if not np.all(np.isfinite(losses)):
            raise FloatingPointError("the training loss is not finite; lower learning_rate")
        return variables, losses
