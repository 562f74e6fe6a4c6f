"""Checkpoint folders: a save restores exactly; a folder of another run's state is refused by
name instead of resuming into the wrong arrays."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import checkpoint


def test_restore_returns_what_was_saved(tmp_path):
    saved = {"w": jnp.arange(6.0).reshape(2, 3), "epoch": jnp.asarray(3, jnp.int32)}
    c = checkpoint.Checkpoints(tmp_path)
    c.save(3, saved)
    c.close()
    c = checkpoint.Checkpoints(tmp_path)
    assert c.latest_step() == 3
    got = c.restore({"w": jnp.zeros((2, 3)), "epoch": jnp.zeros((), jnp.int32)})
    np.testing.assert_array_equal(got["w"], saved["w"])
    assert int(got["epoch"]) == 3


@pytest.mark.parametrize("like", [{"w": jnp.zeros((4, 3))}, {"v": jnp.zeros((2, 3))}])
def test_a_folder_of_another_state_is_refused_by_name(tmp_path, like):
    c = checkpoint.Checkpoints(tmp_path)
    c.save(1, {"w": jnp.zeros((2, 3))})
    with pytest.raises(ValueError, match="does not fit this run's state"):
        c.restore(like)


def test_restore_without_a_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError):
        checkpoint.Checkpoints(tmp_path).restore({"w": jnp.zeros(2)})
