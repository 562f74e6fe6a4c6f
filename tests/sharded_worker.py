"""Run by tests/test_sharding.py in a subprocess with 4 simulated CPU devices
(XLA_FLAGS=--xla_force_host_platform_device_count=4 must be set before JAX starts): each check
compares a batched entry point given inputs sharded along the batch with the same call on one
device, and the outputs' shardings. ``python tests/sharded_worker.py CHECK [CHECK ...]``;
prints one line per check and exits non-zero on the first failure."""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg
from jaxgrasp import sharding

N_DEVICES = 4


def _one_device(tree):
    return jax.device_put(tree, jax.devices()[0])


def _is_batch_sharded(a, mesh) -> bool:
    return a.sharding.is_equivalent_to(sharding.batch_sharding(mesh), a.ndim)


def _assert_close(name, sharded, single, atol):
    for a, b in zip(jax.tree.leaves(sharded), jax.tree.leaves(single), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, f"{name}: shapes {a.shape} != {b.shape}"
        if a.dtype == bool or atol == 0:
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            np.testing.assert_allclose(a, b, atol=atol, rtol=0, err_msg=name)


def check_helpers(mesh):
    q = jnp.arange(10 * 3, dtype=jnp.float32).reshape(10, 3)
    s = sharding.shard_batch({"q": q, "w": jnp.arange(10.0)}, mesh)
    assert s["q"].shape == (12, 3) and s["w"].shape == (12,)
    assert _is_batch_sharded(s["q"], mesh)
    # the padding repeats the last row; unpad cuts it off
    np.testing.assert_array_equal(np.asarray(s["q"][10:]), np.repeat(np.asarray(q[-1:]), 2, 0))
    np.testing.assert_array_equal(np.asarray(sharding.unpad(s, 10)["q"]), np.asarray(q))
    assert sharding.padded_size(8, mesh) == 8 and sharding.padded_size(9, mesh) == 12
    for bad, match in (({"a": jnp.zeros(3), "b": jnp.zeros(4)}, "leading"), ({}, "at least")):
        try:
            sharding.shard_batch(bad, mesh)
        except ValueError as e:
            assert match in str(e), e
        else:
            raise AssertionError("shard_batch accepted a bad tree")


def check_kinematics(mesh):
    chain = jg.robots.load("fanuc_m10ia")
    for n in (64, 10):  # divisible by the devices, and not (padded, cut back)
        q = jax.random.uniform(jax.random.key(n), (n, chain.n_joints), minval=-1.5, maxval=1.5)
        qs = sharding.shard_batch(q, mesh)
        for name, f in (("fk", jg.fk), ("jacobian", jg.jacobian)):
            out = f(chain, qs)
            assert _is_batch_sharded(out, mesh), f"{name}: {out.sharding}"
            _assert_close(name, sharding.unpad(out, n), f(chain, _one_device(q)), atol=0)


def check_ik(mesh):
    chain = jg.robots.load("fanuc_m10ia")
    n = 10  # uneven: padded to 12, cut back (each batch shape is a compile of the solver)
    q = jax.random.uniform(jax.random.key(n), (n, chain.n_joints), minval=-1.5, maxval=1.5)
    T = jg.fk(chain, q)
    key = jax.random.key(1)
    r = jg.ik(chain, sharding.shard_batch(T, mesh), key=key)
    assert _is_batch_sharded(r.q, mesh) and _is_batch_sharded(r.success, mesh)
    r1 = jg.ik(chain, _one_device(T), key=key)
    r = sharding.unpad(r, n)
    np.testing.assert_array_equal(np.asarray(r.success), np.asarray(r1.success))
    _assert_close("ik q", r.q, r1.q, atol=1e-5)
    assert np.asarray(r.success).mean() > 0.9


def check_ik_mlp(mesh):
    from jaxgrasp.learning import ik_mlp

    chain = jg.robots.load("edo")
    task = ik_mlp.make_task(chain, fixed_joints={3: 0.0, 5: 0.0})  # paper D's task
    model = ik_mlp.IKMLP(n_out=len(task.predicted), depth=2, width=16)
    n = 10
    _, X, o, _ = ik_mlp.sample_poses(task, jax.random.key(0), n)
    params = model.init(jax.random.key(1), ik_mlp.normalise_input(task, X[:1], o[:1]))
    Xs, os_ = sharding.shard_batch((X, o), mesh)
    q = ik_mlp.predict_q(model, params, task, Xs, os_)
    assert _is_batch_sharded(q, mesh)
    _assert_close("predict_q", sharding.unpad(q, n), ik_mlp.predict_q(model, params, task, X, o), 0)
    r = ik_mlp.refine(model, params, task, Xs, os_, steps=3)
    assert _is_batch_sharded(r.q, mesh)
    r1 = ik_mlp.refine(model, params, task, X, o, steps=3)
    _assert_close("refine q", sharding.unpad(r.q, n), r1.q, atol=1e-5)


def check_antipodal(mesh):
    from jaxgrasp.grasp import antipodal_grasps

    t = jnp.linspace(0, 2 * jnp.pi, 64, endpoint=False)
    ab = jnp.array([[0.03, 0.02], [0.025, 0.025], [0.04, 0.015], [0.03, 0.01], [0.02, 0.018]])
    contours = jnp.stack([ab[:, :1] * jnp.cos(t), ab[:, 1:] * jnp.sin(t)], -1)  # ellipses
    kw = dict(mu=0.5, gripper_width=0.1, pad_length=0.01, top_k=5, n_samples=64)
    g = antipodal_grasps(sharding.shard_batch(contours, mesh), **kw)
    assert _is_batch_sharded(g.score, mesh)
    g1 = antipodal_grasps(_one_device(contours), **kw)
    _assert_close("antipodal", sharding.unpad(g, len(ab)), g1, atol=1e-5)


def check_grasp_trials(mesh):
    from jaxgrasp.sim import grasp_trials as G

    box = G.TrialObject("box", (0.06, 0.025, 0.03))
    trials = G.GraspTrials(box)
    n = 6
    pose = jnp.zeros((n, 3)).at[:, 2].set(jnp.linspace(-0.5, 0.5, n))
    # across the 5 cm side, centred: every one lifts
    grasp = G.world_grasp(pose, jnp.zeros((n, 2)), jnp.full(n, np.pi / 2), jnp.full(n, 0.05))
    out = trials.run(*sharding.shard_batch((pose, grasp), mesh))
    assert _is_batch_sharded(out["success"], mesh)
    one = trials.run(_one_device(pose), _one_device(grasp))
    _assert_close("grasp trials", sharding.unpad(out, n), one, atol=1e-4)
    assert np.asarray(one["success"]).all()


def _assert_trees_close(name, a, b, atol):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=atol, rtol=0, err_msg=name)


