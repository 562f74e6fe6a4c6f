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


def test_bad_ranges_are_refused():
    with pytest.raises(ValueError, match="invert_probability"):
        augment.ColourJitter(invert_probability=1.5)
    with pytest.raises(ValueError, match="contrast"):
        augment.ColourJitter(contrast=(1.2, 0.8))
