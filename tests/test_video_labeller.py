"""Whole-video labelling (learning.video_labeller) and move kinds from the tracked path's bend
(learning.path_bend): closed-form arcs, a decision stump checked by brute force, padding that
changes nothing, context from both ends of a video, resume after a kill, bad input."""

import shutil

import jax
import numpy as np
import pytest

from jaxgrasp.learning import action_recognition as ar
from jaxgrasp.learning import path_bend
from jaxgrasp.learning import video_labeller as vl
from jaxgrasp.sim import demo_scripts as ds

# ------------------------------------------------------------------------------ path bend


@pytest.mark.parametrize("bulge", [0.05, 0.2, -0.35])
def test_bend_ratio_of_an_arc_is_its_sagitta_over_its_chord(bulge):
    a, b = np.r_[3.0, 40.0, 0], np.r_[50.0, 10.0, 0]  # [px]
    arc = ds.move_path(a, b, ds.MOVEJ, np.linspace(0, 1, 401), bulge)[:, :2]
    # the arc's farthest point from the chord is its middle: sagitta = |bulge| x chord
    assert path_bend.bend_ratio(arc) == pytest.approx(abs(bulge), rel=1e-4)
    line = ds.move_path(a, b, ds.MOVEL, np.linspace(0, 1, 40), bulge)[:, :2]
    assert path_bend.bend_ratio(line) == pytest.approx(0.0, abs=1e-12)
    # turned and shifted: the same ratio; untracked rows are skipped
    c, s = np.cos(0.7), np.sin(0.7)
    moved = arc @ np.array([[c, s], [-s, c]]) + [5.0, -2.0]
    moved[3:-1:7] = np.nan  # (the ends kept: the chord is the same)
    assert path_bend.bend_ratio(moved) == pytest.approx(abs(bulge), rel=1e-6)


def test_bend_ratio_floors_short_chords_and_needs_three_points():
    # a hand jittering 0.5 px about one spot: the chord is floored at 5 px
    jitter = np.array([[10.0, 10.0], [10.5, 10.2], [10.1, 10.0]])
    assert path_bend.bend_ratio(jitter) == pytest.approx(0.2 / 5.0, rel=1e-6)
    assert path_bend.bend_ratio(np.full((4, 2), np.nan)) == 0.0
    with pytest.raises(ValueError, match="track_px"):
        path_bend.bend_ratio(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="min_chord_px"):
        path_bend.bend_ratio(jitter, min_chord_px=0)


def test_fit_threshold_is_the_best_cut_by_brute_force():
    rng = np.random.default_rng(0)
    ratios = np.r_[rng.uniform(0.0, 0.04, 30), rng.uniform(0.03, 0.3, 30)]
    movej = np.r_[np.zeros(30, bool), np.ones(30, bool)]
    thr = path_bend.fit_threshold(ratios, movej)
    best = max(np.mean((ratios > c) == movej) for c in np.r_[-1, ratios])
    assert np.mean((ratios > thr) == movej) == best
    # separable: the cut lies between the kinds
    thr = path_bend.fit_threshold([0.01, 0.02, 0.2, 0.3], [False, False, True, True])
    assert 0.02 < thr < 0.2
    with pytest.raises(ValueError, match="both kinds"):
        path_bend.fit_threshold([0.1, 0.2], [True, True])
    with pytest.raises(ValueError, match="ratios"):
        path_bend.fit_threshold([0.1, np.nan], [True, False])


def test_assign_move_kinds_relabels_moves_by_their_paths_only():
    t = np.linspace(0, 1, 20)
    arc = ds.move_path(np.r_[0.0, 0, 0], np.r_[30.0, 0, 0], ds.MOVEJ, t, 0.25)[:, :2]
    line = ds.move_path(np.r_[30.0, 0, 0], np.r_[30.0, 30, 0], ds.MOVEL, t, 0.0)[:, :2]
    still = np.repeat(line[-1:], 10, 0)
    track = np.concatenate([arc, still, line])
    # both moves labelled wrongly: the path decides
    labels = np.r_[np.full(20, ds.MOVEL), np.full(10, ds.PICK), np.full(20, ds.MOVEJ)]
    out = path_bend.assign_move_kinds(labels, track, threshold=0.05)
    expected = np.r_[np.full(20, ds.MOVEJ), np.full(10, ds.PICK), np.full(20, ds.MOVEL)]
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(labels[20], ds.PICK)  # the input is not changed
    assert [m[0] for m in path_bend.move_segments(labels, track)] == [ds.MOVEL, ds.MOVEJ]
    with pytest.raises(ValueError, match="track_px"):
        path_bend.move_segments(labels, track[:-1])


# -------------------------------------------------------------------------- video labeller


