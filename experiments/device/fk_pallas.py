"""GPU check of the single-pass Pallas kernels (jaxgrasp/kinematics/pallas_gpu.py): time and
max deviation of jg.fk / jg.jacobian against the XLA kernels at batch 1e7, for one
(BLOCK, NUM_WARPS[, Q_LOAD]) setting given on the command line (BLOCK "auto": per tile width).

    PYTHONPATH=. python3 experiments/device/fk_pallas.py 128 4
    PYTHONPATH=. python3 experiments/device/fk_pallas.py auto 4 tile
"""

import importlib
import sys
import time

import jax
import jax.numpy as jnp

import jaxgrasp as jg
from jaxgrasp.bench.kinematics import median_seconds_jax as median_s
from jaxgrasp.kinematics import pallas_gpu

fkm = importlib.import_module("jaxgrasp.kinematics.fk")


def main(block: int | None, warps: int, q_load: str = "scalar", B: int = 10**7):
    pallas_gpu.BLOCK, pallas_gpu.NUM_WARPS, pallas_gpu.Q_LOAD = block, warps, q_load
    chain = jg.robots.load("edo")
    q = chain.lower + jax.random.uniform(jax.random.key(0), (B, 6)) * (chain.upper - chain.lower)
    xla_fk = jax.jit(lambda q: fkm._xla_rows(fkm._pose_entries)(chain, q).reshape(B, 4, 4))
    xla_jac = jax.jit(lambda q: fkm._xla_rows(fkm._jacobian_entries)(chain, q).reshape(B, 6, 6))
    t0 = time.perf_counter()
    T = jax.block_until_ready(jg.fk(chain, q))
    t_compile = time.perf_counter() - t0
    err_fk = float(jnp.max(jnp.abs(T - xla_fk(q))))
    J = jg.jacobian(chain, q)
    err_jac = float(jnp.max(jnp.abs(J - xla_jac(q))))
    print(
        f"BLOCK={block or 'auto'} warps={warps} q_load={q_load}: first fk call {t_compile:.1f} s, "
        f"max |pallas - xla| fk {err_fk:.1e}, jacobian {err_jac:.1e}"
    )
    for name, f in (
        ("fk pallas", lambda q: jg.fk(chain, q)),
        ("fk xla", xla_fk),
        ("jac pallas", lambda q: jg.jacobian(chain, q)),
        ("jac xla", xla_jac),
    ):
        t = median_s(f, q)
        print(f"  {name:12s} {t * 1e3:7.3f} ms  {B / t:.3g}/s", flush=True)
    g = jax.jit(jax.grad(lambda q: jnp.sum(jg.fk(chain, q)[:, :3, 3])))(q[:1000])
    print("  grad finite:", bool(jnp.all(jnp.isfinite(g))))


if __name__ == "__main__":
    main(
        None if sys.argv[1] == "auto" else int(sys.argv[1]),
        int(sys.argv[2]),
        sys.argv[3] if len(sys.argv) > 3 else "scalar",
    )
