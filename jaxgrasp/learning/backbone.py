"""Feature extractors of the learned detectors (flax.linen), trained from scratch.

* ``MobileNetFeatures``: MobileNet-style depthwise-separable blocks (paper D's SSD backbone).
* ``SqueezeNetFeatures``: SqueezeNet fire modules (squeeze 1 x 1, expand 1 x 1 and 3 x 3,
  concatenated; paper A's YOLOv3 features), with batch norm so that it trains from scratch:
  two fires per stage, a light form for the 2-core CPU.
* ``SqueezeNet11Features``: SqueezeNet 1.1's own layout (eight fires, four of them at stride
  16), at any width.

Both return the feature maps at strides 8, 16 and 32 of the input (the first ``stages`` of
them), (B, H/s, W/s, C) each (sides rounded up), for the heads to read.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp

STRIDES = (8, 16, 32)  # strides of the maps a backbone returns


def depthwise_conv3x3(x: jnp.ndarray, kernel: jnp.ndarray, stride: int = 1) -> jnp.ndarray:
    """3 x 3 depthwise convolution, 'SAME' padding, as the sum of nine shifted products.

    x (B, H, W, C), kernel (3, 3, C) -> (B, ceil(H / stride), ceil(W / stride), C). Written out
    because XLA:CPU's grouped convolution (``feature_group_count = C``) is far slower: forward
    65 ms against 1.3 ms, gradient 152 ms against 41 ms on a (16, 40, 40, 64) batch, 2 cores
    (experiments/detector_step_timing.py); the result is the same (tests/test_backbone.py checks
    it against ``lax.conv_general_dilated``).
    """
    H, W = x.shape[1:3]
    Ho, Wo = -(-H // stride), -(-W // stride)
    # 'SAME' puts the extra pad row / column of an even side at the end, as lax does
    pad_h = max((Ho - 1) * stride + 3 - H, 0)
    pad_w = max((Wo - 1) * stride + 3 - W, 0)
    xp = jnp.pad(x, ((0, 0), (pad_h // 2, pad_h - pad_h // 2), (pad_w // 2, pad_w - pad_w // 2),
                     (0, 0)))  # fmt: skip
    out = 0.0
    for i in range(3):
        for j in range(3):
            rows = slice(i, i + stride * (Ho - 1) + 1, stride)
            cols = slice(j, j + stride * (Wo - 1) + 1, stride)
            out = out + xp[:, rows, cols] * kernel[i, j]
    return out


class DepthwiseConv3x3(nn.Module):
    """``depthwise_conv3x3`` with a learned (3, 3, C) kernel (no bias: batch norm follows)."""

    stride: int = 1

    @nn.compact
    def __call__(self, x):
        init = nn.initializers.variance_scaling(1.0, "fan_in", "truncated_normal", in_axis=(0, 1),
                                                out_axis=2)  # fmt: skip
        kernel = self.param("kernel", init, (3, 3, x.shape[-1]))
        return depthwise_conv3x3(x, kernel, self.stride)


class SeparableConv(nn.Module):
    """Depthwise 3 x 3 convolution, batch norm, ReLU6, then pointwise 1 x 1 to ``features``."""

    features: int
    stride: int = 1

    @nn.compact
    def __call__(self, x, train: bool):
        x = DepthwiseConv3x3(self.stride)(x)
        x = nn.relu6(nn.BatchNorm(use_running_average=not train)(x))
        x = nn.Conv(self.features, (1, 1), use_bias=False)(x)
        return nn.relu6(nn.BatchNorm(use_running_average=not train)(x))


def _stem(images, width: int, activation, train: bool):
    # a stride-2 3 x 3 convolution, batch norm, activation: both backbones begin so (/2)
    x = nn.Conv(width, (3, 3), strides=2, use_bias=False)(images)
    return activation(nn.BatchNorm(use_running_average=not train)(x))


class MobileNetFeatures(nn.Module):
    """A stride-2 convolution, then depthwise-separable blocks; ``width`` channels at the first
    layer, 4x, 8x and 8x at strides 8, 16 and 32."""

    width: int = 16
    stages: int = 3

    @nn.compact
    def __call__(self, images, train: bool = False) -> list:
        w = self.width
        x = _stem(images, w, nn.relu6, train)  # /2
        x = SeparableConv(2 * w, 2)(x, train)  # /4
        x = SeparableConv(2 * w)(x, train)
        maps = []
        for features in (4 * w, 8 * w, 8 * w)[: self.stages]:  # /8, /16, /32
            x = SeparableConv(features, 2)(x, train)
            x = SeparableConv(features)(x, train)
            maps.append(x)
        return maps


class Fire(nn.Module):
    """SqueezeNet's fire module: squeeze to ``squeeze`` channels (1 x 1), expand by 1 x 1 and
    3 x 3 convolutions of ``expand`` channels each, concatenated; ReLU (as SqueezeNet)."""

    squeeze: int
    expand: int

    @nn.compact
    def __call__(self, x, train: bool):
        def conv_bn(x, features, size):
            x = nn.Conv(features, (size, size), use_bias=False)(x)
            return nn.relu(nn.BatchNorm(use_running_average=not train)(x))

        s = conv_bn(x, self.squeeze, 1)
        return jnp.concatenate([conv_bn(s, self.expand, 1), conv_bn(s, self.expand, 3)], -1)


def _max_pool(x):
    # 3 x 3 stride-2 pooling as SqueezeNet, 'SAME' so that the sides are ceil(side / 2)
    return nn.max_pool(x, (3, 3), strides=(2, 2), padding="SAME")


class SqueezeNetFeatures(nn.Module):
    """A stride-2 3 x 3 convolution, then fire modules between max pools (SqueezeNet 1.1's
    order: two fires per stage); ``width`` is the first layer's channels, the fires' squeeze
    width grows from width / 2 to 2 x width."""

    width: int = 16
    stages: int = 3

    @nn.compact
    def __call__(self, images, train: bool = False) -> list:
        w = self.width
        x = _max_pool(_stem(images, w, nn.relu, train))  # /2, /4
        x = Fire(w // 2, w)(x, train)
        x = Fire(w // 2, w)(x, train)
        maps = []
        for squeeze in (w, w + w // 2, 2 * w)[: self.stages]:  # /8, /16, /32
            x = _max_pool(x)
            x = Fire(squeeze, 4 * squeeze)(x, train)
            x = Fire(squeeze, 4 * squeeze)(x, train)
            maps.append(x)
        return maps


class SqueezeNet11Features(nn.Module):
    """SqueezeNet 1.1's layout (Iandola et al. 2016; paper A's feature extractor): a stride-2
    3 x 3 convolution of 4 ``width`` channels, then fires 2-3 (squeeze ``width``, expand 4x),
    4-5 (2x), 6-9 (3x, 3x, 4x, 4x) between max pools; ``width`` 16 is SqueezeNet 1.1 itself.
    Maps at strides 8 (after fire 5) and 16 (after fire 9), and 32 (two more fires of 4x)."""

    width: int = 16
    stages: int = 3

    @nn.compact
    def __call__(self, images, train: bool = False) -> list:
        w = self.width
        x = _max_pool(_stem(images, 4 * w, nn.relu, train))  # /2, /4
        x = Fire(w, 4 * w)(Fire(w, 4 * w)(x, train), train)
        stages = ((2 * w, 2 * w), (3 * w, 3 * w, 4 * w, 4 * w), (4 * w, 4 * w))
        maps = []
        for squeezes in stages[: self.stages]:  # /8, /16, /32
            x = _max_pool(x)
            for sq in squeezes:
                x = Fire(sq, 4 * sq)(x, train)
            maps.append(x)
        return maps


BACKBONES = {"mobilenet": MobileNetFeatures, "squeezenet": SqueezeNetFeatures,
             "squeezenet1.1": SqueezeNet11Features}  # fmt: skip