def _context_videos(n, seed):
    """Videos of 20-40 frames of one noisy feature; a +-1 pulse at a random frame in the
    video's last third says whether every frame before it is label 1 or 2 (after it: 0). Only
    a model that reads the video backwards as well as forwards can label the early frames."""
    rng = np.random.default_rng(seed)
    feats, labels, start = [], [], [0]
    for _ in range(n):
        T = int(rng.integers(20, 41))
        at = int(rng.integers(2 * T // 3, T - 1))
        sign = rng.choice([-1.0, 1.0])
        f = rng.normal(0, 0.1, (T, 1))
        f[at] = 3 * sign
        lab = np.where(np.arange(T) < at, 1 if sign > 0 else 2, 0)
        feats.append(f)
        labels.append(lab)
        start.append(start[-1] + T)
    return np.concatenate(feats), np.concatenate(labels), np.array(start)


def test_a_tiny_video_labeller_reads_context_from_the_video_end():
    feats, labels, start = _context_videos(64, 0)
    s = ar.RecognitionSettings(steps=150, batch_size=16, learning_rate=1e-2, checkpoint_every=150)
    model = vl.VideoLabeller(hidden=16, layers=1, dropout=0.0, n_classes=3)
    trained, losses = vl.train_video_labeller(model, s, feats, labels, start, progress=False)
    assert losses[-10:].mean() < 0.5 * losses[:10].mean()
    tf, tl, ts = _context_videos(20, 1)
    right = []
    for a, b in zip(ts[:-1], ts[1:], strict=True):
        p = vl.video_probabilities(trained, tf[a:b])
        assert p.shape == (b - a, 3)
        np.testing.assert_allclose(p.sum(1), 1.0, rtol=1e-5)
        right.append(p.argmax(1)[: (b - a) // 2] == tl[a : a + (b - a) // 2])
    # the first half of each video (no pulse in it) is labelled right: chance is 1/2
    assert np.mean(np.concatenate(right)) > 0.9


def test_padding_past_a_videos_length_changes_nothing():
    model = vl.VideoLabeller(hidden=8, layers=2, dropout=0.0)
    x = np.random.default_rng(0).normal(size=(1, 30, 6)).astype(np.float32)
    params = model.init(jax.random.key(0), x, np.array([30]))["params"]
    alone = model.apply({"params": params}, x, np.array([30]))
    padded = np.concatenate([x, np.random.default_rng(1).normal(size=(1, 20, 6))], 1)
    long = model.apply({"params": params}, padded.astype(np.float32), np.array([30]))
    np.testing.assert_allclose(np.asarray(long[0, :30]), np.asarray(alone[0]), atol=1e-5)


def test_video_labeller_resumes_after_a_kill(tmp_path):
    feats, labels, start = _context_videos(8, 2)
    s = ar.RecognitionSettings(steps=6, batch_size=4, learning_rate=1e-2, checkpoint_every=3)
    model = vl.VideoLabeller(hidden=4, layers=1, n_classes=3, cell="gru")
    whole, losses = vl.train_video_labeller(
        model, s, feats, labels, start, checkpoint_dir=tmp_path / "a", progress=False
    )
    # a run killed after step 3: its folder holds the checkpoint of step 3 only
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    shutil.rmtree(tmp_path / "b" / "6")
    resumed, losses_r = vl.train_video_labeller(
        model, s, feats, labels, start, checkpoint_dir=tmp_path / "b", progress=False
    )
    for a, b in zip(jax.tree.leaves(whole.params), jax.tree.leaves(resumed.params), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(losses, losses_r)


def test_video_labeller_bad_input():
    feats, labels, start = _context_videos(4, 3)
    s = ar.RecognitionSettings(steps=1, batch_size=2)
    model = vl.VideoLabeller(hidden=4, layers=1, n_classes=3)
    with pytest.raises(ValueError, match="features must be"):
        vl.train_video_labeller(model, s, feats[:, 0], labels, start, progress=False)
    bad = feats.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        vl.train_video_labeller(model, s, bad, labels, start, progress=False)
    with pytest.raises(ValueError, match="labels must be in"):
        vl.train_video_labeller(model, s, feats, labels + 3, start, progress=False)
    with pytest.raises(ValueError, match="start must run"):
        vl.train_video_labeller(model, s, feats, labels, start[:-1], progress=False)
    with pytest.raises(ValueError, match="mirror_sign"):
        vl.train_video_labeller(model, s, feats, labels, start, mirror_sign=[0.5], progress=False)
    trained, _ = vl.train_video_labeller(model, s, feats, labels, start, progress=False)
    with pytest.raises(ValueError, match="features must be"):
        vl.video_probabilities(trained, np.zeros((10, 2)))
    with pytest.raises(ValueError, match="features must be"):
        vl.video_probabilities(trained, np.zeros((1, 1)))


def test_time_warp_replays_a_ramp_at_the_given_speed():
    import jax.numpy as jnp

    T = 40
    ramp = jnp.broadcast_to(jnp.arange(T, dtype=jnp.float32)[None, :, None], (2, T, 1))
    labels = jnp.broadcast_to((jnp.arange(T) >= 20).astype(jnp.int32)[None], (2, T))
    lengths = jnp.array([30, 40])
    x, y, n = vl.time_warp(ramp, labels, lengths, jnp.array([1.5, 0.8]))
    # faster: frame i shows frame 1.5 i; 29 / 1.5 -> 20 frames; slower: capped at T
    assert n.tolist() == [20, 40]
    np.testing.assert_allclose(np.asarray(x[0, :20, 0]), 1.5 * np.arange(20), atol=1e-5)
    np.testing.assert_allclose(np.asarray(x[1, :, 0]), 0.8 * np.arange(T), atol=1e-5)
    # labels from the nearest frame: the first label-1 frame (20) is first reached at 1.5 x 13
    # = 19.5 (rounded to 20), at 0.8 x 25
    assert int(np.argmax(np.asarray(y[0]))) == 13
    assert int(np.argmax(np.asarray(y[1]))) == 25


def test_gru_cells_and_bad_cells():
    x = np.zeros((1, 12, 3), np.float32)
    out = vl.VideoLabeller(hidden=4, layers=1, cell="gru").init_with_output(
        jax.random.key(0), x, np.array([12])
    )[0]
    assert out.shape == (1, 12, 5)
    with pytest.raises(ValueError, match="cell must be"):
        vl.VideoLabeller(cell="rnn").init(jax.random.key(0), x, np.array([12]))
