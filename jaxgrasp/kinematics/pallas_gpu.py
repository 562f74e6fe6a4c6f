"""Single-pass GPU kernels (Pallas on Triton) for ``fk`` and ``jacobian``.

Why: with XLA alone a (B, 4, 4) pose batch takes two passes over memory (module docstring of
``fk.py``): one kernel computes the 12 scalars of each pose into 12 (B,) arrays, a second one
interleaves them into the row-major (B, 4, 4) output. On an H100 at B = 1e7 that second pass
costs as much as the first. Here one Triton program handles ``BLOCK`` poses: each thread walks
the chain for its poses in registers (the same ``walk`` as the XLA path), the per-pose scalars
are joined into a (BLOCK, P) tile (P = 16 for a pose, the next power of two above 6 n for a
Jacobian) by a tree of ``stack``s of two (Triton's ``join``), and the tile is written with one
masked store, so every pose is computed once and its row written contiguously.

The kernels are used only for float32 on CUDA (``lax.platform_dependent``); elsewhere, and for
derivatives, the XLA kernels of ``fk.py`` run (``custom_jvp``: the tangent is the XLA path's
tangent, so ``grad``/``jacfwd`` of ``jg.fk`` are unchanged). ``interpret=True`` runs the Pallas
kernel through the Pallas interpreter on any backend; the tests check it against the XLA path
on the CPU that way.
"""

from __future__ import annotations

import functools
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.experimental import pallas as pl
from jax.experimental.pallas import triton as pl_triton

from jaxgrasp.kinematics.chain import DHChain

# Poses per Triton program: None picks by tile width (``block_for``); an int (or the environment
# variable, for tuning runs) forces one size for every kernel.
BLOCK: int | None = (
    int(os.environ["JAXGRASP_PALLAS_BLOCK"]) if os.environ.get("JAXGRASP_PALLAS_BLOCK") else None
)
# Warps per program (H100: 4 beat 8 for both kernels, experiments/results/fk_pallas_h100.txt).
NUM_WARPS = int(os.environ.get("JAXGRASP_PALLAS_WARPS", "4"))
# How a program reads its q rows: "scalar" = n strided (BLOCK,) loads, one per joint; "tile" =
# one masked (BLOCK, 2^k >= n) tile load (contiguous rows), columns picked out by masked sums.
Q_LOAD = os.environ.get("JAXGRASP_PALLAS_QLOAD", "scalar")
# The Pallas path can be switched off (JAXGRASP_PALLAS=0) to compare against the XLA kernels.
ENABLED = os.environ.get("JAXGRASP_PALLAS", "1") != "0"
# Tests set this to run the Pallas kernels through the interpreter on any backend.
FORCE_INTERPRET = False
# Flat int32 offsets into the output: beyond this many elements the XLA path runs instead.
MAX_ELEMENTS = 2**31 - 1


class _ScalarTool:
    """T[r, c] indexing over 12 scalars (rows 0-2 of the tool), as ``Frame.compose`` needs."""

    def __init__(self, rows12):
        self._r = rows12

    def __getitem__(self, rc):
        r, c = rc
        return self._r[4 * r + c]


class _ScalarChain(NamedTuple):
    """The fields of a DHChain that ``walk`` reads, as lists of scalars loaded in the kernel."""

    d: list
    a: list
    alpha: list
    offset: list
    sign: list
    tool: _ScalarTool
    convention: str
    n_joints: int


def _pow2_at_least(m: int) -> int:
    """The smallest power of two >= m (and >= 2): a Triton tile width."""
    return 1 << max(m - 1, 1).bit_length()


def pack_params(chain: DHChain):
    """sign, offset, alpha, d, a (n each) and the tool's top 12 entries -> one (P,) float32
    vector, P a power of two (the kernel reads it with scalar loads)."""
    v = jnp.concatenate(
        [chain.sign, chain.offset, chain.alpha, chain.d, chain.a, chain.tool[:3].reshape(12)]
    ).astype(jnp.float32)
    size = _pow2_at_least(int(v.shape[0]))
    return jnp.pad(v, (0, size - v.shape[0]))


def _unpack(p_ref, n: int, convention: str) -> _ScalarChain:
    s = [p_ref[k] for k in range(5 * n + 12)]
    field = lambda i: s[i * n : (i + 1) * n]  # noqa: E731
    return _ScalarChain(
        d=field(3),
        a=field(4),
        alpha=field(2),
        offset=field(1),
        sign=field(0),
        tool=_ScalarTool(s[5 * n :]),
        convention=convention,
        n_joints=n,
    )