def check_ik_mlp_training(mesh):
    from jaxgrasp.learning import ik_mlp, train

    task = ik_mlp.make_task(jg.robots.load("edo"), fixed_joints={3: 0.0, 5: 0.0})
    model = ik_mlp.IKMLP(n_out=len(task.predicted), depth=2, width=16)
    data = ik_mlp.dataset(task, jax.random.key(0), 512)
    test = ik_mlp.dataset(task, jax.random.key(1), 64)
    for streaming in (False, True):
        s = train.TrainSettings(
            epochs=3, batch_size=64, learning_rate=3e-3, streaming=streaming, steps_per_epoch=4
        )
        trainers = [train.Trainer(model, task, s, 512, mesh=m) for m in (mesh, None)]
        runs = [t.fit(0, data[1:], test[1:], progress=False) for t in trainers]
        # data-parallel: each device takes a share of the minibatch and the gradients are
        # summed across devices (an all-reduce in the compiled epoch)
        state = sharding.replicate(trainers[0].init_state(0), mesh)
        X, o = sharding.replicate(data[1:], mesh)
        hlo = (
            trainers[0]
            ._epoch.lower(state["params"], state["opt_state"], jax.random.key(0), X, o)
            .compile()
            .as_text()
        )
        assert "all-reduce" in hlo, "no cross-device reduction in the data-parallel epoch"
        leaf = jax.tree.leaves(runs[0].params)[0]
        assert leaf.sharding.is_fully_replicated and len(leaf.sharding.device_set) == N_DEVICES
        # 3 epochs of Adam: the same steps up to the order of float32 sums
        _assert_trees_close("ik mlp params", runs[0].params, runs[1].params, atol=1e-5)
        np.testing.assert_allclose(
            runs[0].history["train_loss"], runs[1].history["train_loss"], rtol=1e-5
        )


