"""Timings behind two choices of the detector training code (CPU or GPU, whatever JAX uses):

1. the depthwise 3 x 3 convolution written out as nine shifted products
   (``backbone.depthwise_conv3x3``) against XLA's grouped convolution, forward and gradient,
   on a (16, 40, 40, 64) batch;
2. one SSD training step at 160 px (batch 16) dispatched alone against the same steps inside a
   ``lax.scan`` (what ``detector_train`` does and does not do);
3. training throughput of paper A's YOLO (ten classes, heads at strides 16 and 8, 227 px,
   batch 16) on each SqueezeNet backbone, images per second of ``DetectorTrainer.fit``.

Run: ``python experiments/detector_step_timing.py`` (prints milliseconds, medians of 5, and
images per second).
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.learning import backbone, detector_train, ssd, yolo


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

    for name, width in (("squeezenet", 16), ("squeezenet1.1", 8), ("squeezenet1.1", 16)):
        print(f"YOLO on {name} width {width}, 227 px: {yolo_images_per_s(name, width):.1f} "
              f"training images/s")  # fmt: skip


def yolo_images_per_s(name: str, width: int, n: int = 64, epochs: int = 6) -> float:
    rng = np.random.default_rng(0)
    model = yolo.YOLO(10, 3, (16, 8), name, width)
    anchors = np.tile(np.array([[0.2, 0.2], [0.1, 0.3], [0.3, 0.1]], np.float32), (2, 1, 1))
    spec = yolo.YOLOSpec(model, 227, anchors, match_ratio=4.0)
    centre, wh = rng.uniform(0.2, 0.8, (n, 4, 2)), rng.uniform(0.05, 0.3, (n, 4, 2))
    data = detector_train.Dataset(
        rng.uniform(0, 1, (n, 227, 227, 3)).astype(np.float32),
        np.concatenate([centre - wh / 2, centre + wh / 2], -1).astype(np.float32),
        rng.integers(0, 10, (n, 4)).astype(np.int32), np.ones((n, 4), bool))  # fmt: skip
    trainer = detector_train.DetectorTrainer(spec, detector_train.DetectorSettings(epochs=epochs))
    trainer.fit(0, data, progress=False)  # compiles
    t = time.perf_counter()
    trainer.fit(0, data, progress=False)
    return epochs * n / (time.perf_counter() - t)


if __name__ == "__main__":
    main()
