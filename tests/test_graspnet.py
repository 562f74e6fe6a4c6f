"""Paper B's GraspNet, the GG-CNN-style network, their training and the top views they see:
eq. 4-1 on hand cases, layer-by-layer parameter counts, the augmentation against image
moments, the views against MuJoCo's segmentation, a tiny training run against chance."""

import mujoco
import numpy as np
import pytest

jax = pytest.importorskip("jax")
import jax.numpy as jnp  # noqa: E402

from jaxgrasp.learning import graspnet as N  # noqa: E402
from jaxgrasp.sim import demo_scripts as D  # noqa: E402
from jaxgrasp.sim import grasp_views as V  # noqa: E402
from jaxgrasp.sim.grasp_trials import TrialObject  # noqa: E402


def _conv(k, cin, cout):
    return k * k * cin * cout + cout


def test_phi_decoding_hand_cases():
    o = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [3.0, 3.0]])
    want = [0.0, np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 8]  # eq. 4-1: 1/2 atan2(O2, O1)
    np.testing.assert_allclose(N.grasp_angle(o), want, atol=1e-7)
    phi = np.linspace(-1.5, 1.5, 7)
    np.testing.assert_allclose(N.grasp_angle(N.angle_code(phi)), phi, atol=1e-6)
    # a grasp and its half turn are the same grasp: one code
    np.testing.assert_allclose(N.angle_code(0.3), N.angle_code(0.3 + np.pi), atol=1e-6)


def test_graspnet_shapes_ranges_and_size():
    model = N.GraspNet()
    params = model.init(jax.random.key(0), jnp.zeros((1, 64, 64, 3), jnp.uint8))["params"]
    want = (_conv(5, 3, 8) + _conv(5, 8, 8) + _conv(5, 8, 16) + _conv(5, 16, 16)
            + 16 * 32 + 32 + 32 * 3 + 3)  # fmt: skip
    assert N.parameter_count(params) == want
    crops = np.random.default_rng(0).integers(0, 256, (2, 5, 64, 64, 3), dtype=np.uint8)
    choice = N.graspnet_choose(model, params, crops)
    assert choice.index.shape == (2,) and np.all((choice.index >= 0) & (choice.index < 5))
    assert np.all((choice.quality >= 0) & (choice.quality <= 1))
    assert np.all(np.abs(choice.angle) <= np.pi / 2 + 1e-6)
    with pytest.raises(ValueError, match="crops"):
        N.graspnet_choose(model, params, crops.astype(np.float32))
    with pytest.raises(ValueError, match="crops"):
        N.graspnet_choose(model, params, crops[0])


def test_ggcnn_shapes_and_size():
    model = N.GGCNN()
    params = model.init(jax.random.key(0), jnp.zeros((1, 96, 96, 3), jnp.uint8))["params"]
    down = _conv(9, 3, 32) + _conv(5, 32, 16) + _conv(3, 16, 8)
    up = _conv(2, 8, 8 * 4) + _conv(3, 8, 16 * 4) + _conv(3, 16, 32 * 9)  # sub-pixel
    assert N.parameter_count(params) == down + up + 4 * _conv(2, 32, 1)
    maps = model.apply({"params": params}, jnp.zeros((2, 96, 96, 3), jnp.uint8))
    assert all(m.shape == (2, 96, 96) for m in maps)
    choice = N.ggcnn_choose(model, params, np.zeros((2, 96, 96, 3), np.uint8))
    assert choice.pixel.shape == (2, 2) and np.all((choice.pixel >= 0) & (choice.pixel < 96))


def _bar(theta, S=33):
    jj, ii = np.meshgrid(np.arange(S), np.arange(S))
    x, y = jj - S // 2, S // 2 - ii  # the views' convention: rows grow downwards, y upwards
    on = (np.abs(-np.sin(theta) * x + np.cos(theta) * y) < 1.5) & (x**2 + y**2 < 200)
    return np.repeat((on * 255).astype(np.uint8)[..., None], 3, -1), x, y


def _orientation(mask, x, y):
    w = mask.astype(float)
    mx, my = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
    mu11 = (w * (x - mx) * (y - my)).sum()
    return 0.5 * np.arctan2(2 * mu11, (w * (x - mx) ** 2).sum() - (w * (y - my) ** 2).sum())


@pytest.mark.parametrize("k", [0, 1, 2, 3])
@pytest.mark.parametrize("flip", [False, True])
def test_turns_and_mirrors_move_the_angle_with_the_image(k, flip):
    img, x, y = _bar(0.3)
    out = np.asarray(N._dihedral(jnp.asarray(img[None]), jnp.array([k]), jnp.array([flip])))
    got = _orientation(out[0, ..., 0] > 0, x, y)  # image moments: an independent oracle
    want = float(N._turned_angle(jnp.array([0.3]), jnp.array([k]), jnp.array([flip]))[0])
    assert abs((got - want + np.pi / 2) % np.pi - np.pi / 2) < 0.01