def _parallel_equals_serial(name, train_fn):
    """train_fn(mesh) -> (params, losses): the same training with and without the mesh gives
    the same losses (to 1e-4: float32 sums in another order) and nearly all the same
    parameters: Adam's first steps move a parameter by about the learning rate whatever its
    gradient's size, so where a gradient is near zero its sign, decided by the order of float32
    sums, shows; at most 5% of the parameters may differ by more than 1e-5."""
    mesh = sharding.batch_mesh()
    (p_par, l_par), (p_one, l_one) = train_fn(mesh), train_fn(None)
    leaf = jax.tree.leaves(p_par)[0]
    assert len(leaf.sharding.device_set) == N_DEVICES, f"{name}: {leaf.sharding}"
    np.testing.assert_allclose(np.asarray(l_par), np.asarray(l_one), rtol=1e-4, err_msg=name)
    diff = np.concatenate(
        [
            np.abs(np.ravel(a) - np.ravel(b))
            for a, b in zip(jax.tree.leaves(p_par), jax.tree.leaves(p_one), strict=True)
        ]
    )
    assert (diff > 1e-5).mean() <= 0.05, f"{name}: {(diff > 1e-5).mean():.1%} of parameters differ"


def check_recognition_training(mesh):
    from jaxgrasp.learning import action_recognition as ar
    from jaxgrasp.learning import video_labeller as vl

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (32, 16, 16, 3), dtype=np.uint8)
    labels = rng.integers(0, 5, 32)
    hand = rng.uniform(0, 15, (32, 2))
    state = rng.uniform(0, 1, (32, 3)).round()
    s = ar.RecognitionSettings(steps=4, batch_size=8, learning_rate=1e-3, checkpoint_every=4)
    cnn = ar.FrameCNN(widths=(4, 4))
    _parallel_equals_serial(
        "frame CNN",
        lambda m: ar.train_frame_cnn(cnn, s, frames, labels, hand, state, progress=False, mesh=m),
    )
    feats = rng.normal(size=(60, 3)).astype(np.float32)
    seq_labels = rng.integers(0, 5, 60)
    start = np.array([0, 20, 40, 60])
    lstm = ar.LSTMClassifier(hidden=8, projection=8)
    _parallel_equals_serial(
        "window LSTM",
        lambda m: (lambda r: (r[0].params, r[1]))(
            ar.train_sequence_model(lstm, s, feats, seq_labels, start, progress=False, mesh=m)
        ),
    )
    video = vl.VideoLabeller(hidden=8, layers=1)
    s4 = ar.RecognitionSettings(steps=4, batch_size=4, learning_rate=1e-3, checkpoint_every=4)
    starts = np.array([0, 12, 27, 40, 60])
    _parallel_equals_serial(
        "video labeller",
        lambda m: (lambda r: (r[0].params, r[1]))(
            vl.train_video_labeller(
                video, s4, feats, seq_labels, starts, warp=0.2, progress=False, mesh=m
            )
        ),
    )


