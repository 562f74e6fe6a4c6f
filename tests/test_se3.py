import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import se3


def _random_rotations(n, seed):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return np.asarray(se3.quat_to_rotmat(jnp.asarray(q / np.linalg.norm(q, axis=1, keepdims=True))))


def _axis_angle_matrix(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K  # Rodrigues, closed form


def test_quat_roundtrip_and_hemisphere(x64):
    R = _random_rotations(500, 0)
    q = se3.rotmat_to_quat(jnp.asarray(R))
    assert np.all(np.asarray(q)[:, 0] >= 0)
    np.testing.assert_allclose(se3.quat_to_rotmat(q), R, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, np.pi / 2, np.pi - 1e-7, np.pi])
def test_log_exp_and_angle_closed_form(x64, angle):
    axis = np.array([0.3, -0.5, 0.8])
    R = _axis_angle_matrix(axis, angle)
    v = np.asarray(se3.so3_log(jnp.asarray(R)))
    assert abs(np.linalg.norm(v) - angle) < 1e-9
    np.testing.assert_allclose(se3.so3_exp(jnp.asarray(v)), R, atol=1e-9)
    assert abs(float(se3.rotation_angle(jnp.eye(3), jnp.asarray(R))) - angle) < 1e-9


def test_pose_error_values(x64):
    T1 = se3.make_transform(
        jnp.asarray(_axis_angle_matrix([0, 0, 1], 0.25)), jnp.array([1.0, 2, 3])
    )
    T2 = se3.make_transform(p=jnp.array([1.0, 2, 3.5]))
    pos, rot = se3.pose_error(T1, T2)
    assert abs(float(pos) - 0.5) < 1e-12 and abs(float(rot) - 0.25) < 1e-12
    np.testing.assert_allclose(se3.inverse(T1) @ T1, np.eye(4), atol=1e-12)


def test_gradients_finite_at_zero_and_pi():
    T = se3.make_transform(
        jnp.asarray(_axis_angle_matrix([1, 2, 3], 0.7), jnp.float32), jnp.array([0.1, 0.2, 0.3])
    )
    for f in (
        lambda t: se3.position_error(T, t),
        lambda t: se3.rotation_angle(T[:3, :3], t[:3, :3]),
        lambda t: jnp.sum(se3.pose_error_vector(T, t)),
    ):
        g = jax.grad(f)(T)  # zero error
        assert np.all(np.isfinite(np.asarray(g)))
    R_pi = jnp.asarray(_axis_angle_matrix([0, 0, 1], np.pi), jnp.float32)
    assert np.all(np.isfinite(np.asarray(jax.grad(lambda r: jnp.sum(se3.so3_log(r)))(R_pi))))
    assert np.all(
        np.isfinite(np.asarray(jax.grad(lambda w: jnp.sum(se3.so3_exp(w)))(jnp.zeros(3))))
    )
