"""Box geometry, matching and NMS against hand cases and a NumPy NMS written here."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import boxes


def test_iou_hand_cases():
    a = jnp.array([[0.0, 0.0, 2.0, 2.0], [5.0, 5.0, 5.0, 5.0]])
    b = jnp.array([[0.0, 0.0, 2.0, 2.0], [1.0, 0.0, 3.0, 2.0], [10.0, 10.0, 11.0, 11.0]])
    np.testing.assert_allclose(boxes.iou(a, b), [[1.0, 2.0 / 6.0, 0.0], [0.0, 0.0, 0.0]], rtol=1e-6)


def test_conversions_round_trip():
    xyxy = jnp.array([[1.0, 2.0, 4.0, 8.0]])
    np.testing.assert_allclose(boxes.xyxy_to_cxcywh(xyxy), [[2.5, 5.0, 3.0, 6.0]])
    np.testing.assert_allclose(boxes.xyxy_to_xywh(xyxy), [[1.0, 2.0, 3.0, 6.0]])
    np.testing.assert_allclose(boxes.cxcywh_to_xyxy(boxes.xyxy_to_cxcywh(xyxy)), xyxy)
    np.testing.assert_allclose(boxes.xywh_to_xyxy(boxes.xyxy_to_xywh(xyxy)), xyxy)


def test_encode_decode_round_trip():
    rng = np.random.default_rng(0)
    lo = rng.uniform(0.0, 0.7, (500, 2))
    gt = np.concatenate([lo, lo + rng.uniform(0.01, 0.3, (500, 2))], 1).astype(np.float32)
    priors = np.concatenate(
        [rng.uniform(0.1, 0.9, (500, 2)), rng.uniform(0.05, 0.5, (500, 2))], 1
    ).astype(np.float32)
    t = boxes.encode(gt, priors)
    np.testing.assert_allclose(boxes.decode(t, priors), gt, atol=2e-6)
    # a box equal to its prior encodes to zero
    np.testing.assert_allclose(boxes.encode(boxes.cxcywh_to_xyxy(priors), priors), 0.0, atol=1e-5)
    # a wild prediction stays finite
    assert np.all(np.isfinite(boxes.decode(jnp.full((1, 4), 1e6), priors[:1])))


def test_default_boxes_layout():
    d = boxes.default_boxes((1,), (0.5,), aspect_ratios=(1.0, 4.0))
    np.testing.assert_allclose(
        d, [[0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 1.0, 0.25], [0.5, 0.5, np.sqrt(0.5), np.sqrt(0.5)]]
    )
    d = boxes.default_boxes((4, 2), (0.2, 0.5))  # k = 4 a cell, as paper D
    assert d.shape == ((16 + 4) * 4, 4)
    np.testing.assert_allclose(d[:4, :2], [[0.125, 0.125]] * 4)  # first cell's centre
    np.testing.assert_allclose(d[4, :2], [0.375, 0.125])  # row-major: next cell along x
    with pytest.raises(ValueError, match="scales"):
        boxes.default_boxes((4, 2), (0.5, 0.2))
    with pytest.raises(ValueError, match="feature_sizes"):
        boxes.default_boxes((4,), (0.2, 0.5))


def test_match_hand_case():
    priors = jnp.array(
        [
            [0.25, 0.25, 0.5, 0.5],
            [0.75, 0.25, 0.5, 0.5],
            [0.25, 0.75, 0.5, 0.5],
            [0.75, 0.75, 0.5, 0.5],
        ]
    )
    gt = jnp.array(
        [
            [0.0, 0.0, 0.5, 0.5],  # exactly prior 0
            [0.55, 0.55, 0.65, 0.65],  # tiny, inside prior 3: IoU 0.04, still gets prior 3
            [0.0, 0.5, 0.5, 1.0],  # padding (not valid) over prior 2
        ]
    )
    m = boxes.match(gt, jnp.array([2, 0, 1]), jnp.array([True, True, False]), priors)
    np.testing.assert_array_equal(m.labels, [3, 0, 0, 1])
    np.testing.assert_allclose(m.targets[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(boxes.decode(m.targets[3], priors[3]), gt[1], atol=1e-6)
    np.testing.assert_allclose(np.asarray(m.targets)[[1, 2]], 0.0)


def _nms_reference(b, s, thr, max_out, score_thr=0.0):
    """Textbook greedy NMS, one box at a time."""
    order = [i for i in np.argsort(-s, kind="stable") if s[i] > score_thr]
    kept = []
    for i in order:
        ok = True
        for j in kept:
            lo = np.maximum(b[i, :2], b[j, :2])
            hi = np.minimum(b[i, 2:], b[j, 2:])
            inter = np.prod(np.maximum(hi - lo, 0.0))
            union = np.prod(b[i, 2:] - b[i, :2]) + np.prod(b[j, 2:] - b[j, :2]) - inter
            if inter / union > thr:
                ok = False
                break
        if ok:
            kept.append(i)
    return kept[:max_out]


@pytest.mark.parametrize("thr", [0.3, 0.5, 0.7])
def test_nms_equals_a_reference(thr):
    rng = np.random.default_rng(int(thr * 10))
    centre = rng.uniform(0, 100, (120, 2))
    size = rng.uniform(5, 30, (120, 2))
    b = np.concatenate([centre - size / 2, centre + size / 2], 1).astype(np.float32)
    s = rng.uniform(0, 1, 120).astype(np.float32)
    kept = jax.jit(boxes.nms, static_argnames=("max_out",))(b, s, thr, max_out=40)
    ref = _nms_reference(b, s, thr, 40)
    got = np.asarray(kept.index)[np.asarray(kept.valid)].tolist()
    assert got == ref and len(ref) > 5
    assert np.all(np.asarray(kept.index)[~np.asarray(kept.valid)] == -1)


def test_batched_nms_keeps_classes_apart_and_drops_nan_and_low_scores():
    b = jnp.array([[0.0, 0.0, 10.0, 10.0]] * 4 + [[50.0, 50.0, 60.0, 60.0]])
    s = jnp.array([0.9, 0.8, 0.7, jnp.nan, 0.05])
    c = jnp.array([0, 1, 0, 1, 0])
    kept = boxes.batched_nms(b, s, c, 0.5, max_out=5, score_threshold=0.1)
    # box 2 is suppressed by box 0 (same class), box 1 is kept (other class), NaN and the
    # low-scoring box are dropped
    np.testing.assert_array_equal(kept.index, [0, 1, -1, -1, -1])
    # vmapped over a batch of images
    kb = jax.vmap(lambda b, s, c: boxes.batched_nms(b, s, c, 0.5, max_out=3))(
        jnp.stack([b, b]), jnp.stack([s, s[::-1]]), jnp.stack([c, c])
    )
    assert kb.index.shape == (2, 3)