def check_detector_training(mesh):
    from jaxgrasp.learning import detector_train as dt
    from jaxgrasp.learning import ssd

    rng = np.random.default_rng(0)
    n, side = 8, 32
    images = rng.uniform(0, 0.3, (n, side, side, 3)).astype(np.float32)
    boxes = np.zeros((n, 2, 4), np.float32)
    for i in range(n):
        x, y = rng.integers(2, 18, 2)
        images[i, y : y + 10, x : x + 10] = 0.9
        boxes[i, 0] = np.array([x, y, x + 10, y + 10]) / side
    data = dt.Dataset(images, boxes, np.zeros((n, 2), np.int32), np.array([[True, False]] * n))
    spec = ssd.SSDSpec(ssd.SSD(num_classes=1, width=4), side)
    # one epoch (2 steps): SSD's hard-negative mining picks the top-k losses, a choice that
    # float32 rounding can flip, and a flip moves the next steps' losses by percents
    s = dt.DetectorSettings(epochs=1, batch_size=4, optimiser="sgdm", learning_rate=1e-3)
    _parallel_equals_serial(
        "SSD", lambda m: dt.DetectorTrainer(spec, s, mesh=m).fit(0, data, progress=False)
    )


def check_segmentation_training(mesh):
    from jaxgrasp.learning import salient, u2net

    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (8, 32, 32, 3), dtype=np.uint8)
    masks = np.zeros((8, 32, 32), bool)
    masks[:, 8:24, 8:24] = True
    # one step: U2Net's many normalised layers leave many near-zero gradients, whose signs (and
    # so Adam's moves) float32 rounding decides; further steps then part by percents
    s = salient.SalientSettings(steps=1, batch_size=4, learning_rate=1e-3, checkpoint_every=1)
    model = u2net.U2Net(mid=4, out=8)
    _parallel_equals_serial(
        "U2Net",
        lambda m: salient.SalientTrainer(model, s, mesh=m).fit(0, images, masks, progress=False),
    )


def check_grasp_network_training(mesh):
    from jaxgrasp.learning import graspnet as N

    rng = np.random.default_rng(0)
    crops = rng.integers(0, 255, (16, 32, 32, 3), dtype=np.uint8)
    samples = N.GraspSamples(
        crops,
        rng.uniform(0, 1, 16).astype(np.float32),
        rng.uniform(-1.5, 1.5, (16, 1)).astype(np.float32),
        np.ones((16, 1), bool),
    )
    s = N.GraspTrainSettings(steps=3, batch_size=8, learning_rate=1e-3, checkpoint_every=3)
    _parallel_equals_serial(
        "GraspNet",
        lambda m: N.train_graspnet(N.GraspNet(), s, samples, progress=False, mesh=m),
    )
    images = rng.integers(0, 255, (16, 48, 48, 3), dtype=np.uint8)  # GG-CNN: a multiple of 12
    maps = N.GraspMaps(images, *(rng.uniform(0, 1, (4, 16, 48, 48)).astype(np.float32)))
    _parallel_equals_serial(
        "GG-CNN",
        lambda m: N.train_ggcnn(N.GGCNN(), s, maps, progress=False, mesh=m),
    )


CHECKS = {
    "helpers": check_helpers,
    "kinematics": check_kinematics,
    "ik": check_ik,
    "ik_mlp": check_ik_mlp,
    "antipodal": check_antipodal,
    "grasp_trials": check_grasp_trials,
    "ik_mlp_training": check_ik_mlp_training,
    "recognition_training": check_recognition_training,
    "detector_training": check_detector_training,
    "segmentation_training": check_segmentation_training,
    "grasp_network_training": check_grasp_network_training,
}


def main(names):
    assert jax.device_count() == N_DEVICES, f"needs {N_DEVICES} devices, got {jax.devices()}"
    mesh = sharding.batch_mesh()
    for name in names:
        CHECKS[name](mesh)
        print(f"ok {name}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or list(CHECKS))
