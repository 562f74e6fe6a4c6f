"""``jaxgrasp bench kinematics``: throughput of fk, jacobian and ik against anchor libraries.

Measured in one run on one device (DESIGN.md, "how we measure"):
  * jaxgrasp ``jg.fk`` / ``jg.jacobian`` / ``jg.ik`` (float32),
  * ``dh_matmul``: a plain ``jit(vmap)`` of the 4x4 DH matrix product, and ``jacfwd`` of it,
  * ``mjx``: ``mjx.kinematics`` on the exported MJCF (TCP site pose), vmapped,
  * ``pytorch_kinematics`` (if importable): forward_kinematics, jacobian, PseudoInverseIK
    (its defaults, with num_retries=10, which it requires; success at its own 1 mm / 0.01 rad),
    and then ``jg.ik`` once more at that tolerance, for solves/s on equal terms.

Timing: one warm-up call (compilation excluded), then the median of at least ``repeats`` calls,
each ended by ``block_until_ready`` (``torch.cuda.synchronize`` for torch); calls go on until they
add up to ``min_seconds`` (GPU_MIN_SECONDS on a GPU, at most ``MAX_CALLS`` calls). Why: the median
of five calls of the ~1 ms fk kernel at 1e7 read between 7.9e9 and 1.13e10 poses/s on the H100
from lease to lease; five millisecond calls after an idle gap are at the mercy of clock ramp-up and
launch jitter, a median over a sustained stretch of back-to-back calls much less so.

The memory floor of a kernel is (bytes in + bytes out) / bandwidth, with the bandwidth measured in
the same run by a device-to-device copy; ``of_floor`` = measured throughput / floor throughput.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg
from jaxgrasp.io import versions

FLOAT_BYTES = 4


MAX_CALLS = 1000  # cap on timed calls per measurement (min_seconds of a fast kernel)
GPU_MIN_SECONDS = 0.3  # back-to-back calls per measurement on a GPU (module docstring: why)


def _median_seconds(
    fn: Callable[..., object],
    *args,
    repeats: int,
    sync: Callable[[object], None],
    min_seconds: float = 0.0,
) -> tuple[float, object]:
    """(median wall time [s] of fn(*args), last output): one warm-up call, then at least
    ``repeats`` timed calls, more until their total reaches ``min_seconds`` (<= MAX_CALLS)."""
    out = fn(*args)  # warm-up: compile / allocate
    sync(out)
    times: list[float] = []
    while len(times) < repeats or (sum(times) < min_seconds and len(times) < MAX_CALLS):
        t0 = time.perf_counter()
        out = fn(*args)
        sync(out)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _jax_sync(out) -> None:
    jax.block_until_ready(out)


def median_seconds_jax(
    fn: Callable[..., object], *args, repeats: int = 9, min_seconds: float = GPU_MIN_SECONDS
) -> float:
    """Median wall time [s] of the JAX call fn(*args) after one warm-up, over at least
    ``repeats`` calls and ``min_seconds`` of them, each synchronised with block_until_ready (for
    ``jaxgrasp.bench.diagnostics``)."""
    return _median_seconds(fn, *args, repeats=repeats, sync=_jax_sync, min_seconds=min_seconds)[0]


def measure_copy_bandwidth(
    n_bytes: int = 1 << 30, repeats: int = 5, min_seconds: float = 0.0
) -> float:
    """Device-to-device copy bandwidth [B/s], counting bytes read plus bytes written."""
    n = n_bytes // FLOAT_BYTES
    x = jnp.ones((n,), jnp.float32)
    copy = jax.jit(lambda a: a + 1.0)  # read n, write n: the same traffic pattern as our kernels
    t, _ = _median_seconds(copy, x, repeats=repeats, sync=_jax_sync, min_seconds=min_seconds)
    return 2 * n * FLOAT_BYTES / t


def _dh_matmul_fk(chain: jg.DHChain):
    """The anchor: a textbook jit(vmap) of the product of 4x4 DH matrices."""

    def one(q):
        theta = chain.sign * q + chain.offset
        T = jnp.eye(4, dtype=q.dtype)
        for i in range(chain.n_joints):
            ct, st = jnp.cos(theta[i]), jnp.sin(theta[i])
            ca, sa = jnp.cos(chain.alpha[i]), jnp.sin(chain.alpha[i])
            A = jnp.array(
                [
                    [ct, -st * ca, st * sa, chain.a[i] * ct],
                    [st, ct * ca, -ct * sa, chain.a[i] * st],
                    [0.0, sa, ca, chain.d[i]],
                    [0.0, 0.0, 0.0, 1.0],
                ]
            )
            T = T @ A
        return T @ chain.tool

    return one


class Rows:
    """The rows of a benchmark result, each with its throughput and, given the bytes a call
    moves and the copy bandwidth, its share of the memory floor."""

    def __init__(self, bandwidth: float | None):
        self.rows: list[dict] = []
        self.bandwidth = bandwidth

    def add(self, op, impl, batch, seconds, bytes_per_item=None, **extra):
        row = dict(op=op, impl=impl, batch=int(batch), seconds=seconds, per_s=batch / seconds)
        if bytes_per_item and self.bandwidth:
            row["floor_per_s"] = self.bandwidth / bytes_per_item
            row["of_floor"] = row["per_s"] / row["floor_per_s"]
        row.update(extra)
        self.rows.append(row)
        return row


def measure_anchor(rows: Rows, op, impl, batch, measure, bytes_per_item=None) -> None:
    """Measure an anchor library (``measure()`` -> (seconds, extra row fields)); one that fails
    is a result too: its row says so, with the error, and the benchmark goes on."""
    try:
        t, extra = measure()
    except Exception as err:  # noqa: BLE001 (any failure of another library is reported)
        msg = f"{type(err).__name__}: {err}".splitlines()[0][:160]
        rows.rows.append(dict(op=op, impl=impl, batch=int(batch), failed=msg))
        return
    rows.add(op, impl, batch, t, bytes_per_item, **extra)


def _pk_chain(chain, device: str, robot_file: str | None = None, tip: str | None = None):
    import pytorch_kinematics as pk
    import torch

    # pytorch_kinematics keys its joint-type table by MuJoCo enum members, which mujoco >= 3.3
    # no longer equates with the integers its model views return: re-key it by value.
    pk.mjcf.JOINT_TYPE_MAP = {
        int(getattr(k, "value", k)): v for k, v in pk.mjcf.JOINT_TYPE_MAP.items()
    }
    if robot_file is not None and robot_file.lower().endswith(".urdf"):  # the same file
        pk_chain = pk.build_serial_chain_from_urdf(Path(robot_file).read_bytes(), tip)
    elif robot_file is not None:
        pk_chain = pk.build_serial_chain_from_mjcf(Path(robot_file).read_text(), tip)
    else:  # a DH robot: its exported model (MuJoCo's kinematics equal jg.fk)
        pk_chain = pk.build_serial_chain_from_mjcf(jg.sim.to_mjcf(chain), "tcp")
    return pk, torch, pk_chain.to(dtype=torch.float32, device=device)


def run(
    robot: str = "edo",
    *,
    fk_batches: tuple[int, ...] = (10**3, 10**4, 10**5, 10**6, 10**7),
    ik_batches: tuple[int, ...] = (10**3, 10**4, 10**5),
    anchor_max_batch: int = 10**6,
    mjx_max_batch: int | None = None,
    pk_ik_max_batch: int = 10**4,
    repeats: int = 5,
    min_seconds: float | None = None,
    anchors: bool = True,
    progress: bool = True,
    tip: str | None = None,
    base: str | None = None,
) -> dict:
    """Run the benchmark and return {"device", "versions", "rows", ...} (see module docstring).

    ``anchor_max_batch``: the largest fk / Jacobian batch the anchors are measured at
    (``mjx_max_batch`` for MJX, default the same: MJX's kinematics of a general chain on a CPU
    take seconds per thousand poses). ``min_seconds``: timed calls per measurement go on until
    they add up to this much (default GPU_MIN_SECONDS on a GPU, 0 elsewhere: the CPU's clock needs
    no ramp and its calls are slow).
    ``robot``: a registered name or a URDF / MJCF file (``tip``, ``base``: its tip and base link
    or body); pytorch_kinematics then loads the same file, and the DH-product anchors, which
    need a DH table, are left out.
    """
    from tqdm import tqdm

    chain = jg.robots.resolve(robot, tip=tip, base=base)
    robot_file = None if robot in jg.robots.names() else robot
    is_dh = isinstance(chain, jg.DHChain)
    n = chain.n_joints
    dev = jax.devices()[0]
    on_gpu = dev.platform == "gpu"
    if min_seconds is None:
        min_seconds = GPU_MIN_SECONDS if on_gpu else 0.0
    if not (min_seconds >= 0.0):
        raise ValueError(f"min_seconds must be >= 0, got {min_seconds}")
    bandwidth = measure_copy_bandwidth((1 << 30) if on_gpu else (1 << 27), repeats, min_seconds)
    rows = Rows(bandwidth)
    fk_bytes = (n + 16) * FLOAT_BYTES  # q in, 4x4 out
    jac_bytes = (n + 6 * n) * FLOAT_BYTES
    ik_bytes = (16 + n + 2) * FLOAT_BYTES + 1 + 4  # target in; q, errors, success, iterations out

    def sample_q(batch, seed=0):
        u = jax.random.uniform(jax.random.key(seed), (batch, n), jnp.float32)
        return chain.lower + u * (chain.upper - chain.lower)

    plan = [("fk", b) for b in fk_batches] + [("jacobian", b) for b in fk_batches]
    plan += [("ik", b) for b in ik_batches]
    mjx_fn = pk_mod = None
    if anchors:
        mjx_fn = jg.sim.mjx_site_poses(jg.sim.load_model(chain), "tcp")
        try:
            pk_mod = _pk_chain(chain, "cuda" if on_gpu else "cpu", robot_file, tip)
        except ImportError:
            pk_mod = None
    if is_dh:
        dh_fk = jax.jit(jax.vmap(_dh_matmul_fk(chain)))
        dh_jac = jax.jit(jax.vmap(jax.jacfwd(_dh_matmul_fk(chain))))

    jax_timer = dict(repeats=repeats, sync=_jax_sync, min_seconds=min_seconds)

    def jax_measure(fn, *args):
        return lambda: (_median_seconds(fn, *args, **jax_timer)[0], {})

    def _pk_timer(torch):
        return dict(repeats=repeats, sync=_torch_sync(torch), min_seconds=min_seconds)

    desc = f"bench kinematics ({robot}, {dev.platform})"
    for op, batch in tqdm(plan, desc=desc, disable=not progress):
        q = sample_q(batch)
        if op == "fk":
            t, _ = _median_seconds(jg.fk, chain, q, **jax_timer)
            rows.add(op, "jaxgrasp", batch, t, fk_bytes)
            if anchors and is_dh:  # jitted JAX like ours: measured at every batch size
                measure_anchor(rows, op, "dh_matmul", batch, jax_measure(dh_fk, q), fk_bytes)
            mjx_cap = anchor_max_batch if mjx_max_batch is None else mjx_max_batch
            if anchors and batch <= min(anchor_max_batch, mjx_cap):
                measure_anchor(rows, op, "mjx", batch, jax_measure(mjx_fn, q), fk_bytes)
            if anchors and batch <= anchor_max_batch:
                if pk_mod:
                    pk, torch, pk_chain = pk_mod

                    def pk_fk(q=q, torch=torch, c=pk_chain):
                        q_t = torch.tensor(np.asarray(q), device=c.device)
                        fn = lambda x: c.forward_kinematics(x).get_matrix()  # noqa: E731
                        return _median_seconds(fn, q_t, **_pk_timer(torch))[0], {}

                    measure_anchor(rows, op, "pytorch_kinematics", batch, pk_fk, fk_bytes)
        elif op == "jacobian":
            t, _ = _median_seconds(jg.jacobian, chain, q, **jax_timer)
            rows.add(op, "jaxgrasp", batch, t, jac_bytes)
            if anchors and batch <= anchor_max_batch:
                if is_dh:
                    jac_anchor = jax_measure(dh_jac, q)
                    measure_anchor(rows, op, "dh_matmul_jacfwd", batch, jac_anchor, jac_bytes)
                if pk_mod:
                    pk, torch, pk_chain = pk_mod

                    def pk_jac(q=q, torch=torch, c=pk_chain):
                        q_t = torch.tensor(np.asarray(q), device=c.device)
                        return _median_seconds(c.jacobian, q_t, **_pk_timer(torch))[0], {}

                    measure_anchor(rows, op, "pytorch_kinematics", batch, pk_jac, jac_bytes)
        else:
            T = jg.fk(chain, sample_q(batch, seed=1))
            key = jax.random.key(0)
            t, r = _median_seconds(lambda T_, k=key: jg.ik(chain, T_, key=k), T, **jax_timer)
            rows.add(
                op,
                "jaxgrasp",
                batch,
                t,
                ik_bytes,
                success=float(jnp.mean(r.success)),
                tolerance="0.1 mm / 0.001 rad",
                mean_iterations=float(jnp.mean(r.iterations)),
                max_iterations=int(jnp.max(r.iterations)),
            )
            if anchors and pk_mod and batch <= pk_ik_max_batch:
                # ours again at the anchor's looser tolerance: solves/s at equal terms
                t, r = _median_seconds(
                    lambda T_, k=key: jg.ik(chain, T_, key=k, pos_tol=1e-3, rot_tol=1e-2),
                    T,
                    **jax_timer,
                )
                rows.add(op, "jaxgrasp", batch, t, ik_bytes, success=float(jnp.mean(r.success)),
                         tolerance="1 mm / 0.01 rad",
                         mean_iterations=float(jnp.mean(r.iterations)))  # fmt: skip
                pk, torch, pk_chain = pk_mod

                def pk_ik(T=T, pk=pk, torch=torch, c=pk_chain):
                    target = pk.Transform3d(matrix=torch.tensor(np.asarray(T), device=c.device))
                    limits = torch.stack([c.low, c.high], 1)
                    solver = pk.PseudoInverseIK(c, joint_limits=limits, num_retries=10)
                    timer = {**_pk_timer(torch), "repeats": max(1, min(repeats, 3))}
                    t, sol = _median_seconds(solver.solve, target, **timer)
                    return t, dict(success=float(sol.converged_any.float().mean()),
                                   tolerance="1 mm / 0.01 rad (its defaults)")  # fmt: skip

                measure_anchor(rows, op, "pytorch_kinematics", batch, pk_ik, ik_bytes)
    return dict(
        benchmark="kinematics",
        robot=robot,
        device=_device_name(),
        platform=dev.platform,
        copy_bandwidth_bytes_per_s=bandwidth,
        bytes_per_item=dict(fk=fk_bytes, jacobian=jac_bytes, ik=ik_bytes),
        repeats=repeats,
        min_seconds=min_seconds,
        versions=versions(),
        rows=rows.rows,
    )


def ik_success(n_targets: int = 10_000, seed: int = 31, progress: bool = True) -> list[dict]:
    """The IK bar for every robot: success at 0.1 mm / 0.001 rad on ``n_targets`` random
    reachable targets (fk of q uniform inside the limits), default settings, one timed call."""
    from tqdm import tqdm

    out = []
    for name in tqdm(jg.robots.names(), desc="ik success", disable=not progress):
        chain = jg.robots.load(name)
        u = jax.random.uniform(jax.random.key(seed), (n_targets, chain.n_joints), jnp.float32)
        T = jg.fk(chain, chain.lower + u * (chain.upper - chain.lower))
        t, r = _median_seconds(
            lambda T_, c=chain: jg.ik(c, T_, key=jax.random.key(0)), T, repeats=1, sync=_jax_sync
        )
        ok = np.asarray(r.success)
        out.append(
            dict(
                robot=name,
                targets=n_targets,
                success=float(ok.mean()),
                failures=int((~ok).sum()),
                pos_err_p99_m=float(np.percentile(np.asarray(r.pos_err), 99)),
                rot_err_p99_rad=float(np.percentile(np.asarray(r.rot_err), 99)),
                mean_iterations=float(np.mean(np.asarray(r.iterations))),
                seconds=t,
            )
        )
    return out


def _torch_sync(torch):
    def sync(_out):
        if torch.cuda.is_available():
            torch.cuda.synchronize()

    return sync


def _device_name() -> str:
    d = jax.devices()[0]
    kind = getattr(d, "device_kind", d.platform)
    if d.platform == "cpu":
        return f"cpu: {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    return str(kind)


def format_table(result: dict) -> str:
    """Markdown table of a result, one line per (op, impl, batch)."""
    lines = [
        f"device: {result['device']}; robot {result['robot']}; copy bandwidth "
        f"{result['copy_bandwidth_bytes_per_s'] / 1e9:.0f} GB/s",
        "",
        "| op | impl | batch | per second | of memory floor | success |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in result["rows"]:
        if "failed" in r:
            head = f"| {r['op']} | {r['impl']} | {r['batch']:.0e}"
            lines.append(f"{head} | failed: {r['failed']} | | |")
            continue
        floor = f"{r['of_floor']:.3f}" if "of_floor" in r else ""
        succ = f"{100 * r['success']:.2f}% @ {r['tolerance']}" if "success" in r else ""
        lines.append(
            f"| {r['op']} | {r['impl']} | {r['batch']:.0e} | {r['per_s']:.3g} | {floor} | {succ} |"
        )
    return "\n".join(lines)


def format_ik_success(rows: list[dict]) -> str:
    """Markdown table of ``ik_success`` rows."""
    lines = [
        "| robot | targets | success | failures | p99 pos err [mm] | p99 rot err [rad] | s |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['targets']} | {100 * r['success']:.2f}% | {r['failures']} "
            f"| {1e3 * r['pos_err_p99_m']:.4f} | {r['rot_err_p99_rad']:.2e} | {r['seconds']:.3f} |"
        )
    return "\n".join(lines)
