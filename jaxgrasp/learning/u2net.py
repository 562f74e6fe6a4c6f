"""Salient-object segmentation in the U^2-Net form (paper C's segmenter; Qin et al. 2020), in
flax.linen, trained from scratch on renders (no pretrained weights are reachable offline).

``U2Net`` is the small variant (U2NETP): six encoder stages of residual U-blocks (RSU-7, -6, -5,
-4 and two dilated RSU-4F), five decoder stages, a 3 x 3 side output per stage upsampled to the
input and a 1 x 1 fusion of the six; with ``mid=16, out=64`` it has the published ~1.1 M
parameters. ``deep_supervision_loss`` is its training loss: binary cross entropy of the fused map
and of every side map against the mask, summed.

Shapes: images (B, H, W, 3) float in [0, 1], H and W multiples of 32; logits (B, H, W) for the
fused map and (6, B, H, W) for the side maps.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from jaxtyping import Array, Float


class ConvBNReLU(nn.Module):
    """3 x 3 convolution (dilation ``dilation``), batch norm, ReLU (U^2-Net's REBNCONV)."""

    features: int
    dilation: int = 1

    @nn.compact
    def __call__(self, x, train: bool):
        x = nn.Conv(self.features, (3, 3), padding=self.dilation,
                    kernel_dilation=self.dilation)(x)  # fmt: skip
        x = nn.BatchNorm(use_running_average=not train, momentum=0.9)(x)
        return nn.relu(x)


def _pool(x):
    return nn.max_pool(x, (2, 2), strides=(2, 2), padding="SAME")


def _upsample_like(x, like):
    return jax.image.resize(x, (x.shape[0], *like.shape[1:3], x.shape[-1]), "bilinear")


class RSU(nn.Module):
    """Residual U-block RSU-L: an input convolution, then a small U-Net of ``height`` levels
    (max pooling down, bilinear up, skip concatenations; the deepest level dilated by 2), whose
    output is added to the input convolution's."""

    height: int
    mid: int
    out: int

    @nn.compact
    def __call__(self, x, train: bool):
        hx_in = ConvBNReLU(self.out)(x, train)
        skips, h = [], hx_in
        for level in range(self.height - 1):
            h = ConvBNReLU(self.mid)(h, train)
            skips.append(h)
            if level < self.height - 2:
                h = _pool(h)
        h = ConvBNReLU(self.mid, dilation=2)(h, train)
        for level in reversed(range(self.height - 1)):
            h = jnp.concatenate([h, skips[level]], -1)
            h = ConvBNReLU(self.out if level == 0 else self.mid)(h, train)
            if level > 0:
                h = _upsample_like(h, skips[level - 1])
        return h + hx_in


class RSUF(nn.Module):
    """RSU-4F: RSU-4 with dilations 1, 2, 4, 8 in place of pooling (the deepest stages, where the
    maps are already small)."""

    mid: int
    out: int

    @nn.compact
    def __call__(self, x, train: bool):
        hx_in = ConvBNReLU(self.out)(x, train)
        h1 = ConvBNReLU(self.mid, 1)(hx_in, train)
        h2 = ConvBNReLU(self.mid, 2)(h1, train)
        h3 = ConvBNReLU(self.mid, 4)(h2, train)
        h4 = ConvBNReLU(self.mid, 8)(h3, train)
        h3d = ConvBNReLU(self.mid, 4)(jnp.concatenate([h4, h3], -1), train)
        h2d = ConvBNReLU(self.mid, 2)(jnp.concatenate([h3d, h2], -1), train)
        h1d = ConvBNReLU(self.out, 1)(jnp.concatenate([h2d, h1], -1), train)
        return h1d + hx_in


class U2Net(nn.Module):
    """U^2-Net, small form (U2NETP). Returns (fused logits (B, H, W), side logits (6, B, H, W))."""

    mid: int = 16
    out: int = 64

    @nn.compact
    def __call__(self, images: Float[Array, "B H W 3"], train: bool = False):
        if images.ndim != 4 or images.shape[-1] != 3:
            raise ValueError(f"images must be (B, H, W, 3), got {images.shape}")
        if images.shape[1] % 32 or images.shape[2] % 32:
            raise ValueError(f"image sides must be multiples of 32, got {images.shape[1:3]}")
        m, o = self.mid, self.out
        e1 = RSU(7, m, o)(images, train)
        e2 = RSU(6, m, o)(_pool(e1), train)
        e3 = RSU(5, m, o)(_pool(e2), train)
        e4 = RSU(4, m, o)(_pool(e3), train)
        e5 = RSUF(m, o)(_pool(e4), train)
        e6 = RSUF(m, o)(_pool(e5), train)
        d5 = RSUF(m, o)(jnp.concatenate([_upsample_like(e6, e5), e5], -1), train)
        d4 = RSU(4, m, o)(jnp.concatenate([_upsample_like(d5, e4), e4], -1), train)
        d3 = RSU(5, m, o)(jnp.concatenate([_upsample_like(d4, e3), e3], -1), train)
        d2 = RSU(6, m, o)(jnp.concatenate([_upsample_like(d3, e2), e2], -1), train)
        d1 = RSU(7, m, o)(jnp.concatenate([_upsample_like(d2, e1), e1], -1), train)
        sides = [nn.Conv(1, (3, 3))(d) for d in (d1, d2, d3, d4, d5, e6)]
        sides = [_upsample_like(s, images) for s in sides]
        fused = nn.Conv(1, (1, 1))(jnp.concatenate(sides, -1))
        return fused[..., 0], jnp.stack([s[..., 0] for s in sides])


def deep_supervision_loss(fused: Array, sides: Array, masks: Array) -> Array:
    """U^2-Net's loss: mean binary cross entropy of the fused map plus that of each of the six
    side maps, against ``masks`` (B, H, W) in {0, 1}."""
    target = masks.astype(fused.dtype)
    bce = lambda logits: optax.sigmoid_binary_cross_entropy(logits, target).mean()  # noqa: E731
    return bce(fused) + jnp.sum(jax.vmap(bce)(sides))
