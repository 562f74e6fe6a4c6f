"""Training checkpoints: one orbax folder per run, saved synchronously, restored for resume.

Both trainers (``train.py`` for the IK MLP, ``detector_train.py`` for the detectors) keep their
whole state (parameters, optimiser state, epoch, metrics so far) as one pytree of arrays and
save it every few epochs; a run started again on the same folder continues from the latest.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.numpy as jnp


class Checkpoints:
    """The checkpoint folder of one training run (created if missing; the last two kept)."""

    def __init__(self, folder: str | os.PathLike):
        import orbax.checkpoint as ocp

        self._ocp, self._folder = ocp, os.path.abspath(folder)
        self._mngr = ocp.CheckpointManager(
            self._folder,
            options=ocp.CheckpointManagerOptions(
                max_to_keep=2, create=True, enable_async_checkpointing=False
            ),
        )

    def latest_step(self) -> int | None:
        """The step (here: epochs done) of the newest checkpoint, or None if there is none."""
        return self._mngr.latest_step()

    def restore(self, like: Any) -> Any:
        """The newest checkpoint, as a pytree with the structure, shapes and dtypes of ``like``.

        The arrays come back uncommitted, as freshly computed ones are: orbax's restored arrays
        are committed to a device, which a jitted function sees as a new argument signature and
        compiles again for (seconds per resume on the CPU)."""
        step = self._mngr.latest_step()
        if step is None:
            raise FileNotFoundError("no checkpoint to restore")
        try:
            state = self._mngr.restore(step, args=self._ocp.args.StandardRestore(like))
        except (ValueError, TypeError, KeyError) as err:
            # a folder left by a run of another model or setting: say so, not orbax's trace
            raise ValueError(
                f"{self._folder}: checkpoint {step} does not fit this run's state (written by a "
                f"different model or settings?); remove the folder or train into another one. "
                f"({type(err).__name__}: {str(err)[:200]})"
            ) from err
        return jax.tree.map(jnp.asarray, jax.device_get(state))

    def save(self, step: int, state: Any) -> None:
        """Write ``state`` as checkpoint ``step`` and wait until it is on disk."""
        self._mngr.save(step, args=self._ocp.args.StandardSave(state))
        self._mngr.wait_until_finished()

    def close(self) -> None:
        self._mngr.close()
