"""Salient-object segmentation (paper C): IoU on constructed masks, the ROI, paper C's
augmentation keeping masks aligned, training that raises IoU, resume, saved segmenters, bad
input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.experiments import salient_segmenter
from jaxgrasp.learning import augment, salient, u2net
from jaxgrasp.perception import mask_iou, square_roi
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()

TINY = u2net.U2Net(mid=4, out=8)  # the U2NETP form at a sixteenth of its widths: fast to compile


def test_iou_of_constructed_masks():
    a = np.zeros((20, 20), bool)
    b = np.zeros((20, 20), bool)
    a[0:10, 0:10] = True  # 100 px
    b[5:15, 0:10] = True  # 100 px, 50 shared
    assert mask_iou(a, b) == pytest.approx(50 / 150)
    assert mask_iou(a, a) == 1.0 and mask_iou(a, ~a) == 0.0
    assert mask_iou(np.zeros((3, 3)), np.zeros((3, 3))) == 1.0
    with pytest.raises(ValueError, match="same shape"):
        mask_iou(a, b[:5])


def test_square_roi_stays_in_the_frame():
    assert square_roi((100, 100, 40, 20), (640, 480), scale=1.5) == (90, 80, 60)
    x0, y0, s = square_roi((620, 470, 40, 30), (640, 480), scale=1.5)  # past the corner
    assert s == 60 and x0 + s == 640 and y0 + s == 480
    assert square_roi((0, 0, 600, 600), (640, 480))[2] == 480  # no larger than the frame
    for box, match in [
        ((700, 10, 5, 5), "outside"),
        ((1, 1, 0, 5), "w, h > 0"),
        ((1, 2), "box must be"),
    ]:
        with pytest.raises(ValueError, match=match):
            square_roi(box, (640, 480))


def _discs(n: int, side: int, seed: int):
    """Crops of one bright or dark disc or ellipse (the salient object) on a noisy ground."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:side, :side]
    images, masks = [], []
    for _ in range(n):
        c = rng.uniform(0.35, 0.65, 2) * side
        ax = rng.uniform(0.15, 0.3, 2) * side
        m = ((xx - c[0]) / ax[0]) ** 2 + ((yy - c[1]) / ax[1]) ** 2 <= 1
        ground = rng.uniform(60, 190) + rng.normal(0, 12, (side, side, 3))
        obj = rng.choice([rng.uniform(0, 40), rng.uniform(215, 255)]) + rng.normal(0, 8, 3)
        im = np.where(m[..., None], obj, ground)
        images.append(np.clip(im, 0, 255).astype(np.uint8))
        masks.append(m)
    return np.stack(images), np.stack(masks)


GEOMETRIC_ONLY = dict(
    rgb_shift_probability=0.0,
    blur_probability=0.0,
    brightness_probability=0.0,
    contrast_probability=0.0,
    saturation_probability=0.0,
)


def test_augmentation_moves_masks_with_their_images():
    images, masks = _discs(16, 64, 0)
    # the image carries its own mask in the red channel: wherever the geometry moves the image,
    # the mask must follow
    x = jnp.asarray(images, jnp.float32) / 255.0
    x = x.at[..., 0].set(jnp.asarray(masks, jnp.float32))
    aug = augment.MaskAugment(
        flip_horizontal=0.5,
        flip_vertical=0.5,
        scale_probability=1.0,
        rotate_probability=1.0,
        **GEOMETRIC_ONLY,
    )
    out_x, out_m = aug(jax.random.key(1), x, jnp.asarray(masks, jnp.float32))
    agree = np.mean((np.asarray(out_x[..., 0]) > 0.5) == (np.asarray(out_m) > 0.5))
    assert agree > 0.995
    assert not np.array_equal(np.asarray(out_m) > 0.5, masks)  # it did move them
    assert set(np.unique(np.asarray(out_m))) <= {0.0, 1.0}


def test_augmentation_flip_and_zoom_against_closed_forms():
    images, masks = _discs(4, 64, 1)
    x, m = jnp.asarray(images, jnp.float32) / 255.0, jnp.asarray(masks, jnp.float32)
    flip = augment.MaskAugment(
        flip_horizontal=1.0,
        flip_vertical=0.0,
        scale_probability=0.0,
        rotate_probability=0.0,
        **GEOMETRIC_ONLY,
    )
    fx, fm = flip(jax.random.key(0), x, m)
    np.testing.assert_array_equal(np.asarray(fm), masks[:, :, ::-1].astype(np.float32))
    np.testing.assert_allclose(np.asarray(fx), np.asarray(x)[:, :, ::-1], atol=1e-6)
    zoom = augment.MaskAugment(
        flip_horizontal=0.0,
        flip_vertical=0.0,
        scale=(1.2, 1.2),
        scale_probability=1.0,
        rotate_probability=0.0,
        **GEOMETRIC_ONLY,
    )
    _, zm = zoom(jax.random.key(0), x, m)
    ratio = np.asarray(zm).sum((1, 2)) / masks.sum((1, 2))  # a zoom by 1.2 scales areas by 1.44
    np.testing.assert_allclose(ratio, 1.44, rtol=0.05)


def test_augmentation_photometric_ranges_and_bad_settings():
    images, masks = _discs(8, 32, 2)
    x, m = jnp.asarray(images, jnp.float32) / 255.0, jnp.asarray(masks, jnp.float32)
    out_x, out_m = augment.MaskAugment()(jax.random.key(3), x, m)
    assert out_x.shape == x.shape and out_m.shape == m.shape
    assert float(out_x.min()) >= 0.0 and float(out_x.max()) <= 1.0
    with pytest.raises(ValueError, match="flip_vertical"):
        augment.MaskAugment(flip_vertical=1.5)
    with pytest.raises(ValueError, match="scale"):
        augment.MaskAugment(scale=(1.2, 1.0))


