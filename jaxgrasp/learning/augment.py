"""Augmentation of training batches, in the jitted step (dm-pix): photometric jitter of detector
batches, and paper C's augmentation of image-mask pairs for salient-object segmentation.

Paper A trains with "colour jitter augmentation in HSV space"; here, per image: brightness,
contrast, saturation and hue jitter (dm-pix's random_* ops), and with a small probability the
image inverted (RandAugment's Invert), which teaches a detector that an object may be darker
than its background as well as brighter. Boxes do not change.

``GroundRelight`` uses the renders' instance masks: it rescales the ground (every pixel outside
the objects) to a random grey level and tint while the objects keep theirs. Shadows stay
shadows (the ground is scaled, not replaced), so a detector trained on dark tables also sees
dark objects and their shadows on bright ones; inverting the whole image cannot give that (it
turns shadows bright).

``MaskAugment`` is paper C's Table 2 (flips, scale, rotation, RGB shift, blur, brightness,
contrast, saturation), each with its probability; the geometric ones move the image and its mask
as one array, so the two stay aligned. dm-pix rather than albumentations: albumentations needs
the opencv-python-headless wheel, which installs a second ``cv2`` over the contrib build that
the trackers need, and dm-pix runs inside the jitted training step.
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


@dataclasses.dataclass(frozen=True)
class MaskAugment:
    """Paper C's augmentation (Table 2) of images and their masks. Probabilities per image;
    ``scale`` (lo, hi) zooms in about the centre, ``rotate_deg`` is the largest rotation,
    ``rgb_shift`` the largest shift of each channel (images in [0, 1]: 25 / 255 is paper C's
    25 levels), ``blur_sigma_px`` (lo, hi) a Gaussian blur's sigma, ``brightness`` the largest
    additive change, ``contrast`` and ``saturation`` the largest factor change (1 +- x)."""

    flip_horizontal: float = 0.5
    flip_vertical: float = 0.2
    scale: tuple = (1.0, 1.2)
    scale_probability: float = 0.5
    rotate_deg: float = 30.0
    rotate_probability: float = 0.5
    rgb_shift: float = 25.0 / 255.0
    rgb_shift_probability: float = 0.5
    blur_sigma_px: tuple = (0.3, 1.0)
    blur_probability: float = 0.5
    brightness: float = 0.2
    brightness_probability: float = 0.5
    contrast: float = 0.3
    contrast_probability: float = 0.5
    saturation: float = 0.2
    saturation_probability: float = 0.5

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if (f.name.endswith("probability") or f.name.startswith("flip")) and not (
                0.0 <= v <= 1.0
            ):
                raise ValueError(f"{f.name} must be in [0, 1], got {v}")
        for name in ("scale", "blur_sigma_px"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"{name} must be (lo, hi) with 0 < lo <= hi, got {(lo, hi)}")
        for name in ("rotate_deg", "rgb_shift", "brightness", "contrast", "saturation"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    def __call__(self, key: jax.Array, images: jax.Array, masks: jax.Array):
        """images (B, H, W, 3) in [0, 1], masks (B, H, W) in {0, 1} -> (images, masks) of the
        same shapes and dtypes (masks re-thresholded at 0.5)."""

        def one(k, im, mk):
            ks = jax.random.split(k, 16)
            on = lambda i, p: jax.random.bernoulli(ks[i], p)  # noqa: E731
            u = lambda i, lo, hi: jax.random.uniform(ks[i], (), minval=lo, maxval=hi)  # noqa: E731
            x = jnp.concatenate([im, mk[..., None].astype(im.dtype)], -1)  # moved as one
            x = jnp.where(on(0, self.flip_horizontal), x[:, ::-1], x)
            x = jnp.where(on(1, self.flip_vertical), x[::-1], x)
            zoom = jnp.where(on(2, self.scale_probability), u(3, *self.scale), 1.0)
            angle = jnp.where(
                on(4, self.rotate_probability),
                jnp.deg2rad(u(5, -self.rotate_deg, self.rotate_deg)),
                0.0,
            )
            c, s = jnp.cos(angle) / zoom, jnp.sin(angle) / zoom
            # output pixel -> input pixel: rotate and shrink about the centre (pull resampling)
            A = jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            centre = jnp.array([(x.shape[0] - 1) / 2, (x.shape[1] - 1) / 2, 0.0])
            x = pix.affine_transform(x, A, offset=centre - A @ centre, order=1, mode="nearest")
            im, mk = x[..., :3], x[..., 3]
            shift = jax.random.uniform(ks[6], (3,), minval=-self.rgb_shift, maxval=self.rgb_shift)
            im = jnp.where(on(7, self.rgb_shift_probability), im + shift, im)
            blurred = pix.gaussian_blur(im, u(8, *self.blur_sigma_px), kernel_size=5)
            im = jnp.where(on(9, self.blur_probability), blurred, im)
            im = jnp.where(
                on(10, self.brightness_probability),
                im + u(11, -self.brightness, self.brightness),
                im,
            )
            im = jnp.clip(im, 0.0, 1.0)
            im = jnp.where(
                on(12, self.contrast_probability),
                pix.adjust_contrast(im, u(13, 1 - self.contrast, 1 + self.contrast)),
                im,
            )
            im = jnp.clip(im, 0.0, 1.0)
            sat = pix.adjust_saturation(im, u(15, 1 - self.saturation, 1 + self.saturation))
            im = jnp.where(on(14, self.saturation_probability), sat, im)
            return jnp.clip(im, 0.0, 1.0), (mk > 0.5).astype(masks.dtype)

        return jax.vmap(one)(jax.random.split(key, images.shape[0]), images, masks)
