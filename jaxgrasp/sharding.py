"""Batched work over every local device, with JAX's own sharding (``jax.sharding``).

jaxgrasp's batched entry points (``jg.fk``, ``jg.jacobian``, ``jg.ik``, the IK MLP's
``predict_q`` and ``refine``, ``grasp.antipodal_grasps``, the MJX grasp trials) are jitted
functions of arrays whose leading axes are the batch. Given inputs sharded along that axis, XLA
partitions the whole computation: each device computes its rows and the results come back
sharded the same way, equal to one device's (tested on 4 simulated CPU devices). This module is
the one documented way to shard them:

    mesh = sharding.batch_mesh()                    # every local device, axis "batch"
    q_sharded = sharding.shard_batch(q, mesh)       # padded to a multiple of the devices
    T = sharding.unpad(jg.fk(chain, q_sharded), n=len(q))

A batch whose size the devices do not divide is padded by repeating its last row (a valid
input, so the padding computes nothing unusual and never a NaN) and cut back by ``unpad``.
The same code runs on several hosts after ``jax.distributed.initialize()``: ``jax.devices()``
then lists every host's devices and each host passes its own rows (see docs/scale-out.md).

Shapes: any pytree of arrays whose leaves share the leading (batch) axis.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"


def batch_mesh(devices=None) -> Mesh:
    """A one-axis mesh named ``BATCH_AXIS`` over ``devices`` (default: every device
    ``jax.devices()`` lists, on every host)."""
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ValueError("devices must name at least one device")
    return Mesh(np.array(devs), (BATCH_AXIS,))


def batch_sharding(mesh: Mesh) -> NamedSharding:
    """Leading axis split over the mesh's batch axis, the rest whole on each device."""
    return NamedSharding(mesh, PartitionSpec(BATCH_AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
    """A whole copy on every device of the mesh (parameters, a robot's chain)."""
    return NamedSharding(mesh, PartitionSpec())


def padded_size(n: int, mesh: Mesh) -> int:
    """The smallest multiple of the mesh's device count that holds ``n`` rows."""
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    k = mesh.devices.size
    return -(-int(n) // k) * k


def _batch_size(tree) -> int:
    leaves = jax.tree.leaves(tree)
    if not leaves:
        raise ValueError("tree must hold at least one array")
    sizes = {np.shape(a)[0] if np.ndim(a) else None for a in leaves}
    if None in sizes or len(sizes) != 1:
        raise ValueError(
            f"every leaf of tree must share its leading (batch) axis, got leading sizes {sizes}"
        )
    return int(sizes.pop())


def shard_batch(tree: Any, mesh: Mesh | None = None) -> Any:
    """Every leaf of ``tree`` padded along its leading axis to ``padded_size`` (its last row
    repeated) and placed with ``batch_sharding(mesh)``. mesh: default ``batch_mesh()``."""
    mesh = batch_mesh() if mesh is None else mesh
    n = _batch_size(tree)
    extra = padded_size(n, mesh) - n
    sharding = batch_sharding(mesh)

    def place(a):
        a = jnp.asarray(a)
        if extra:
            a = jnp.concatenate([a, jnp.repeat(a[-1:], extra, axis=0)])
        return jax.device_put(a, sharding)

    return jax.tree.map(place, tree)


def unpad(tree: Any, n: int) -> Any:
    """The first ``n`` rows of every leaf (the batch before ``shard_batch`` padded it)."""
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return jax.tree.map(lambda a: a[: int(n)], tree)


def replicate(tree: Any, mesh: Mesh | None = None) -> Any:
    """Every leaf of ``tree`` placed whole on each device of ``mesh`` (default
    ``batch_mesh()``)."""
    mesh = batch_mesh() if mesh is None else mesh
    return jax.device_put(tree, replicated(mesh))


def constrain_batch(tree: Any, mesh: Mesh | None) -> Any:
    """Inside a jitted step: ask XLA to keep every leaf split along its leading axis over
    ``mesh`` (a minibatch gathered from replicated data, so that each device computes its own
    rows and the gradients are summed across devices). ``mesh=None`` leaves ``tree`` as it is."""
    if mesh is None:
        return tree
    return jax.lax.with_sharding_constraint(tree, batch_sharding(mesh))
