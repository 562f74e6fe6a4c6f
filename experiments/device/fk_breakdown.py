"""Where the time of jg.fk / jg.jacobian goes at batch 1e7 (GPU): the compute kernel (scalar
outputs) and the assembly kernel (stacking into (B, 4, 4) / (B, 6, 6)) timed apart, next to an
ideal XLA kernel with the same bytes in and out (a concatenate of q: 24 B in, 64 / 144 B out).

    PYTHONPATH=. python3 experiments/device/fk_breakdown.py
"""

import importlib

import jax
import jax.numpy as jnp

import jaxgrasp as jg
from jaxgrasp.bench.kinematics import median_seconds_jax as median_s

fkm = importlib.import_module("jaxgrasp.kinematics.fk")


def main(B: int = 10**7):
    chain = jg.robots.load("edo")
    q = chain.lower + jax.random.uniform(jax.random.key(0), (B, 6)) * (chain.upper - chain.lower)
    fk_compute = jax.jit(lambda q: jax.vmap(lambda q1: fkm.walk(chain, q1).tcp.rows12())(q))
    jac_compute = jax.jit(lambda q: jax.vmap(lambda q1: fkm._jacobian_entries(chain, q1))(q))
    rows, entries = fk_compute(q), jac_compute(q)
    cases = [
        ("fk (library)", jg.fk, (chain, q)),
        ("fk compute: 12 scalar outputs", fk_compute, (q,)),
        ("fk assembly: stack 12 -> (B,4,4)", jax.jit(fkm._assemble_poses), (rows,)),
        (
            "fk assembly: stack axis 0 + transpose",
            jax.jit(lambda r: jnp.stack(r + (r[0],) * 4, 0).T),
            (rows,),
        ),
        (
            "ideal: 24 B in -> 64 B out",
            jax.jit(lambda q: jnp.concatenate([q, q, q[:, :4]], 1)),
            (q,),
        ),
        ("jacobian (library)", jg.jacobian, (chain, q)),
        ("jacobian compute: 36 scalar outputs", jac_compute, (q,)),
        ("jacobian assembly: stack 36", jax.jit(lambda e: jnp.stack(e, -1)), (entries,)),
        ("ideal: 24 B in -> 144 B out", jax.jit(lambda q: jnp.concatenate([q] * 6, 1)), (q,)),
    ]
    print(f"device: {jax.devices()[0].device_kind}, batch {B:.0e}")
    for name, f, args in cases:
        t = median_s(f, *args)
        print(f"{name:40s} {t * 1e3:7.3f} ms  {B / t:.3g}/s", flush=True)


if __name__ == "__main__":
    main()
