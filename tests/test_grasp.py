"""Antipodal grasp scoring against closed forms (rectangle, disk, triangle), padding and masks,
and edge cases."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp as jg


def rectangle(w, h, n=200, center=(0.3, 0.1)):
    """n points counter-clockwise on the boundary of a w x h rectangle (long side along x)."""
    s = np.linspace(0, 2 * (w + h), n, endpoint=False)
    corners = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    lengths = np.array([w, h, w, h])
    edge = np.searchsorted(np.cumsum(lengths), s, side="right")
    f = (s - np.r_[0, np.cumsum(lengths)][edge]) / lengths[edge]
    a, b = corners[edge], corners[(edge + 1) % 4]
    return a + f[:, None] * (b - a) + np.asarray(center)


def disk(r, n=150):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return r * np.c_[np.cos(t), np.sin(t)]


def triangle(side, n=150):
    v = side / np.sqrt(3) * np.array([[np.cos(a), np.sin(a)] for a in np.deg2rad([90, 210, 330])])
    return np.concatenate(
        [np.linspace(v[i], v[(i + 1) % 3], n // 3, endpoint=False) for i in range(3)]
    )


KW = dict(mu=0.5, gripper_width=0.05, pad_length=0.015)


def test_rectangle_best_grasp_across_the_long_sides_through_the_centroid():
    c = rectangle(0.08, 0.04)
    g = jg.grasp.antipodal_grasps(c, top_k=5, **KW)
    assert bool(g.valid[0])
    np.testing.assert_allclose(np.asarray(g.centroid), [0.3, 0.1], atol=1e-6)
    # the only opening that fits a 5 cm gripper is the 4 cm one, perpendicular to the long axis
    assert abs(float(g.width[0]) - 0.04) < 5e-4
    assert abs(abs(float(np.rad2deg(g.angle[0]))) - 90.0) < 3.0
    assert float(g.centroid_distance[0]) < 5e-4
    assert np.all(np.abs(np.asarray(g.p1[0, 1]) - np.array([0.08, 0.12])).min() < 1e-6)
    # direction of traversal does not matter
    g_cw = jg.grasp.antipodal_grasps(c[::-1], top_k=5, **KW)
    assert abs(float(g_cw.width[0]) - 0.04) < 5e-4 and float(g_cw.centroid_distance[0]) < 5e-4


def test_disk_any_diameter():
    g = jg.grasp.antipodal_grasps(disk(0.03), mu=0.5, gripper_width=0.07, pad_length=0.015, top_k=8)
    assert bool(jnp.all(g.valid))
    np.testing.assert_allclose(np.asarray(g.width), 0.06, atol=1e-4)
    assert float(jnp.max(g.centroid_distance)) < 1e-4
    assert float(g.eccentricity) < 0.05
    # many different diameters score the same (no preferred direction)
    angles = np.mod(np.asarray(g.angle), np.pi)
    assert np.ptp(np.asarray(g.score)) < 1e-3 and len(np.unique(np.round(angles, 2))) >= 4
    # a curved surface: the pads touch only partly, so only the low round threshold admits it
    assert float(jnp.max(g.uniformity)) < 0.8
    strict = jg.grasp.antipodal_grasps(
        disk(0.03), mu=0.5, gripper_width=0.07, pad_length=0.015, round_uniformity_threshold=0.8
    )
    assert not bool(jnp.any(strict.valid))


def test_triangle_has_no_antipodal_pair_for_small_mu():
    for mu in (0.1, 0.3):
        g = jg.grasp.antipodal_grasps(triangle(0.08), mu=mu, gripper_width=0.1, pad_length=0.015)
        assert int(g.n_valid) == 0 and not bool(jnp.any(g.valid))
        assert bool(jnp.all(jnp.isneginf(g.score)))
    # with a wide cone (mu = 1, 45 deg) side-to-side pairs exist
    g = jg.grasp.antipodal_grasps(triangle(0.08), mu=1.0, gripper_width=0.1, pad_length=0.015)
    assert int(g.n_valid) > 0


def test_batches_padding_and_masks_match_single_calls():
    rect, circ = rectangle(0.08, 0.04, n=120), disk(0.03, n=90)
    padded = np.zeros((2, 120, 2))
    padded[0] = rect
    padded[1, :90] = circ
    padded[1, 90:] = 123.0  # garbage in the padding
    mask = np.zeros((2, 120), bool)
    mask[0] = True
    mask[1, :90] = True
    kw = dict(mu=0.5, gripper_width=0.07, pad_length=0.015, top_k=3)
    g = jg.grasp.antipodal_grasps(padded, mask=mask, **kw)
    assert g.score.shape == (2, 3) and g.p1.shape == (2, 3, 2)
    for b, c in enumerate((rect, circ)):
        one = jg.grasp.antipodal_grasps(c, **kw)
        np.testing.assert_allclose(np.asarray(g.score[b]), np.asarray(one.score), atol=1e-5)
        np.testing.assert_allclose(np.asarray(g.width[b]), np.asarray(one.width), atol=1e-5)
    # pixels with a scale: the same grasp in metres
    px = jg.grasp.antipodal_grasps(rect / 0.001, scale=0.001, **kw)
    one = jg.grasp.antipodal_grasps(rect, **kw)
    np.testing.assert_allclose(np.asarray(px.width), np.asarray(one.width), rtol=1e-4)
    # jit + vmap friendly
    f = jax.jit(jax.vmap(lambda c: jg.grasp.antipodal_grasps(c, **kw).score))
    np.testing.assert_allclose(
        np.asarray(f(jnp.stack([rect, rect]))[1]), np.asarray(one.score), atol=1e-5
    )


def test_soft_score_is_differentiable():
    c = jnp.asarray(rectangle(0.08, 0.04, n=100))

    def objective(pts):
        g = jg.grasp.antipodal_grasps(pts, top_k=1, **KW)
        return jnp.sum(g.score * g.soft_validity)

    grad = jax.grad(objective)(c)
    assert grad.shape == c.shape and bool(jnp.all(jnp.isfinite(grad)))
    assert float(jnp.max(jnp.abs(grad))) > 0
    g_disk = jax.grad(objective)(jnp.asarray(disk(0.02, n=64)))  # round: degenerate moments
    assert bool(jnp.all(jnp.isfinite(g_disk)))


def test_edge_cases():
    with pytest.raises(ValueError, match="at least 3"):
        jg.grasp.antipodal_grasps(np.zeros((2, 2)), **KW)
    with pytest.raises(ValueError, match="non-finite"):
        c = rectangle(0.08, 0.04)
        c[5] = np.nan
        jg.grasp.antipodal_grasps(c, **KW)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., N, 2\)"):
        jg.grasp.antipodal_grasps(np.zeros((10, 3)), **KW)
    with pytest.raises(ValueError, match="mu"):
        jg.grasp.antipodal_grasps(
            rectangle(0.08, 0.04), mu=0.0, gripper_width=0.05, pad_length=0.01
        )
    with pytest.raises(ValueError, match="mask"):
        jg.grasp.antipodal_grasps(rectangle(0.08, 0.04), mask=np.ones(3, bool), **KW)
    # duplicate points (a contour from a pixel tracer repeats some) change nothing
    c = rectangle(0.08, 0.04, n=100)
    dup = np.repeat(c, 2, axis=0)
    a = jg.grasp.antipodal_grasps(c, **KW)
    b = jg.grasp.antipodal_grasps(dup, **KW)
    np.testing.assert_allclose(np.asarray(a.score), np.asarray(b.score), atol=1e-4)
    # a degenerate contour (all points equal) gives no grasp, not NaN
    g = jg.grasp.antipodal_grasps(np.ones((10, 2)), **KW)
    assert not bool(jnp.any(g.valid)) and not bool(jnp.any(jnp.isnan(g.score)))
