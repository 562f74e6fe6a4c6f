"""Photometric augmentation: identity and closed-form cases, ranges, determinism, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import augment

IMAGES = jnp.asarray(np.random.default_rng(0).uniform(0.05, 0.95, (3, 8, 8, 3)), jnp.float32)
KEY = jax.random.key(0)


def test_identity_ranges_leave_images_alone_and_invert_inverts():
    ident = augment.ColourJitter(brightness=0.0, contrast=(1, 1), saturation=(1, 1), hue=0.0)
    np.testing.assert_allclose(ident(KEY, IMAGES), IMAGES, atol=1e-5)
    inv = augment.ColourJitter(0.0, (1, 1), (1, 1), 0.0, invert_probability=1.0)
    np.testing.assert_allclose(inv(KEY, IMAGES), 1.0 - IMAGES, atol=1e-5)


def test_zero_saturation_gives_grey_and_jitter_stays_in_range():
    grey = augment.ColourJitter(0.0, (1, 1), (0, 0), 0.0)(KEY, IMAGES)
    np.testing.assert_allclose(grey[..., 0], grey[..., 1], atol=1e-5)
    np.testing.assert_allclose(grey[..., 1], grey[..., 2], atol=1e-5)
    strong = augment.ColourJitter(invert_probability=0.5)
    out = strong(KEY, IMAGES)
    assert out.shape == IMAGES.shape and float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    np.testing.assert_array_equal(out, strong(KEY, IMAGES))  # the key fixes the draw
    assert not np.allclose(out, strong(jax.random.key(1), IMAGES))


def test_ground_relight_scales_the_ground_to_its_level_and_keeps_the_objects():
    images = jnp.full((2, 8, 8, 3), 0.2, jnp.float32).at[:, 2:5, 2:5].set(0.6)
    images = images.at[:, 6, :].set(0.1)  # a shadow row: half the ground's grey
    fg = jnp.zeros((2, 8, 8), bool).at[:, 2:5, 2:5].set(True)
    out = augment.GroundRelight(1.0, level=(0.8, 0.8), tint=0.0)(KEY, images, fg)
    np.testing.assert_allclose(out[:, 2:5, 2:5], 0.6, atol=1e-6)  # objects untouched
    ground = ~np.asarray(fg)
    np.testing.assert_allclose(np.asarray(out)[ground].mean(), 0.8, atol=1e-5)
    # the ground is scaled, not replaced: the shadow stays half as bright as the rest
    np.testing.assert_allclose(out[:, 6, 0] / out[:, 0, 0], 0.5, atol=1e-5)
    never = augment.GroundRelight(0.0)(KEY, images, fg)
    np.testing.assert_array_equal(never, images)


def test_bad_ranges_are_refused():
    with pytest.raises(ValueError, match="invert_probability"):
        augment.ColourJitter(invert_probability=1.5)
    with pytest.raises(ValueError, match="contrast"):
        augment.ColourJitter(contrast=(1.2, 0.8))
    with pytest.raises(ValueError, match="level"):
        augment.GroundRelight(level=(0.0, 0.5))
    with pytest.raises(ValueError, match="probability"):
        augment.GroundRelight(probability=-0.1)