@pytest.mark.parametrize("k,flip", [(1, False), (2, True), (3, True)])
def test_turned_target_maps_equal_maps_drawn_turned(k, flip):
    S, theta, pix = 24, 0.4, np.array([15.0, 6.0])
    maps = N.grasp_maps(S, pix[None, None], [[theta]], [[True]], [[0.05]])
    images = np.zeros((1, S, S, 3), np.uint8)
    t = N._turned_maps(N.GraspMaps(images, *maps), jnp.array([k]), jnp.array([flip]))
    # the pixel and the angle turned by hand: rows down, y up, rot90 counter-clockwise
    c = (S - 1) / 2
    x, y = pix[0] - c, c - pix[1]
    for _ in range(k):
        x, y = -y, x
    if flip:
        x = -x
    a = theta + k * np.pi / 2
    a = np.pi - a if flip else a
    want = N.grasp_maps(S, np.array([[[x + c, c - y]]]), [[a]], [[True]], [[0.05]])
    for got, w in zip(t[1:], want, strict=True):
        np.testing.assert_allclose(np.asarray(got)[0], w[0], atol=1e-6)


def test_angle_loss_takes_the_nearest_good_angle():
    out = N.GraspNetOutput(jnp.zeros(1), N.angle_code(jnp.array([0.1])))
    angles = jnp.array([[0.1 + np.pi, 1.0]])  # the first is the same grasp as 0.1
    q = jnp.array([0.5])
    bce = float(_bce(0.0, 0.5))
    both = N.graspnet_loss(out, q, angles, jnp.array([[True, True]]), 1.0)
    np.testing.assert_allclose(both, bce, atol=1e-6)
    second = N.graspnet_loss(out, q, angles, jnp.array([[False, True]]), 1.0)
    d = np.sum((np.asarray(N.angle_code(0.1)) - np.asarray(N.angle_code(1.0))) ** 2)
    np.testing.assert_allclose(second, bce + d, atol=1e-6)
    none = N.graspnet_loss(out, q, angles, jnp.array([[False, False]]), 1.0)
    np.testing.assert_allclose(none, bce, atol=1e-6)


def _bce(logit, label):
    p = 1 / (1 + np.exp(-logit))
    return -(label * np.log(p) + (1 - label) * np.log(1 - p))