def _bitrev(k: int, bits: int) -> int:
    return int(format(k, f"0{bits}b")[::-1], 2) if bits else 0


def join_tile(values: list, width: int):
    """(BLOCK,) arrays v_0..v_{m-1} -> (BLOCK, width) tile with column j = v_j (zeros past m).

    Built from stacks of two along a new last axis (the only stack Triton has). A tree of
    log2(width) such stacks puts leaf k at column bitrev(k), so leaves go in bit-reversed order.
    """
    bits = width.bit_length() - 1
    zero = jnp.zeros_like(values[0])
    padded = list(values) + [zero] * (width - len(values))
    level = [padded[_bitrev(k, bits)] for k in range(width)]
    while len(level) > 1:
        level = [
            jnp.stack([level[2 * k], level[2 * k + 1]], axis=-1) for k in range(len(level) // 2)
        ]
    return level[0].reshape(values[0].shape + (width,))


def block_for(width: int) -> int:
    """Poses per program for a (BLOCK, width) output tile. On the H100 (same lease, batch 1e7,
    experiments/results/fk_pallas_h100.txt) the 16-wide pose tile ran fastest with 256 poses
    (1.08e10/s against 8.5e9/s with 128) and the 64-wide Jacobian tile with 128 (8.3e9/s
    against 6.6e9/s with 256): a wider tile holds 4x the registers per pose."""
    if BLOCK is not None:
        return BLOCK
    return 256 if width <= 16 else 128


def _load_q(q_ref, rows, valid, n: int, mode: str) -> list:
    """The n joint columns of the rows ``rows`` of the flat (B * n,) q, as (BLOCK,) arrays."""
    if mode == "scalar":
        return [pl_triton.load(q_ref.at[rows * n + j], mask=valid, other=0.0) for j in range(n)]
    if mode != "tile":
        raise ValueError(f"JAXGRASP_PALLAS_QLOAD must be 'scalar' or 'tile', got {mode!r}")
    width = _pow2_at_least(n)
    cols = jnp.arange(width, dtype=jnp.int32)
    mask = valid[:, None] & (cols < n)[None, :]
    tile = pl_triton.load(q_ref.at[rows[:, None] * n + cols[None, :]], mask=mask, other=0.0)
    return [jnp.sum(jnp.where(cols[None, :] == j, tile, 0.0), axis=1) for j in range(n)]


def _kernel(p_ref, q_ref, o_ref, *, n, convention, batch, n_out, width, block, entries_fn):
    rows = pl.program_id(0) * block + jnp.arange(block, dtype=jnp.int32)
    valid = rows < batch
    q = _load_q(q_ref, rows, valid, n, Q_LOAD)
    values = entries_fn(_unpack(p_ref, n, convention), q)
    # entries that do not depend on q (constants of the chain) come back as scalars
    tile = join_tile([jnp.broadcast_to(v, (block,)).astype(jnp.float32) for v in values], width)
    cols = jnp.arange(width, dtype=jnp.int32)
    offsets = rows[:, None] * n_out + cols[None, :]
    mask = valid[:, None] & (cols < n_out)[None, :]
    pl_triton.store(o_ref.at[offsets], tile, mask=mask)


def rows_call(chain: DHChain, q_flat, entries_fn, n_out: int, *, interpret: bool = False):
    """Run ``entries_fn(scalar_chain, q_list) -> n_out scalars per pose`` over q_flat (B, n)
    float32 in one Pallas kernel; returns (B, n_out) float32."""
    batch, n = q_flat.shape
    width = _pow2_at_least(n_out)
    block = block_for(width)
    kernel = functools.partial(
        _kernel,
        n=n,
        convention=chain.convention,
        batch=batch,
        n_out=n_out,
        width=width,
        block=block,
        entries_fn=entries_fn,
    )
    extra = {}
    if not interpret:
        extra["compiler_params"] = pl_triton.CompilerParams(num_warps=NUM_WARPS, num_stages=1)
    out = pl.pallas_call(
        kernel,
        out_shape=jax.ShapeDtypeStruct((batch * n_out,), jnp.float32),
        grid=(pl.cdiv(batch, block),),
        interpret=interpret,
        **extra,
    )(pack_params(chain), q_flat.reshape(-1).astype(jnp.float32))
    return out.reshape(batch, n_out)


def usable(q_flat, n_out: int) -> bool:
    """Whether the Pallas path applies (static: dtype and size; the platform is chosen later)."""
    return (
        q_flat.dtype == jnp.float32
        and q_flat.shape[0] * n_out <= MAX_ELEMENTS
        and (q_flat.shape[0] > 0)
    )
