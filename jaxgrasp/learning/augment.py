"""Photometric augmentation of detector training batches, in the jitted step (dm-pix).

Paper A trains with "colour jitter augmentation in HSV space"; here, per image: brightness,
contrast, saturation and hue jitter (dm-pix's random_* ops), and with a small probability the
image inverted (RandAugment's Invert), which teaches a detector that an object may be darker
than its background as well as brighter. Boxes do not change.

``GroundRelight`` uses the renders' instance masks: it rescales the ground (every pixel outside
the objects) to a random grey level and tint while the objects keep theirs. Shadows stay
shadows (the ground is scaled, not replaced), so a detector trained on dark tables also sees
dark objects and their shadows on bright ones; inverting the whole image cannot give that (it
turns shadows bright).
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


@dataclasses.dataclass(frozen=True)
class GroundRelight:
    """With ``probability`` per image, the ground (pixels outside the foreground mask) scaled so
    that its mean grey level becomes a draw from ``level`` (lo, hi) in [0, 1], each channel by a
    further factor 1 +- ``tint``; foreground pixels unchanged."""

    probability: float = 0.5
    level: tuple = (0.05, 0.95)
    tint: float = 0.1

    def __post_init__(self):
        lo, hi = self.level
        if not (0.0 <= self.probability <= 1.0):
            raise ValueError(f"probability must be in [0, 1], got {self.probability}")
        if not 0.0 < lo <= hi <= 1.0:
            raise ValueError(f"level must be (lo, hi) with 0 < lo <= hi <= 1, got {self.level}")
        if not 0.0 <= self.tint < 1.0:
            raise ValueError(f"tint must be in [0, 1), got {self.tint}")

    def __call__(self, key: jax.Array, images: jax.Array, foreground: jax.Array) -> jax.Array:
        """images (B, H, W, 3) in [0, 1], foreground (B, H, W) bool -> relit images."""

        def one(k, im, fg):
            kp, kl, kt = jax.random.split(k, 3)
            ground = ~fg[..., None]
            n = jnp.maximum(jnp.sum(ground), 1)
            mean = jnp.sum(jnp.where(ground, im, 0.0)) / (3 * n)  # the ground's mean grey
            target = jax.random.uniform(kl, (), minval=self.level[0], maxval=self.level[1])
            tint = 1.0 + jax.random.uniform(kt, (3,), minval=-self.tint, maxval=self.tint)
            relit = jnp.clip(im * (target / jnp.maximum(mean, 1e-3)) * tint, 0.0, 1.0)
            apply = jax.random.bernoulli(kp, self.probability)
            return jnp.where(apply & ground, relit, im)

        return jax.vmap(one)(jax.random.split(key, images.shape[0]), images, foreground)
