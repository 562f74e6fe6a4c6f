"""Photometric augmentation of detector training batches, in the jitted step (dm-pix).

Paper A trains with "colour jitter augmentation in HSV space"; here, per image: brightness,
contrast, saturation and hue jitter (dm-pix's random_* ops), and with a small probability the
image inverted (RandAugment's Invert), which teaches a detector that an object may be darker
than its background as well as brighter. Boxes do not change.
"""

from __future__ import annotations

import dataclasses

import dm_pix as pix
import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class ColourJitter:
    """Ranges of the per-image jitter: brightness +- delta (images in [0, 1]), contrast and
    saturation factors (lo, hi), hue +- delta (a fraction of the hue circle), invert
    probability."""

    brightness: float = 0.25
    contrast: tuple = (0.6, 1.4)
    saturation: tuple = (0.3, 1.5)
    hue: float = 0.5
    invert_probability: float = 0.0

    def __post_init__(self):
        if not (0.0 <= self.invert_probability <= 1.0):
            raise ValueError(f"invert_probability must be in [0, 1], got {self.invert_probability}")
        for name in ("contrast", "saturation"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ValueError(f"{name} must be (lo, hi) with 0 <= lo <= hi, got {(lo, hi)}")

    def __call__(self, key: jax.Array, images: jax.Array) -> jax.Array:
        """images (B, H, W, 3) in [0, 1] -> jittered images, clipped to [0, 1]."""

        def one(k, im):
            kb, kc, ks, kh, ki = jax.random.split(k, 5)
            im = pix.random_brightness(kb, im, self.brightness)
            im = pix.random_contrast(kc, im, *self.contrast)
            im = jnp.clip(im, 0.0, 1.0)  # saturation and hue work on valid RGB
            im = pix.random_saturation(ks, im, *self.saturation)
            im = pix.random_hue(kh, im, self.hue)
            invert = jax.random.bernoulli(ki, self.invert_probability)
            return jnp.clip(jnp.where(invert, 1.0 - im, im), 0.0, 1.0)

        return jax.vmap(one)(jax.random.split(key, images.shape[0]), images)
