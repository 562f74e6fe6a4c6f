"""``jaxgrasp bench scaling``: throughput of FK, IK, MJX grasp trials and IK-MLP training
against the number of devices, with the ideal line (N x one device's throughput).

Strong scaling: the same total batch split over N devices (``sharding.shard_batch``), the
trainer data-parallel over a mesh of N (``Trainer(..., mesh=)``). JAX fixes its device count
when it starts, so each N runs in its own process (``python -m jaxgrasp.bench.scaling N``):
on the CPU with N simulated devices (``--xla_force_host_platform_device_count=N``), on a GPU
machine on its first N GPUs (``CUDA_VISIBLE_DEVICES``). Simulated CPU devices share the host's
cores, so on the CPU the table measures the cost of the sharded path, not a speed-up: the ideal
line is reachable only with a core (or a GPU) per device.

The one-device process also times each workload without any sharding (the plain call): the
sharded path on one device must not be slower ("single-device regression" in the JSON).
Warm-up (compile) excluded, median of repeats, ``block_until_ready``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

# total batch per workload: (CPU, GPU)
SIZES = {"fk": (2**17, 2**22), "ik": (2**12, 2**18), "grasp_trials": (16, 4096),
         "ik_mlp_train": (1024, 8192)}  # fmt: skip
UNITS = {"fk": "poses/s", "ik": "solves/s", "grasp_trials": "trials/s",
         "ik_mlp_train": "samples/s"}  # fmt: skip


def _median_seconds(fn, repeats: int) -> float:
    # one warm-up (compile), then the median of ``repeats`` synchronised calls
    from jaxgrasp.bench.kinematics import median_seconds_jax

    return median_seconds_jax(fn, repeats=repeats, min_seconds=0.0)


def measure(repeats: int = 3, workloads: tuple[str, ...] = tuple(SIZES)) -> dict:
    """In this process, on all its devices: {workload: {"batch", "sharded_per_s",
    "plain_per_s" (one device only)}}."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxgrasp as jg
    from jaxgrasp import sharding

    n_dev = jax.device_count()
    gpu = jax.default_backend() != "cpu"
    mesh = sharding.batch_mesh()
    chain = jg.robots.load("fanuc_m10ia")
    out = {}

    def record(name, batch, sharded_fn, plain_fn):
        row = {"batch": batch, "sharded_per_s": batch / _median_seconds(sharded_fn, repeats)}
        if n_dev == 1:
            row["plain_per_s"] = batch / _median_seconds(plain_fn, repeats)
        out[name] = row

    if "fk" in workloads:
        B = SIZES["fk"][gpu]
        q = jax.random.uniform(jax.random.key(0), (B, 6), minval=-1.5, maxval=1.5)
        qs = sharding.shard_batch(q, mesh)
        record("fk", B, lambda: jg.fk(chain, qs), lambda: jg.fk(chain, q))
    if "ik" in workloads:
        B = SIZES["ik"][gpu]
        q = jax.random.uniform(jax.random.key(1), (B, 6), minval=-1.5, maxval=1.5)
        T = jg.fk(chain, q)
        Ts = sharding.shard_batch(T, mesh)
        key = jax.random.key(2)
        record("ik", B, lambda: jg.ik(chain, Ts, key=key).q, lambda: jg.ik(chain, T, key=key).q)
    if "grasp_trials" in workloads:
        from jaxgrasp.sim import grasp_trials as G

        B = SIZES["grasp_trials"][gpu]
        trials = G.GraspTrials(G.TrialObject("box", (0.06, 0.025, 0.03)))
        pose = jnp.zeros((B, 3)).at[:, 2].set(jnp.linspace(-0.5, 0.5, B))
        grasp = G.world_grasp(pose, jnp.zeros((B, 2)), jnp.full(B, np.pi / 2), jnp.full(B, 0.05))
        ps, gs = sharding.shard_batch((pose, grasp), mesh)
        record("grasp_trials", B, lambda: trials.run(ps, gs)["success"],
               lambda: trials.run(pose, grasp)["success"])  # fmt: skip
    if "ik_mlp_train" in workloads:
        from jaxgrasp.learning import ik_mlp, train

        B = SIZES["ik_mlp_train"][gpu]
        task = ik_mlp.make_task(jg.robots.load("edo"), fixed_joints={3: 0.0, 5: 0.0})
        model = ik_mlp.IKMLP(n_out=4, depth=5, width=81, residual=True, activation="sine")
        _, X, o = ik_mlp.dataset(task, jax.random.key(3), 8 * B)
        s = train.TrainSettings(epochs=10, batch_size=B)

        def epoch_fn(m):
            t = train.Trainer(model, task, s, 8 * B, mesh=m)
            st = t.init_state(0)
            p, os_, Xr, orr = (st["params"], st["opt_state"], X, o) if m is None else (
                sharding.replicate((st["params"], st["opt_state"], X, o), m))  # fmt: skip
            key = jax.random.key(4)
            return lambda: train.run_epoch(model, t.shape, m, task, p, os_, key, Xr, orr)[2]

        # samples per second over an epoch of 8 minibatches
        sharded, plain = epoch_fn(mesh), epoch_fn(None)
        row = {"batch": B, "sharded_per_s": 8 * B / _median_seconds(sharded, repeats)}
        if n_dev == 1:
            row["plain_per_s"] = 8 * B / _median_seconds(plain, repeats)
        out["ik_mlp_train"] = row
    return out


