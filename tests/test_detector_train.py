"""Detector training: a killed run resumes from its checkpoint to the same parameters; bad data
is refused."""

import jax
import numpy as np
import pytest

from jaxgrasp.learning import augment, ssd, yolo
from jaxgrasp.learning import detector_train as dt


def _data(n=8, side=32, seed=0):
    rng = np.random.default_rng(seed)
    images = rng.uniform(0, 0.3, (n, side, side, 3)).astype(np.float32)
    b = np.zeros((n, 2, 4), np.float32)
    fg = np.zeros((n, side, side), bool)
    for i in range(n):
        x, y = rng.integers(2, 18, 2)
        images[i, y : y + 10, x : x + 10] = 0.9
        fg[i, y : y + 10, x : x + 10] = True
        b[i, 0] = np.array([x, y, x + 10, y + 10]) / side
    valid = np.array([[True, False]] * n)
    return dt.Dataset(images, b, np.zeros((n, 2), np.int32), valid, fg)


class _Killed(Exception):
    pass


def _specs():
    yolo_model = yolo.YOLO(num_classes=1, anchors_per_cell=1, head_strides=(16, 8), width=4)
    anchors = np.array([[[0.4, 0.4]], [[0.2, 0.2]]], np.float32)
    return {
        "ssd": ssd.SSDSpec(ssd.SSD(num_classes=1, width=4), 32),
        "yolo": yolo.YOLOSpec(yolo_model, 32, anchors, class_weights=np.array([1.0])),
    }


# the trainer is one code path for both specs; YOLO's compile makes its case slow (~45 s)
@pytest.mark.slow  # ~70 s each on 2 cores; the default run resumes the salient and IK trainers
@pytest.mark.parametrize("kind", ["ssd", "yolo"])
def test_a_killed_run_resumes_to_the_same_parameters(tmp_path, kind):
    # with every random augmentation on, so the resumed run must redraw them all alike
    s = dt.DetectorSettings(epochs=4, batch_size=4, checkpoint_every=1, optimiser="sgdm",
                            learning_rate=0.01, flip_vertical=True,
                            colour_jitter=augment.ColourJitter(invert_probability=0.25),
                            ground_relight=augment.GroundRelight())  # fmt: skip
    trainer = dt.DetectorTrainer(_specs()[kind], s)
    full, losses = trainer.fit(0, _data(), progress=False)

    def kill(epoch):
        if epoch == 2:
            raise _Killed

    with pytest.raises(_Killed):
        trainer.fit(0, _data(), checkpoint_dir=tmp_path / "ck", progress=False, on_epoch_end=kill)
    resumed, losses_r = trainer.fit(0, _data(), checkpoint_dir=tmp_path / "ck", progress=False)
    for a, b in zip(jax.tree.leaves(full), jax.tree.leaves(resumed), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(losses, losses_r)
    assert np.all(np.isfinite(losses)) and losses[-1] < losses[0]


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda d: d._replace(images=d.images[0]), "images must be"),
        (lambda d: d._replace(images=(d.images * 255).astype(np.uint8)), "finite floats"),
        (lambda d: d._replace(labels=d.labels + 3), "class indices"),
        (lambda d: d._replace(boxes=d.boxes[..., ::-1].copy()), "x1 > x0"),
        (lambda d: d._replace(valid=d.valid[:, :1]), "labels and valid"),
        (lambda d: d._replace(foreground=np.zeros((8, 32, 32))), "foreground must be bool"),
    ],
)
def test_bad_data_is_refused(change, match):
    with pytest.raises(ValueError, match=match):
        dt.check_dataset(change(_data()), num_classes=1)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="optimiser"):
        dt.DetectorSettings(optimiser="lbfgs")
    with pytest.raises(ValueError, match="learning_rate"):
        dt.DetectorSettings(learning_rate=0.0)
    trainer = dt.DetectorTrainer(_specs()["ssd"], dt.DetectorSettings(batch_size=64))
    with pytest.raises(ValueError, match="batch_size 64 is larger"):
        trainer.fit(0, _data(), progress=False)
    relit = dt.DetectorSettings(ground_relight=augment.GroundRelight())
    with pytest.raises(ValueError, match="foreground masks"):
        dt.DetectorTrainer(_specs()["ssd"], relit).fit(0, _data()._replace(foreground=None),
                                                        progress=False)  # fmt: skip
