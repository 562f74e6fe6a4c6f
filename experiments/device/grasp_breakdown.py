"""Where the time of jg.grasp.antipodal_grasps goes at the benchmark's size (1024 contours x
512 points, every pair): the per-point stages (resampling, smoothing, tangents, surface
uniformity), the all-pairs pass with its top-k, and a top-k alone on an array of the same
shape, next to the library call (argument checks included) and the jitted kernel alone.

    PYTHONPATH=. python3 experiments/device/grasp_breakdown.py [n_contours] [n_points]
"""

import functools
import importlib
import sys

import jax
import jax.numpy as jnp

import jaxgrasp as jg
from jaxgrasp.bench.grasp import _contours
from jaxgrasp.bench.kinematics import median_seconds_jax as median_s

A = importlib.import_module("jaxgrasp.grasp.antipodal")


def main(n_contours: int = 1024, n_points: int = 512):
    kw = dict(mu=0.5, gripper_width=0.09, pad_length=0.02, top_k=10, n_samples=n_points)
    c = jnp.asarray(_contours(n_contours, n_points))
    m = jnp.ones(c.shape[:-1], bool)
    K = n_points

    @jax.jit
    def per_point(c, m):
        def one(ci, mi):
            p_raw, _ = A.resample_closed(ci, mi, K)
            p = A._smooth_closed(p_raw, 1.5)
            area, centroid, ecc = A.polygon_moments(p)
            tang = jnp.roll(p, -1, axis=0) - jnp.roll(p, 1, axis=0)
            tang = tang / jnp.maximum(A._norm(tang), 1e-12)[:, None]
            return p, tang, centroid, A.surface_uniformity(p, tang, 0.02, 0.0004)

        return jax.vmap(one)(c, m)

    @functools.partial(jax.jit, static_argnames="k")
    def topk_flat(x, k=10):
        return jax.lax.top_k(x.reshape(x.shape[0], -1), k)

    @functools.partial(jax.jit, static_argnames="k")
    def topk_two_stage(x, k=10):
        v, j = jax.lax.top_k(x, k)  # (B, K, k) per row
        best, f = jax.lax.top_k(v.reshape(x.shape[0], -1), k)
        i = f // k
        return best, i * K + jnp.take_along_axis(j.reshape(x.shape[0], -1), f, 1)

    scores = jax.random.uniform(jax.random.key(0), (n_contours, K, K))
    scalars = jnp.asarray((1.0, 0.5, 0.09, 0.02, 0.0, 0.0004, 0.8, 0.4, 0.5, 1.5, 0.05), c.dtype)
    kernel = functools.partial(A._kernel, n_samples=K, top_k=10)
    cases = [
        ("antipodal_grasps (library call)", lambda c: jg.grasp.antipodal_grasps(c, **kw), (c,)),
        (
            "_kernel (jit, no argument checks)",
            lambda c: kernel(c, m, scalars, A.DEFAULT_WEIGHTS),
            (c,),
        ),
        ("per-point stages (no pairs)", per_point, (c, m)),
        ("top_k alone, flat (B, K*K)", topk_flat, (scores,)),
        ("top_k alone, per row then global", topk_two_stage, (scores,)),
    ]
    pairs = n_contours * K * K
    print(f"device: {jax.devices()[0].device_kind}, {n_contours} contours x {K} points")
    for name, f, args in cases:
        t = median_s(f, *args)
        print(f"{name:40s} {t * 1e3:8.3f} ms  {pairs / t:.3g} pairs/s", flush=True)


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