def run(
    devices: tuple[int, ...] = (1, 2, 4),
    repeats: int = 3,
    workloads: tuple[str, ...] = tuple(SIZES),
    progress: bool = True,
) -> dict:
    """One process per device count; returns the table as a JSON-able dict."""
    from tqdm.auto import tqdm

    from jaxgrasp.io import versions

    unknown = sorted(set(workloads) - set(SIZES))
    if unknown:
        raise ValueError(f"workloads must be among {list(SIZES)}, got {unknown}")
    if not devices or min(devices) < 1:
        raise ValueError(f"devices must be positive counts, got {devices}")
    # the GPUs are counted in a child process: this one must not start a JAX backend (it
    # would take GPU memory the measuring processes need)
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import jax; print(sum(d.platform == 'gpu' for d in jax.devices()))",
        ],
        capture_output=True,
        text=True,
    )
    n_gpus = int(probe.stdout.strip() or 0) if probe.returncode == 0 else 0
    per_n, failed = {}, {}
    for n in tqdm(devices, desc="scaling", disable=not progress):
        env = {**os.environ, "XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
        if n_gpus:
            if n > n_gpus:
                failed[n] = f"only {n_gpus} GPUs"
                continue
            env["CUDA_VISIBLE_DEVICES"] = ",".join(str(i) for i in range(n))
        else:
            flags = env.get("XLA_FLAGS", "")
            env["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()
            env["JAX_PLATFORMS"] = "cpu"
        env.setdefault("MUJOCO_GL", "egl")
        cmd = [sys.executable, "-m", "jaxgrasp.bench.scaling", str(n), str(repeats),
               ",".join(workloads)]  # fmt: skip
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        lines = [x for x in proc.stdout.splitlines() if x.startswith("{")]
        if proc.returncode != 0 or not lines:  # reported, the other counts go on
            failed[n] = (proc.stderr or proc.stdout).strip()[-2000:]
            continue
        per_n[n] = json.loads(lines[-1])
    rows = []
    for name in workloads:
        for n, res in sorted(per_n.items()):
            r = res["workloads"][name]
            one = per_n[1]["workloads"][name]["sharded_per_s"] if 1 in per_n else None
            rows.append({
                "workload": name,
                "devices": n,
                "batch": r["batch"],
                "per_s": r["sharded_per_s"],
                "ideal_per_s": None if one is None else n * one,
                "unit": UNITS[name],
            })  # fmt: skip
    regression = {}
    if 1 in per_n:
        for name in workloads:
            r = per_n[1]["workloads"][name]
            regression[name] = {
                "plain_per_s": r["plain_per_s"],
                "sharded_per_s": r["sharded_per_s"],
                "ratio": r["sharded_per_s"] / r["plain_per_s"],
            }
    device = next(iter(per_n.values()))["device"] if per_n else "none measured"
    return {
        "benchmark": "scaling",
        "device": device + ("" if n_gpus else " (simulated CPU devices)"),
        "host_cores": os.cpu_count(),
        "rows": rows,
        "single_device_regression": regression,
        "failed": failed,
        "versions": versions(),
    }


def format_table(r: dict) -> str:
    lines = [
        f"device: {r['device']}, {r['host_cores']} host cores",
        "| workload | devices | batch | throughput | ideal (N x one device) | of ideal |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in r["rows"]:
        ideal = row["ideal_per_s"]
        share = "-" if not ideal else f"{row['per_s'] / ideal:.0%}"
        ideal_text = "-" if not ideal else f"{ideal:.3g}"
        lines.append(f"| {row['workload']} | {row['devices']} | {row['batch']} | "
                     f"{row['per_s']:.3g} {row['unit']} | {ideal_text} | {share} |")  # fmt: skip
    if r["single_device_regression"]:
        lines += ["", "| one device | plain call | sharded path (mesh of 1) | ratio |",
                  "|---|---:|---:|---:|"]  # fmt: skip
        for name, g in r["single_device_regression"].items():
            lines.append(f"| {name} | {g['plain_per_s']:.3g} | {g['sharded_per_s']:.3g} | "
                         f"{g['ratio']:.2f} |")  # fmt: skip
    for n, why in r["failed"].items():
        lines.append(f"\n{n} devices failed: {why}")
    return "\n".join(lines)


if __name__ == "__main__":  # one device count's worker: N REPEATS WORKLOADS
    n_want, reps, names = int(sys.argv[1]), int(sys.argv[2]), tuple(sys.argv[3].split(","))
    import jax

    if jax.device_count() != n_want:
        sys.exit(f"expected {n_want} devices, JAX sees {jax.device_count()}")
    d = jax.devices()[0]
    result = {"devices": n_want, "device": f"{d.platform}: {d.device_kind}"}
    print(json.dumps({**result, "workloads": measure(reps, names)}))
