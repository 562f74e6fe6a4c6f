"""YOLO grid detector: slot assignment on hand cases, the loss against a NumPy computation,
decoding of constructed predictions, eq. 16's class weights, anchor clustering, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.learning import yolo

ANCHORS = np.array([[[0.5, 0.5]], [[0.1, 0.1]]], np.float32)  # coarse head, fine head


def _spec(**kw):
    model = yolo.YOLO(num_classes=2, anchors_per_cell=1, head_strides=(16, 8), width=4)
    return yolo.YOLOSpec(model, 32, ANCHORS, **kw)  # grids 2 x 2 and 4 x 4: 4 + 16 slots


def _gt(*boxes_labels):
    b = np.zeros((1, 3, 4), np.float32)
    lab, v = np.zeros((1, 3), np.int32), np.zeros((1, 3), bool)
    for k, (box, label) in enumerate(boxes_labels):
        b[0, k], lab[0, k], v[0, k] = box, label, True
    return jnp.asarray(b), jnp.asarray(lab), jnp.asarray(v)


def test_objects_go_to_the_anchor_and_cell_that_fit_them():
    spec = _spec()
    big = [0.1, 0.4, 0.5, 0.8]  # centre (0.3, 0.6), 0.4 x 0.4 -> coarse head, col 0, row 1
    small = [0.84, 0.05, 0.96, 0.15]  # centre (0.9, 0.1), 0.12 x 0.1 -> fine head, col 3, row 0
    t = spec.assign(*_gt((big, 1), (small, 0)))
    pos = np.asarray(t.positive[0])
    assert np.flatnonzero(pos).tolist() == [2, 4 + 3]
    np.testing.assert_allclose(t.txy[0, 2], [0.6, 0.2], atol=1e-6)
    np.testing.assert_allclose(t.twh[0, 2], np.log([0.8, 0.8]), atol=1e-6)
    np.testing.assert_allclose(t.txy[0, 7], [0.6, 0.4], atol=1e-5)
    np.testing.assert_allclose(t.twh[0, 7], np.log([1.2, 1.0]), atol=1e-5)
    assert int(t.label[0, 2]) == 1 and int(t.label[0, 7]) == 0
    np.testing.assert_allclose(t.box_scale[0, 2], 2 - 0.16, atol=1e-6)
    # two objects in one slot: the larger keeps it
    bigger = [0.05, 0.35, 0.5, 0.9]
    t2 = spec.assign(*_gt((big, 1), (bigger, 0)))
    assert np.flatnonzero(np.asarray(t2.positive[0])).tolist() == [2]
    assert int(t2.label[0, 2]) == 0


def test_match_ratio_adds_every_anchor_within_the_ratio():
    mid = [0.3, 0.3, 0.5, 0.5]  # centre (0.4, 0.4), 0.2 x 0.2: best anchor 0.1 (fine head)
    one = _spec().assign(*_gt((mid, 1)))
    assert np.flatnonzero(np.asarray(one.positive[0])).tolist() == [4 + 1 * 4 + 1]
    # within a factor 3 of both anchors (0.5 / 0.2 = 2.5, 0.2 / 0.1 = 2): coarse cell (0, 0) too
    both = _spec(match_ratio=3.0).assign(*_gt((mid, 1)))
    assert np.flatnonzero(np.asarray(both.positive[0])).tolist() == [0, 4 + 1 * 4 + 1]
    np.testing.assert_allclose(both.txy[0, 0], [0.8, 0.8], atol=1e-6)
    np.testing.assert_allclose(both.twh[0, 0], np.log([0.4, 0.4]), atol=1e-6)
    # a ratio of 2.2 takes the fine anchor (2.0) and not the coarse one (2.5)
    fine = _spec(match_ratio=2.2).assign(*_gt((mid, 1)))
    assert np.flatnonzero(np.asarray(fine.positive[0])).tolist() == [4 + 1 * 4 + 1]
    with pytest.raises(ValueError, match="match_ratio"):
        _spec(match_ratio=1.0)


def _np_loss(raw, t, lam, ignore_iou, spec):
    sig = 1 / (1 + np.exp(-raw))
    sl = spec.slots
    cx, cy = (sl.col + sig[..., 0]) / sl.grid, (sl.row + sig[..., 1]) / sl.grid
    w, h = sl.anchor_wh[:, 0] * np.exp(raw[..., 2]), sl.anchor_wh[:, 1] * np.exp(raw[..., 3])
    total = 0.0
    for p in range(raw.shape[1]):
        z = raw[0, p, 4]
        if t.positive[0, p]:
            total += np.log(1 + np.exp(-z))
            err = ((sig[0, p, :2] - t.txy[0, p]) ** 2).sum() + (
                (raw[0, p, 2:4] - t.twh[0, p]) ** 2
            ).sum()
            total += t.box_scale[0, p] * err
            logits = raw[0, p, 5:]
            logp = logits - np.log(np.exp(logits).sum())
            total += -lam[t.label[0, p]] * logp[t.label[0, p]]
        else:
            box = np.array(
                [
                    cx[0, p] - w[0, p] / 2,
                    cy[0, p] - h[0, p] / 2,
                    cx[0, p] + w[0, p] / 2,
                    cy[0, p] + h[0, p] / 2,
                ]
            )
            best = 0.0
            for g, ok in zip(t.gt_boxes[0], t.gt_valid[0], strict=True):
                if ok:
                    iw = max(0, min(box[2], g[2]) - max(box[0], g[0]))
                    ih = max(0, min(box[3], g[3]) - max(box[1], g[1]))
                    inter = iw * ih
                    best = max(
                        best,
                        inter
                        / (
                            (box[2] - box[0]) * (box[3] - box[1])
                            + (g[2] - g[0]) * (g[3] - g[1])
                            - inter
                        ),
                    )
            if best <= ignore_iou:
                total += np.log(1 + np.exp(z))
    return total


def test_loss_equals_a_numpy_computation():
    lam = np.array([0.5, 2.0], np.float32)
    spec = _spec(class_weights=lam)
    t = spec.assign(*_gt(([0.1, 0.4, 0.5, 0.8], 1), ([0.84, 0.05, 0.96, 0.15], 0)))
    raw = np.random.default_rng(0).normal(size=(1, 20, 7)).astype(np.float32)
    raw[0, 3, :4] = [0.0, 0.0, -0.2, -0.2]  # a slot predicting near the big object: ignored
    t_np = jax.tree.map(np.asarray, t)
    want = _np_loss(raw.astype(np.float64), t_np, lam, 0.5, spec)
    got = spec.loss(jnp.asarray(raw), t)
    assert float(got.total) == pytest.approx(want, rel=1e-5)
    assert int(got.positives) == 2
    # the ignore rule took effect: without it the loss is larger
    assert float(_spec(class_weights=lam, ignore_iou=1.0).loss(jnp.asarray(raw), t).total) > want


def test_decoding_recovers_constructed_boxes():
    spec = _spec()
    big = np.array([0.1, 0.4, 0.5, 0.8])
    t = spec.assign(*_gt((big, 1)))
    raw = np.zeros((1, 20, 7), np.float32)
    raw[..., 4] = -8.0  # nothing, except:
    txy = np.asarray(t.txy[0, 2])
    raw[0, 2, :2] = np.log(txy / (1 - txy))
    raw[0, 2, 2:4] = np.asarray(t.twh[0, 2])
    raw[0, 2, 4], raw[0, 2, 6] = 8.0, 8.0
    det = spec.decode(jnp.asarray(raw), score_threshold=0.5)
    assert int(det.valid[0].sum()) == 1 and int(det.classes[0, 0]) == 1
    np.testing.assert_allclose(det.boxes[0, 0], big, atol=1e-5)
    assert float(det.scores[0, 0]) > 0.99


def test_class_weights_are_eq_16():
    labels = np.array([[0, 0, 0, 1, 2], [1, 9, 9, 9, 9]])
    valid = np.array([[1, 1, 1, 1, 0], [1, 0, 0, 0, 0]], bool)  # classes 0: 3, 1: 2, 2: none
    lam = yolo.class_weights(labels, valid, 3)
    np.testing.assert_allclose(lam, [5 / (3 * 3), 5 / (3 * 2), 0.0], rtol=1e-6)


def test_anchor_clustering_finds_the_box_shapes():
    rng = np.random.default_rng(0)
    shapes = np.array([[0.05, 0.05], [0.1, 0.3], [0.4, 0.2], [0.5, 0.5]])
    wh = np.concatenate([s * rng.uniform(0.97, 1.03, (50, 2)) for s in shapes])
    anchors = yolo.anchor_shapes(wh, heads=2, per_head=2)
    assert anchors.shape == (2, 2, 2)
    np.testing.assert_allclose(anchors.reshape(4, 2), shapes[::-1], rtol=0.03)


def test_model_output_and_bad_input():
    spec = _spec()
    x = jnp.zeros((2, 32, 32, 3))
    # jitted: flax's eager init and apply take longer than compiling them
    variables = jax.jit(spec.model.init)(jax.random.key(0), x)
    raw = jax.jit(spec.model.apply)(variables, x)
    assert raw.shape == (2, 20, 7)
    np.testing.assert_allclose(jax.nn.sigmoid(raw[..., 4]), 0.01, rtol=0.3)  # the prior
    with pytest.raises(ValueError, match="anchors_wh"):
        yolo.YOLOSpec(spec.model, 32, ANCHORS[:1])
    with pytest.raises(ValueError, match="class_weights"):
        _spec(class_weights=np.ones(3))
    with pytest.raises(ValueError, match="head_strides"):
        bad = yolo.YOLO(num_classes=2, head_strides=(8, 16))
        jax.eval_shape(bad.init, jax.random.key(0), x)
    with pytest.raises(ValueError, match="wh must be"):
        yolo.anchor_shapes(np.ones((3, 2)), heads=2, per_head=2)
