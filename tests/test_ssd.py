"""SSD model, loss and decoding: shapes, a hand-computed loss, a tiny training run."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxgrasp.learning import boxes, ssd


def test_loss_equals_a_hand_computation():
    # one image, four default boxes, two classes (+ background); box 0 is positive (class 2)
    logits = np.array([[[0.1, 0.2, 2.0], [1.0, 0.5, 0.0], [0.0, 2.0, 0.0], [3.0, 0.0, 0.0]]])
    offsets = np.array([[[0.1, -0.2, 0.3, 0.0], [5.0] * 4, [5.0] * 4, [5.0] * 4]])
    targets = np.zeros((1, 4, 4))
    labels = np.array([[2, 0, 0, 0]])
    out = ssd.loss(jnp.asarray(offsets), jnp.asarray(logits), jnp.asarray(labels),
                   jnp.asarray(targets))  # fmt: skip
    logp = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
    ce = -logp[0, np.arange(4), labels[0]]
    # 1 positive -> the 3 hardest negatives: all three background boxes
    assert float(out.classes) == pytest.approx(ce.sum(), rel=1e-6)
    assert float(out.boxes) == pytest.approx(0.01 + 0.04 + 0.09, rel=1e-6)
    assert int(out.positives) == 1
    # four background boxes, one positive elsewhere: only the 3 hardest negatives count
    logits2 = np.concatenate([logits, [[[0.0, 0.0, 9.0]]]], 1)
    labels2 = np.array([[2, 0, 0, 0, 0]])
    out2 = ssd.loss(jnp.asarray(np.concatenate([offsets, np.zeros((1, 1, 4))], 1)),
                    jnp.asarray(logits2), jnp.asarray(labels2), jnp.zeros((1, 5, 4)))  # fmt: skip
    logp2 = logits2 - np.log(np.exp(logits2).sum(-1, keepdims=True))
    ce2 = -logp2[0, np.arange(5), labels2[0]]
    expected = ce2[0] + np.sort(ce2[1:])[::-1][:3].sum()
    assert float(out2.classes) == pytest.approx(expected, rel=1e-6)


def test_shapes_priors_and_bad_input():
    model = ssd.SSD(num_classes=3, width=8)
    x = jnp.zeros((2, 64, 64, 3))
    # shapes only: traced, not compiled (flax's eager init alone takes seconds)
    params = jax.eval_shape(model.init, jax.random.key(0), x)
    off, logits = jax.eval_shape(model.apply, params, x)
    priors = ssd.priors_for(model, 64)
    assert off.shape == (2, priors.shape[0], 4) and logits.shape == (2, priors.shape[0], 4)
    assert priors.shape[0] == (8 * 8 + 4 * 4 + 2 * 2) * 4
    with pytest.raises(ValueError, match="images"):
        jax.eval_shape(model.apply, params, jnp.zeros((64, 64, 3)))
    spec = ssd.SSDSpec(model, 64, aspect_ratios=(1.0, 3.0, 1 / 3))
    np.testing.assert_allclose(spec.priors, priors_with(64, (1.0, 3.0, 1 / 3)), atol=1e-6)
    with pytest.raises(ValueError, match="aspect_ratios"):
        ssd.SSDSpec(model, 64, aspect_ratios=(1.0, 2.0))


def priors_with(side, ratios):
    return boxes.default_boxes((side // 8, side // 16, side // 32), (0.1, 0.25, 0.5), ratios)


def test_decoding_returns_the_confident_boxes():
    priors = jnp.asarray(boxes.default_boxes((2,), (0.4,), (1.0,)))  # 8 default boxes
    logits = jnp.zeros((1, 8, 3)).at[0, :, 0].set(5.0)  # background everywhere
    logits = logits.at[0, 3, 2].set(10.0).at[0, 4, 1].set(10.0)  # but two objects
    det = ssd.decode_detections(jnp.zeros((1, 8, 4)), logits, priors, max_out=5)
    v = np.asarray(det.valid[0])
    assert v.sum() == 2
    np.testing.assert_array_equal(sorted(np.asarray(det.classes[0])[v]), [0, 1])
    got = np.asarray(det.boxes[0])[v]
    want = np.asarray(boxes.cxcywh_to_xyxy(priors[jnp.array([3, 4])]))
    np.testing.assert_allclose(sorted(got.tolist()), sorted(want.tolist()), atol=1e-6)


@pytest.mark.slow  # 300 Adam steps: ~40 s on 2 cores
def test_a_tiny_training_run_finds_the_objects():
    """Synthetic images (a bright square and a bright bar on noise): the loss falls and the
    trained model finds both objects of a new image at IoU > 0.5."""
    rng = np.random.default_rng(0)
    side, model = 64, ssd.SSD(num_classes=2, width=8)
    priors = ssd.priors_for(model, side, scales=(0.15, 0.3, 0.6))

    def sample(n):
        imgs = rng.uniform(0.0, 0.3, (n, side, side, 3)).astype(np.float32)
        gt = np.zeros((n, 2, 4), np.float32)
        for i in range(n):
            x, y = rng.integers(4, 28, 2)
            imgs[i, y : y + 16, x : x + 16] = 0.9  # square: class 0
            gt[i, 0] = np.array([x, y, x + 16, y + 16]) / side
            x, y = rng.integers(34, 54, 2)
            imgs[i, y : y + 8, x - 30 : x] = [0.9, 0.9, 0.2]  # bar: class 1
            gt[i, 1] = np.array([x - 30, y, x, y + 8]) / side
        return imgs, gt

    labels_cls = jnp.array([0, 1])
    valid = jnp.array([True, True])
    match = jax.vmap(lambda g: boxes.match(g, labels_cls, valid, priors))
    params = jax.jit(model.init)(jax.random.key(0), jnp.zeros((1, side, side, 3)))
    opt = optax.adam(3e-3)
    state = opt.init(params["params"])

    @jax.jit
    def step(params, state, imgs, gt):
        m = match(gt)

        def f(p):
            (off, logits), upd = model.apply({**params, "params": p}, imgs, train=True,
                                             mutable=["batch_stats"])  # fmt: skip
            return ssd.loss(off, logits, m.labels, m.targets).total, upd

        (val, upd), g = jax.value_and_grad(f, has_aux=True)(params["params"])
        u, state = opt.update(g, state)
        return {"params": optax.apply_updates(params["params"], u), **upd}, state, val

    losses = []
    for _ in range(300):
        imgs, gt = sample(16)
        params, state, val = step(params, state, jnp.asarray(imgs), jnp.asarray(gt))
        losses.append(float(val))
    assert np.mean(losses[-10:]) < 0.3 * np.mean(losses[:10])
    imgs, gt = sample(4)
    off, logits = jax.jit(model.apply)(params, jnp.asarray(imgs))
    det = ssd.decode_detections(off, logits, priors, score_threshold=0.5)
    for i in range(4):
        for c in (0, 1):
            mine = np.asarray(det.valid[i]) & (np.asarray(det.classes[i]) == c)
            assert mine.any(), (i, c)
            best = np.asarray(det.boxes[i])[mine][0]
            assert float(boxes.iou(best[None], gt[i, c][None])[0, 0]) > 0.5, (i, c)
