"""Timings behind two choices of the detector training code (CPU or GPU, whatever JAX uses):

1. the depthwise 3 x 3 convolution written out as nine shifted products
   (``backbone.depthwise_conv3x3``) against XLA's grouped convolution, forward and gradient,
   on a (16, 40, 40, 64) batch;
2. one SSD training step at 160 px (batch 16) dispatched alone against the same steps inside a
   ``lax.scan`` (what ``detector_train`` does and does not do).

Run: ``python experiments/detector_step_timing.py`` (prints milliseconds, medians of 5).
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning import backbone, detector_train, ssd


def median_ms(f, *args, n=5):
    jax.block_until_ready(f(*args))
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        ts.append(time.perf_counter() - t)
    return 1e3 * float(np.median(ts))


def grouped(x, k):
    C = x.shape[-1]
    return jax.lax.conv_general_dilated(x, k.reshape(3, 3, 1, C), (1, 1), "SAME",
                                        dimension_numbers=("NHWC", "HWIO", "NHWC"),
                                        feature_group_count=C)  # fmt: skip


def main():
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.random((16, 40, 40, 64), np.float32))
    k = jnp.asarray(rng.normal(size=(3, 3, 64)), jnp.float32)
    for name, f in (("grouped", grouped), ("written out", backbone.depthwise_conv3x3)):
        fwd = jax.jit(f)
        grad = jax.jit(jax.grad(lambda x, k, f=f: jnp.sum(f(x, k) ** 2), (0, 1)))
        print(f"depthwise {name}: forward {median_ms(fwd, x, k):.1f} ms, "
              f"gradient {median_ms(grad, x, k):.1f} ms")  # fmt: skip

    side, N, B = 160, 64, 16
    data = detector_train.Dataset(
        jnp.asarray(rng.random((N, side, side, 3), np.float32)),
        jnp.tile(jnp.asarray([[0.1, 0.1, 0.3, 0.3]], jnp.float32), (N, 4, 1)),
        jnp.zeros((N, 4), jnp.int32), jnp.ones((N, 4), bool))  # fmt: skip
    trainer = detector_train.DetectorTrainer(ssd.SSDSpec(ssd.SSD(10), side),
                                             detector_train.DetectorSettings())  # fmt: skip
    state = trainer.init_state(0)
    ids = jnp.arange(N).reshape(N // B, B)
    keys = jax.random.split(jax.random.key(0), N // B)
    step = jax.jit(trainer._step_impl)

    def alone(v, o):
        for i in range(N // B):
            v, o, _ = step(v, o, data, ids[i], keys[i])
        return v

    @jax.jit
    def scanned(v, o):
        def body(c, xs):
            v, o, loss = trainer._step_impl(*c, data, *xs)
            return (v, o), loss

        return jax.lax.scan(body, (v, o), (ids, keys))[0][0]

    v, o = state["variables"], state["opt_state"]
    print(f"SSD step at {side} px, batch {B}: alone {median_ms(alone, v, o) / (N // B):.0f} ms, "
          f"in a lax.scan {median_ms(scanned, v, o) / (N // B):.0f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