def _mean_iou(seg: salient_segmenter.SalientSegmenter, images, masks) -> float:
    p = seg.probabilities(images) > 0.5
    return float(np.mean([mask_iou(a, b) for a, b in zip(p, masks, strict=True)]))


def _rendered(seeds, side: int):
    import jaxgrasp as jg
    from jaxgrasp.sim import salient_data, scene

    cam = jg.perception.PinholeCamera.from_dfov(640, 480, 55.0)
    T_fc = np.eye(4)
    T_fc[2, 3] = 0.05
    table = scene.Table((0.42, 0.0), (0.45, 0.6), -0.4)
    r = salient_data.SalientRenderer("generic", jg.robots.load("prbt6"), cam, T_fc, table)
    try:
        return r.render_set(seeds, side)
    finally:
        r.close()


@pytest.mark.slow
@pytest.mark.skipif(not EGL_OK, reason=EGL_WHY)
def test_tiny_training_on_renders_raises_iou_and_a_killed_run_resumes(tmp_path):
    train, test = _rendered(range(12), 32), _rendered(range(100, 106), 32)
    assert len(train.images) >= 24 and len(test.images) >= 10
    # the crops' masks are MuJoCo's segmentation of each one's object
    i = 0
    x0, y0, side, _ = train.roi[i]
    full = train.full_mask(i)[y0 : y0 + side, x0 : x0 + side]
    assert abs(full.mean() - train.masks[i].mean()) < 0.05
    s = salient.SalientSettings(
        steps=60,
        batch_size=8,
        learning_rate=1e-2,
        checkpoint_every=20,
        augment=augment.MaskAugment(),
    )
    trainer = salient.SalientTrainer(TINY, s)
    before = salient_segmenter.SalientSegmenter(TINY, trainer.init_variables(0, 32), 32)
    variables, losses = trainer.fit(0, train.images, train.masks, progress=False)
    after = salient_segmenter.SalientSegmenter(TINY, variables, 32)
    iou0 = _mean_iou(before, test.images, test.masks)
    iou1 = _mean_iou(after, test.images, test.masks)
    assert iou1 > iou0 + 0.2 and iou1 > 0.5, (iou0, iou1)
    assert losses[-5:].mean() < losses[:5].mean()

    class Killed(Exception):
        pass

    def kill(step):
        if step == 40:
            raise Killed

    with pytest.raises(Killed):
        trainer.fit(
            0,
            train.images,
            train.masks,
            checkpoint_dir=tmp_path / "ck",
            progress=False,
            on_step_end=kill,
        )
    resumed, losses_r = trainer.fit(
        0, train.images, train.masks, checkpoint_dir=tmp_path / "ck", progress=False
    )
    for a, b in zip(jax.tree.leaves(variables), jax.tree.leaves(resumed), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(losses, losses_r)

    # saved and loaded: the same maps; a frame's ROI is segmented and post-processed
    salient_segmenter.save(tmp_path / "seg", after)
    loaded = salient_segmenter.load(tmp_path / "seg")
    np.testing.assert_allclose(
        loaded.probabilities(test.images), after.probabilities(test.images), atol=1e-6
    )
    k = 0
    ys, xs = np.nonzero(test.full_mask(k))
    box = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
    r = loaded.segment(test.frames[test.frame[k]], box)
    x0, y0, side = r.roi
    assert r.mask.shape == (480, 640) and r.probability.shape == (32, 32)
    outside = np.ones((480, 640), bool)
    outside[y0 : y0 + side, x0 : x0 + side] = False
    assert not r.mask[outside].any()  # nothing outside the ROI


def test_bad_input_names_the_argument(tmp_path):
    seg = salient_segmenter.SalientSegmenter(
        TINY, jax.eval_shape(TINY.init, jax.random.key(0), jnp.zeros((1, 32, 32, 3))), 32
    )
    with pytest.raises(ValueError, match="rgb"):
        seg.segment(np.zeros((0, 0, 3), np.float32), (0, 0, 5, 5))
    with pytest.raises(ValueError, match="box"):
        seg.segment(np.zeros((40, 40, 3), np.uint8), (100, 100, 5, 5))
    with pytest.raises(ValueError, match="crops"):
        seg.probabilities(np.zeros((1, 16, 16, 3), np.uint8))
    with pytest.raises(ValueError, match="side"):
        salient_segmenter.SalientSegmenter(TINY, {}, 40)
    images, masks = _discs(4, 32, 5)
    trainer = salient.SalientTrainer(TINY, salient.SalientSettings(steps=1, batch_size=2))
    with pytest.raises(ValueError, match="masks"):
        trainer.fit(0, images, masks[:, :16], progress=False)
    with pytest.raises(ValueError, match="uint8"):
        trainer.fit(0, images.astype(np.float32), masks, progress=False)
    with pytest.raises(ValueError, match="steps"):
        salient.SalientSettings(steps=0)
    with pytest.raises(ValueError, match="not a saved segmenter"):
        salient_segmenter.load(tmp_path)
    (tmp_path / "segmenter.json").write_text('{"kind": "u2net", "mid": 4, "out": 8, "side": 32}')
    (tmp_path / "variables.msgpack").write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="variables.msgpack"):
        salient_segmenter.load(tmp_path)
