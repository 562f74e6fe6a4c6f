"""U^2-Net (small): output shapes, the parameter count of the published U2NETP, the loss by
hand, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import u2net


def _conv(cin, cout, k=3):
    return k * k * cin * cout + cout  # kernel and bias


def _rebn(cin, cout):
    return _conv(cin, cout) + 2 * cout  # + batch norm scale and offset


def _rsu(height, cin, mid, out):
    n = _rebn(cin, out) + _rebn(out, mid) + (height - 2) * _rebn(mid, mid)  # encoder
    n += _rebn(mid, mid)  # the dilated bottom
    n += (height - 2) * _rebn(2 * mid, mid) + _rebn(2 * mid, out)  # decoder
    return n


def _rsuf(cin, mid, out):
    return _rebn(cin, out) + _rebn(out, mid) + 3 * _rebn(mid, mid) + 2 * _rebn(2 * mid, mid) + \
        _rebn(2 * mid, out)  # fmt: skip


def test_shapes_and_the_published_parameter_count():
    model = u2net.U2Net()
    x = jnp.zeros((2, 64, 96, 3))
    shapes = jax.eval_shape(model.init, jax.random.key(0), x)
    fused, sides = jax.eval_shape(model.apply, shapes, x)
    assert fused.shape == (2, 64, 96) and sides.shape == (6, 2, 64, 96)
    n = sum(int(np.prod(a.shape)) for a in jax.tree.leaves(shapes["params"]))
    # the architecture counted layer by layer (Qin et al.'s U2NETP: in 3 / 64 / 128, mid 16, out 64)
    want = (_rsu(7, 3, 16, 64) + _rsu(6, 64, 16, 64) + _rsu(5, 64, 16, 64) + _rsu(4, 64, 16, 64)
            + 2 * _rsuf(64, 16, 64) + _rsuf(128, 16, 64) + _rsu(4, 128, 16, 64)
            + _rsu(5, 128, 16, 64) + _rsu(6, 128, 16, 64) + _rsu(7, 128, 16, 64)
            + 6 * _conv(64, 1) + _conv(6, 1, 1))  # fmt: skip
    assert n == want
    assert 1.10e6 < n < 1.16e6  # the published "1.13 M" of U2NETP


def test_the_loss_is_the_sum_of_seven_cross_entropies():
    rng = np.random.default_rng(0)
    fused = jnp.asarray(rng.normal(size=(2, 4, 4)))
    sides = jnp.asarray(rng.normal(size=(6, 2, 4, 4)))
    masks = jnp.asarray(rng.random((2, 4, 4)) < 0.5)
    p = lambda z: 1 / (1 + np.exp(-np.asarray(z)))  # noqa: E731
    m = np.asarray(masks, float)
    bce = lambda z: float(np.mean(-(m * np.log(p(z)) + (1 - m) * np.log(1 - p(z)))))  # noqa: E731
    want = bce(fused) + sum(bce(s) for s in sides)
    assert float(u2net.deep_supervision_loss(fused, sides, masks)) == pytest.approx(want, rel=1e-5)


def test_bad_input_is_refused():
    model = u2net.U2Net()
    with pytest.raises(ValueError, match="multiples of 32"):
        jax.eval_shape(model.init, jax.random.key(0), jnp.zeros((1, 60, 64, 3)))
    with pytest.raises(ValueError, match="B, H, W, 3"):
        jax.eval_shape(model.init, jax.random.key(0), jnp.zeros((1, 64, 64)))