def test_tiny_training_beats_chance(tmp_path):
    """Bars at random angles (Q = 1: close across the bar) and blank crops (Q = 0)."""
    rng = np.random.default_rng(0)
    n = 256
    theta = rng.uniform(-np.pi / 2, np.pi / 2, n)
    crops = np.stack([_bar(t, 32)[0] for t in theta])
    blank = np.zeros_like(crops[: n // 2])
    samples = N.GraspSamples(
        np.concatenate([crops, blank]),
        np.r_[np.ones(n), np.zeros(n // 2)].astype(np.float32),
        np.r_[theta + np.pi / 2, np.zeros(n // 2)][:, None].astype(np.float32),
        np.r_[np.ones(n, bool), np.zeros(n // 2, bool)][:, None],
    )
    s = N.GraspTrainSettings(steps=300, batch_size=32, learning_rate=5e-3, checkpoint_every=100)
    model = N.GraspNet()
    params, losses = N.train_graspnet(model, s, samples, seed=0, progress=False)
    assert losses[-20:].mean() < 0.5 * losses[:20].mean()
    test_theta = rng.uniform(-np.pi / 2, np.pi / 2, 64)
    test = np.stack([_bar(t, 32)[0] for t in test_theta])
    choice = N.graspnet_choose(model, params, np.concatenate([test, np.zeros_like(test)])[:, None])
    err = np.abs((np.asarray(choice.angle[:64]) - test_theta - np.pi / 2 + np.pi / 2) % np.pi
                 - np.pi / 2)  # fmt: skip
    assert np.median(np.degrees(err)) < 20  # chance: 45 deg
    assert np.asarray(choice.quality[:64]).min() > np.asarray(choice.quality[64:]).max()
    # saved and loaded, the same choices; a corrupt file is refused by name
    N.save(tmp_path / "net", model, params, side_px=32)
    back = N.load(tmp_path / "net")
    again = N.graspnet_choose(back.model, back.params, test[:, None])
    np.testing.assert_allclose(again.angle, choice.angle[:64], atol=1e-6)
    (tmp_path / "net" / "params.msgpack").write_bytes(b"\x00 not msgpack")
    with pytest.raises(ValueError, match="params.msgpack"):
        N.load(tmp_path / "net")


def test_bad_training_input_is_named():
    crops = np.zeros((4, 32, 32, 3), np.uint8)
    good = N.GraspSamples(crops, np.zeros(4, np.float32), np.zeros((4, 1)), np.zeros((4, 1), bool))
    with pytest.raises(ValueError, match="quality"):
        N.check_samples(good._replace(quality=np.full(4, 2.0)))
    with pytest.raises(ValueError, match="angles"):
        N.check_samples(good._replace(angles=np.full((4, 1), np.nan)))
    with pytest.raises(ValueError, match="crops"):
        N.check_samples(good._replace(crops=crops[:0]))
    with pytest.raises(ValueError, match="group"):
        N.GraspTrainSettings(group="any")


# ------------------------------------------------------------------------------ the views


@pytest.fixture(scope="module")
def views():
    objs = [TrialObject("box", (0.03, 0.012, 0.015)), TrialObject("prism", (0.035, 0.015), 3)]
    v = V.GraspViews(objs, side_px=96, metres_per_px=0.002)
    yield v
    v.close()


def test_view_pixels_against_mujoco_segmentation(views):
    rng = np.random.default_rng(0)
    pose, centre = np.array([0.03, -0.02, 0.5]), np.array([0.01, 0.0])
    views.view(0, pose, centre, rng)
    seg = mujoco.Renderer(views.model, 96, 96)
    seg.enable_segmentation_rendering()
    seg.update_scene(views.data, camera="top")
    ids = seg.render()[..., 0]
    seg.close()
    geom = mujoco.mj_name2id(views.model, mujoco.mjtObj.mjOBJ_GEOM, "object0")
    ii, jj = np.nonzero(ids == geom)
    want = V.pixel_of(pose[:2], centre, 96, 0.002)
    np.testing.assert_allclose([jj.mean(), ii.mean()], want, atol=0.3)
    assert abs(len(ii) - 0.06 * 0.024 / 0.002**2) < 0.05 * len(ii)  # the box's top, in px
    x, y = jj - jj.mean(), -(ii - ii.mean())
    assert abs(_orientation(np.ones_like(x), x, y) - 0.5) < np.radians(1.5)
    np.testing.assert_allclose(V.point_of(want, centre, 96, 0.002), pose[:2], atol=1e-12)


def test_crops_cut_where_asked_and_refuse_what_does_not_fit(views):
    v = np.arange(2 * 96 * 96 * 3, dtype=np.int64).reshape(2, 96, 96, 3).astype(np.uint8)
    off = np.array([[[0, 0], [5, -3]], [[-10, 4], [0, 0]]])
    c = V.crops(v, off, 32)
    assert c.shape == (2, 2, 32, 32, 3)
    np.testing.assert_array_equal(c[0, 1], v[0, 29:61, 37:69])  # 5 px right, 3 px up
    np.testing.assert_array_equal(c[1, 0], v[1, 36:68, 22:54])
    with pytest.raises(ValueError, match="fit"):
        V.crops(v, np.full((2, 1, 2), 40), 32)
    with pytest.raises(ValueError, match="object_pose"):
        views.view(0, [0.0, np.nan, 0.0], [0.0, 0.0], np.random.default_rng(0))
    with pytest.raises(ValueError, match="k must"):
        views.view(2, [0.0, 0.0, 0.0], [0.0, 0.0], np.random.default_rng(0))


def test_demonstrated_grasps_close_across_the_narrow_side():
    rng = np.random.default_rng(1)
    rect, square = D.PAPER_B_OBJECTS[1], D.PAPER_B_OBJECTS[3]
    g = D.demonstrated_grasps(rng, 0, rect, 50)
    # the closing direction is the object's short axis (its y), modulo a half turn
    d = (g.closing_yaw - (g.object_pose[:, 2] + np.pi / 2) + np.pi / 2) % np.pi - np.pi / 2
    assert np.all(np.abs(np.degrees(d)) < 16)  # 4 deg scatter
    assert np.all(np.linalg.norm(g.centre - g.object_pose[:, :2], axis=1) < 0.015)
    s = D.demonstrated_grasps(rng, 2, square, 50)
    d = (s.closing_yaw - s.object_pose[:, 2] + np.pi / 4) % (np.pi / 2) - np.pi / 4
    assert np.all(np.abs(np.degrees(d)) < 16)  # across a pair of faces
    assert np.all(np.abs(np.degrees(s.closing_yaw)) < 45 + 16)  # the smaller wrist turn
    with pytest.raises(ValueError, match="demonstrator"):
        D.demonstrated_grasps(rng, 5, rect, 1)
