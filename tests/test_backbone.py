"""Backbones: the written-out depthwise convolution against XLA's grouped convolution, and the
strides of the feature maps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import backbone


def _grouped(x, k, stride):
    C = x.shape[-1]
    return jax.lax.conv_general_dilated(x, k.reshape(3, 3, 1, C), (stride, stride), "SAME",
                                        dimension_numbers=("NHWC", "HWIO", "NHWC"),
                                        feature_group_count=C)  # fmt: skip


@pytest.mark.parametrize("shape, stride", [((1, 7, 9, 3), 1), ((2, 8, 8, 4), 2), ((1, 9, 6, 2), 2)])
def test_depthwise_conv_equals_the_grouped_convolution(shape, stride):
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.normal(size=shape), jnp.float32)
    k = jnp.asarray(rng.normal(size=(3, 3, shape[-1])), jnp.float32)
    np.testing.assert_allclose(backbone.depthwise_conv3x3(x, k, stride), _grouped(x, k, stride),
                               atol=1e-5)  # fmt: skip
    # and its gradients, of a loss that weighs every output differently
    w = jnp.asarray(rng.normal(size=_grouped(x, k, stride).shape), jnp.float32)
    ours = jax.grad(lambda x, k: jnp.sum(w * backbone.depthwise_conv3x3(x, k, stride)), (0, 1))
    xla = jax.grad(lambda x, k: jnp.sum(w * _grouped(x, k, stride)), (0, 1))
    for a, b in zip(ours(x, k), xla(x, k), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-4)


@pytest.mark.parametrize("name", sorted(backbone.BACKBONES))
def test_feature_maps_come_at_strides_8_16_32(name):
    net = backbone.BACKBONES[name](width=8)
    x = jnp.zeros((1, 40, 40, 3))
    # shapes only: traced, not compiled (flax's eager init alone takes seconds per model)
    maps = jax.eval_shape(lambda: net.apply(net.init(jax.random.key(0), x), x))
    assert [m.shape[1:3] for m in maps] == [(5, 5), (3, 3), (2, 2)]
    two = backbone.BACKBONES[name](width=8, stages=2)
    assert len(jax.eval_shape(lambda: two.apply(two.init(jax.random.key(0), x), x))) == 2


def test_squeezenet_1_1_has_its_published_layers():
    # SqueezeNet 1.1 (torchvision's squeezenet1_1: 1,235,496 parameters) less its classifier
    # (conv10, 512 x 1000 + 1000) and the 2,944 biases of conv1 and fires 2-9: 719,552 kernel
    # weights; here the biases are batch norms, so the kernels are what compare
    net = backbone.SqueezeNet11Features(width=16, stages=2)
    x = jnp.zeros((1, 227, 227, 3))
    variables = jax.eval_shape(lambda: net.init(jax.random.key(0), x))
    kernels = [v for path, v in jax.tree_util.tree_leaves_with_path(variables["params"])
               if path[-1].key == "kernel"]  # fmt: skip
    assert sum(k.size for k in kernels) == 1_235_496 - 513_000 - 2_944
    maps = jax.eval_shape(lambda: net.apply(net.init(jax.random.key(0), x), x))
    assert [m.shape[1:] for m in maps] == [(29, 29, 256), (15, 15, 512)]
