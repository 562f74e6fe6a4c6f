"""The single-pass Pallas kernels (GPU path of jg.fk / jg.jacobian), run through the Pallas
interpreter on the CPU and checked against the NumPy DH oracle and the XLA kernels."""

import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp.kinematics import pallas_gpu

from . import dh_oracle
from .conftest import random_q, toy_modified_chain

fkm = importlib.import_module("jaxgrasp.kinematics.fk")


def test_join_tile_puts_value_j_in_column_j():
    values = [jnp.full((3,), float(j)) for j in range(11)]
    tile = np.asarray(pallas_gpu.join_tile(values, 16))
    np.testing.assert_array_equal(tile, np.tile(np.r_[np.arange(11.0), np.zeros(5)], (3, 1)))


@pytest.mark.parametrize(
    "name, q_load", [("edo", "scalar"), ("melfa_rv3sd", "scalar"), ("edo", "tile")]
)
def test_pallas_fk_and_jacobian_match_oracle(name, q_load, monkeypatch):
    monkeypatch.setattr(pallas_gpu, "Q_LOAD", q_load)
    c = jg.robots.load(name)
    q = random_q(c, 300, seed=4).astype(np.float32)  # 300: the last block is partial
    T = pallas_gpu.rows_call(c, jnp.asarray(q), fkm.pose_entries, 16, interpret=True)
    np.testing.assert_allclose(
        np.asarray(T).reshape(-1, 4, 4), dh_oracle.fk(c, q.astype(np.float64)), atol=5e-6
    )
    J = pallas_gpu.rows_call(c, jnp.asarray(q), fkm.jacobian_entries, 36, interpret=True)
    J_xla = fkm.xla_rows(fkm.jacobian_entries)(c, jnp.asarray(q))
    np.testing.assert_allclose(np.asarray(J), np.asarray(J_xla), atol=2e-6)


def test_pallas_bad_q_load_mode_is_named(monkeypatch):
    monkeypatch.setattr(pallas_gpu, "Q_LOAD", "rows")
    c = jg.robots.load("edo")
    q = jnp.zeros((4, 6), jnp.float32)
    with pytest.raises(ValueError, match="JAXGRASP_PALLAS_QLOAD"):
        pallas_gpu.rows_call(c, q, fkm.pose_entries, 16, interpret=True)


def test_pallas_modified_dh_with_tool():
    c = toy_modified_chain(
        tool=np.array([[1, 0, 0, 0.01], [0, 0, -1, 0.02], [0, 1, 0, 0.03], [0, 0, 0, 1.0]])
    )
    q = random_q(c, 40, seed=5).astype(np.float32)
    T = pallas_gpu.rows_call(c, jnp.asarray(q), fkm.pose_entries, 16, interpret=True)
    np.testing.assert_allclose(
        np.asarray(T).reshape(-1, 4, 4), dh_oracle.fk(c, q.astype(np.float64)), atol=5e-6
    )


@pytest.fixture
def forced_pallas():
    """Route the public functions through the Pallas kernel (interpreted) for one test."""
    pallas_gpu.FORCE_INTERPRET = True
    jax.clear_caches()
    yield
    pallas_gpu.FORCE_INTERPRET = False
    jax.clear_caches()


# ~25 s of the Pallas interpreter's compiles on 2 cores; the kernels' values against the oracle
# stay in the default run
@pytest.mark.slow
def test_public_api_through_pallas_keeps_grad_and_vmap(forced_pallas):
    c = jg.robots.load("edo")
    q = jnp.asarray(random_q(c, 6, seed=6), jnp.float32)
    T = jg.fk(c, q)
    np.testing.assert_allclose(np.asarray(T), dh_oracle.fk(c, np.asarray(q, np.float64)), atol=5e-6)
    # vmap over a leading axis goes through the custom_vmap rule (one flat kernel call)
    Tv = jax.vmap(lambda x: jg.fk(c, x))(q.reshape(2, 3, 6))
    np.testing.assert_allclose(np.asarray(Tv).reshape(6, 4, 4), np.asarray(T), atol=1e-7)
    # derivatives come from the XLA path: d p / d q equals the analytic Jacobian's linear rows
    dp_dq = jax.jacfwd(lambda x: jg.fk(c, x)[:3, 3])(q[0])
    np.testing.assert_allclose(np.asarray(dp_dq), np.asarray(jg.jacobian(c, q[0])[:3]), atol=2e-5)
    g = jax.grad(lambda x: jnp.sum(jg.fk(c, x)[:, :3, 3]))(q)
    assert g.shape == q.shape and bool(jnp.all(jnp.isfinite(g)))
    # a batch of chains (calibration-style vmap over DH parameters) falls back to XLA's vmap
    chains = jax.tree.map(lambda x: jnp.stack([x, x]), c)
    Jc = jax.vmap(lambda ch: jg.jacobian(ch, q))(chains)
    np.testing.assert_allclose(np.asarray(Jc[1]), np.asarray(jg.jacobian(c, q)), atol=1e-7)
