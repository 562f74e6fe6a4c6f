"""The analytic geometric Jacobian against three independent derivatives, in float64."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp as jg

from . import dh_oracle
from .conftest import ROBOTS, random_q, toy_modified_chain


def _autodiff_jacobian(chain, q, mode):
    """Geometric Jacobian by autodiff of the pose: linear dp/dq, angular vee(dR/dq R^T)."""
    pose = lambda q_: jg.fk(chain, q_)  # noqa: E731
    dT = (jax.jacfwd if mode == "fwd" else jax.jacrev)(pose)(q)  # (4, 4, n)
    R = pose(q)[:3, :3]
    lin = dT[:3, 3, :]
    W = jnp.einsum("ijk,lj->kil", dT[:3, :3, :], R)  # (n, 3, 3) = dR/dq_k R^T, skew-symmetric
    ang = jnp.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=0)
    return jnp.concatenate([lin, ang], axis=0)


def _finite_difference_jacobian(chain, q, h=1e-6):
    """Central differences of the NumPy oracle (independent of our FK)."""
    n = q.shape[0]
    J = np.zeros((6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        Tp, Tm = dh_oracle.fk(chain, q + dq)[0], dh_oracle.fk(chain, q - dq)[0]
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        R = dh_oracle.fk(chain, q)[0][:3, :3]
        Wm = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
        J[3:, i] = [Wm[2, 1], Wm[0, 2], Wm[1, 0]]
    return J


def _configs(chain, seed):
    qs = list(random_q(chain, 3, seed=seed))
    wrist_singular = qs[0].copy()
    wrist_singular[4] = 0.0  # q5 = 0: joint 4 and 6 axes align
    stretched = np.zeros(chain.n_joints)  # q = 0: several robots fully stretched (elbow singular)
    return qs + [wrist_singular, stretched]


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_three_ways(x64, name):
    c = jg.robots.load(name)
    for q in _configs(c, seed=7):
        J = np.asarray(jg.jacobian(c, q))
        np.testing.assert_allclose(J, _autodiff_jacobian(c, jnp.asarray(q), "fwd"), atol=1e-10)
        np.testing.assert_allclose(J, _autodiff_jacobian(c, jnp.asarray(q), "rev"), atol=1e-10)
        np.testing.assert_allclose(J, _finite_difference_jacobian(c, q), atol=1e-7)


def test_modified_dh_jacobian(x64):
    c = toy_modified_chain()
    for q in random_q(c, 3, seed=8):
        np.testing.assert_allclose(
            np.asarray(jg.jacobian(c, q)), _finite_difference_jacobian(c, q), atol=1e-7
        )


def test_fk_and_jacobian_agree_with_separate_calls():
    c = jg.robots.load("ur5e")
    q = jnp.asarray(random_q(c, 4, seed=9), jnp.float32)
    T, J = jg.fk_and_jacobian(c, q)
    np.testing.assert_allclose(T, jg.fk(c, q))
    np.testing.assert_allclose(J, jg.jacobian(c, q))


@pytest.mark.parametrize("name", ROBOTS)
def test_gradients_finite_at_singularities(name):
    c = jg.robots.load(name)
    q_sing = jnp.zeros(6)  # wrist q5 = 0 and stretched arm at once for most robots
    T_goal = jg.fk(c, q_sing)

    def loss(q):
        pos, rot = jg.se3.pose_error(T_goal, jg.fk(c, q))
        return pos + rot + jnp.sum(jg.jacobian(c, q) ** 2)

    g = jax.grad(loss)(q_sing)  # zero error *and* a singular configuration
    assert np.all(np.isfinite(np.asarray(g)))
