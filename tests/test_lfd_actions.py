"""Paper B's action recognition: the sliding-window vote, the demonstration scripts and their
renders, the recognition networks on constructed data, the lfd-actions reproduction."""

import numpy as np
import pytest

from jaxgrasp.learning import action_recognition as ar
from jaxgrasp.sim import demo_scripts as ds
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")

# --------------------------------------------------------------------------- vote, by hand


def _truth(*runs_):
    return np.concatenate([np.full(n, label) for label, n in runs_])


def test_vote_of_right_windows_recovers_every_boundary():
    # segments of 20, 9 (shorter than the window, longer than half of it), 30 and 16 frames
    truth = _truth((0, 20), (3, 9), (1, 30), (4, 16))
    win = ar.window_targets(truth)
    assert len(win) == len(truth) - ar.WINDOW + 1
    np.testing.assert_array_equal(ar.window_vote(win, len(truth)), truth)


def test_window_targets_majority_and_ties():
    # 8 of 15 frames are 2: the majority
    np.testing.assert_array_equal(ar.window_targets(_truth((1, 7), (2, 8))), [2])
    # 4 labels in a window of 4 frames, each once: the centre frame's ((4 - 1) // 2 = 1)
    np.testing.assert_array_equal(ar.window_targets([0, 3, 1, 2], window=4), [3])
    # 2 / 2 tie with the centre frame in the first run
    np.testing.assert_array_equal(ar.window_targets([4, 4, 1, 1], window=4), [4])


def test_vote_ties_go_to_the_nearest_window_and_borders_count_fewer_votes():
    # window 3 over 5 frames, the windows saying 0, 1, 2: frame 2 gets one vote of each, and
    # the window centred on it says 1; frames 1 and 3 get two tied votes each, their centred
    # windows say 0 and 2
    np.testing.assert_array_equal(ar.window_vote([0, 1, 2], 5, window=3), [0, 0, 1, 2, 2])
    # frame 0 is covered by one window only: its label, whatever the others say
    votes = ar.window_vote([3, 1, 1, 1], 6, window=3)
    np.testing.assert_array_equal(votes, [3, 3, 1, 1, 1, 1])


def test_videos_shorter_than_the_window_are_one_window():
    assert ar.window_starts(9).tolist() == [0]
    np.testing.assert_array_equal(ar.window_vote([2], 9), np.full(9, 2))
    np.testing.assert_array_equal(ar.window_targets(_truth((0, 3), (4, 6))), [4])
    np.testing.assert_array_equal(ar.centred_window_labels([1], 5), np.full(5, 1))


def test_vote_bad_input():
    with pytest.raises(ValueError, match="n_frames"):
        ar.window_starts(0)  # an empty video
    with pytest.raises(ValueError, match="window_labels must have"):
        ar.window_vote([0, 1], 20)
    with pytest.raises(ValueError, match="window_labels must be integers in"):
        ar.window_vote(np.full(6, 7), 20)  # no such primitive
    with pytest.raises(ValueError, match="labels must be a non-empty"):
        ar.window_targets([])


# -------------------------------------------------------------------- demonstration scripts


def test_move_paths_straight_and_arcs_in_closed_form():
    a, b = np.array([0.1, -0.2, 0.15]), np.array([-0.1, 0.1, 0.05])
    s = np.linspace(0, 1, 41)
    line = ds.move_path(a, b, ds.MOVEL, s, 0.3)
    np.testing.assert_allclose(line, a + s[:, None] * (b - a), atol=1e-15)
    arc = ds.move_path(a, b, ds.MOVEJ, s, 0.25)
    np.testing.assert_allclose(arc[[0, -1]], [a, b], atol=1e-12)
    chord = np.hypot(*(b[:2] - a[:2]))
    # the farthest point from the chord is the sagitta, 0.25 chord, on the left of travel
    d = b[:2] - a[:2]

    def left_of_chord(p):
        return (d[0] * (p[:, 1] - a[1]) - d[1] * (p[:, 0] - a[0])) / chord

    assert left_of_chord(arc).max() == pytest.approx(0.25 * chord, rel=1e-3)
    assert left_of_chord(arc).min() > -1e-12
    right = ds.move_path(a, b, ds.MOVEJ, s, -0.25)
    assert left_of_chord(right).min() == pytest.approx(-0.25 * chord, rel=1e-3)
    # a circle: every point equally far from the arc's centre (on the chord's bisector)
    mid, n = (a[:2] + b[:2]) / 2, np.array([-d[1], d[0]]) / chord
    h = 0.25 * chord
    R = (chord**2 / 4 + h**2) / (2 * h)
    centre = mid - n * (R - h)
    np.testing.assert_allclose(np.hypot(*(arc[:, :2] - centre).T), R, rtol=1e-12)
    np.testing.assert_allclose(arc[:, 2], line[:, 2], atol=1e-15)


@pytest.mark.parametrize("who", range(len(ds.DEMONSTRATORS)))
def test_every_demonstration_follows_the_grammar(who):
    rng = np.random.default_rng([7, who])
    s = ds.script_demo(rng, who)
    seq = [ds.PRIMITIVES[label] for label, _, _ in s.segments]
    moves = [p for p in seq if p in ("MoveJ", "MoveL")]
    assert [p if p not in ("MoveJ", "MoveL") else "move" for p in seq] == list(ds.GRAMMAR)
    assert moves == [ds.PRIMITIVES[m] for m in s.moves]
    # the object starts where the layout has it and ends at the place pose, on the table
    obj = s.object_pose
    np.testing.assert_allclose(obj[0, :2], s.layout[s.target, :2])
    np.testing.assert_allclose(obj[-1, [0, 1, 3]], s.place_pose)
    assert obj[-1, 2] == pytest.approx(ds.PAPER_B_OBJECTS[s.target].half_height)
    # held only between the pick's closing and the place's opening
    (_, p0, p1), (_, q0, q1) = s.segments[2], s.segments[4]
    held = np.flatnonzero(s.held)
    assert p0 < held[0] < p1 and q0 <= held[-1] < q1
    # idle frames keep the hand far out of the view (a square of 0.3 m half side)
    idle = s.labels == ds.IDLE
    assert np.all(s.tcp_m[idle, 1] < -0.3)


def test_grasp_yaw_closes_across_the_narrow_side():
    rect = ds.PAPER_B_OBJECTS[1]  # 0.1 x 0.04 m
    yaw, width = rect.grasp_yaw_and_width(0.0, 0.0)
    assert width == pytest.approx(0.04)
    assert abs(yaw) == pytest.approx(np.pi / 2)  # the hand's closing axis along the object's y
    _, width = ds.PAPER_B_OBJECTS[0].grasp_yaw_and_width(1.0, 0.1)
    assert width == pytest.approx(0.05)


def test_script_bad_input():
    with pytest.raises(ValueError, match="demonstrator"):
        ds.script_demo(np.random.default_rng(0), 5)
    with pytest.raises(ValueError, match="fps"):
        ds.script_demo(np.random.default_rng(0), 0, fps=0)
    with pytest.raises(ValueError, match="profile"):
        ds.Demonstrator("x", 0.3, "jerky", 1.0, (1, 1, 1), 0.1, (0, 0.1), (0.1, 0.2), 0.0)


# --------------------------------------------------------------------- networks, constructed


def _squares(n, side=32, seed=0):
    """Frames with a bright square at a random place (label 1) or none (label 0)."""
    rng = np.random.default_rng(seed)
    frames = rng.integers(40, 80, (n, side, side, 3)).astype(np.uint8)
    labels = rng.integers(0, 2, n)
    px = np.full((n, 2), np.nan)
    for i in np.flatnonzero(labels):
        u, v = rng.integers(4, side - 4, 2)
        frames[i, v - 3 : v + 3, u - 3 : u + 3] = 230
        px[i] = (u - 0.5, v - 0.5)
    state = np.c_[np.zeros(n), np.zeros(n), labels]
    return frames, labels, px, state


def test_a_tiny_frame_cnn_training_beats_chance():
    frames, labels, px, state = _squares(256)
    cnn = ar.FrameCNN(widths=(8, 8), n_classes=2)
    s = ar.RecognitionSettings(
        steps=80, batch_size=32, learning_rate=3e-3, checkpoint_every=80, hand_weight=0.1
    )
    params, losses = ar.train_frame_cnn(cnn, s, frames, labels, px, state, progress=False)
    test = _squares(128, seed=1)
    out = ar.frame_outputs(cnn, params, test[0], batch=64)
    assert out.features.shape == (128, 4 * 8) and out.logits.shape == (128, 2)
    assert np.mean(out.logits.argmax(1) == test[1]) > 0.9
    assert losses[-10:].mean() < losses[:10].mean()


def _strokes(n, seed):
    """Features (T, 2) of a point on straight (label 2) or arc (label 1) paths left to right,
    15 frames each."""
    rng = np.random.default_rng(seed)
    feats, labels = [], []
    for _ in range(n):
        kind = int(rng.choice([ds.MOVEJ, ds.MOVEL]))
        y0 = rng.uniform(-0.5, 0.5)
        a, b = np.r_[-0.5, y0, 0], np.r_[0.5, y0 + rng.uniform(-0.2, 0.2), 0]
        p = ds.move_path(a, b, kind, np.linspace(0, 1, 15), rng.choice([-0.3, 0.3]))
        feats.append(p[:, :2] + rng.normal(0, 0.01, (15, 2)))
        labels.append(np.full(15, kind))
    return np.concatenate(feats), np.concatenate(labels)


@pytest.mark.parametrize(
    "model",
    [ar.LSTMClassifier(hidden=32, projection=16), ar.TemporalConvClassifier(channels=16)],
    ids=["lstm", "tcn"],
)
def test_sequence_models_tell_arcs_from_lines(model):
    feats, labels = _strokes(160, 0)
    start = np.arange(0, len(labels) + 1, 15)
    s = ar.RecognitionSettings(steps=400, batch_size=64, learning_rate=5e-3, checkpoint_every=400)
    trained, _ = ar.train_sequence_model(model, s, feats, labels, start, progress=False)
    tf, tl = _strokes(60, 1)
    p = np.concatenate(
        [ar.window_probabilities(trained, tf[i : i + 15]) for i in range(0, len(tl), 15)]
    )
    assert p.shape == (60, 5)
    np.testing.assert_allclose(p.sum(1), 1.0, rtol=1e-5)
    assert np.mean(p.argmax(1) == tl[::15]) > 0.85


def test_training_bad_input():
    frames, labels, px, state = _squares(8)
    s = ar.RecognitionSettings(steps=1, batch_size=4)
    cnn = ar.FrameCNN(widths=(8,), n_classes=2)
    with pytest.raises(ValueError, match="frames must be at least 16"):
        ar.train_frame_cnn(cnn, s, frames[:, :8, :8], labels, px, state, progress=False)
    with pytest.raises(ValueError, match="frames must be uint8"):
        ar.train_frame_cnn(cnn, s, frames.astype(float), labels, px, state, progress=False)
    with pytest.raises(ValueError, match="frames must be"):
        ar.train_frame_cnn(cnn, s, frames[:0], labels[:0], px[:0], state[:0], progress=False)
    with pytest.raises(ValueError, match="labels must be integers"):
        ar.train_frame_cnn(cnn, s, frames, labels + 5, px, state, progress=False)
    with pytest.raises(ValueError, match="hand_state"):
        ar.train_frame_cnn(cnn, s, frames, labels, px, state[:, :2], progress=False)
    with pytest.raises(ValueError, match="steps must be"):
        ar.RecognitionSettings(steps=0)
    with pytest.raises(ValueError, match="start must run"):
        ar.train_sequence_model(
            ar.LSTMClassifier(),
            s,
            np.zeros((20, 3)),
            np.zeros(20, int),
            [0, 10, 20],
            progress=False,
        )


# ------------------------------------------------------------------------ sticker tracking


def test_colour_marker_finds_the_largest_sticker_and_wraps_hue():
    import cv2

    import jaxgrasp as jg

    img = np.full((80, 100, 3), 120, np.uint8)
    cv2.circle(img, (61, 23), 5, (25, 230, 50), -1)  # green sticker (hue 126 deg)
    cv2.circle(img, (10, 70), 1, (25, 230, 50), -1)  # a smaller green speck
    u, v = jg.perception.colour_marker(img, 126.0)
    assert (u, v) == pytest.approx((61.0, 23.0), abs=1e-6)  # a drawn disc's centroid
    assert jg.perception.colour_marker(img, 307.0) is None  # no magenta sticker
    red = np.full((40, 40, 3), 120, np.uint8)
    cv2.rectangle(red, (10, 12), (15, 17), (240, 10, 30), -1)  # hue 355 deg
    assert jg.perception.colour_marker(red, 5.0, hue_tol_deg=15) == pytest.approx((12.5, 14.5))
    with pytest.raises(ValueError, match="hue_tol_deg"):
        jg.perception.colour_marker(img, 126.0, hue_tol_deg=200)
    with pytest.raises(ValueError, match="rgb"):
        jg.perception.colour_marker(img[..., 0], 126.0)


def test_track_features_scale_and_flag_missing_markers():
    tracks = np.array([[0.0, 63.0, np.nan, np.nan], [31.5, 31.5, 63.0, 0.0]])
    f = ar.track_features(tracks, 64)
    np.testing.assert_allclose(
        f, [[-1, 1, 1, 0, 0, 0, 0, 0], [0, 0, 1, 1, -1, 1, -1, 1]], atol=1e-6
    )
    with pytest.raises(ValueError, match="tracks"):
        ar.track_features(np.zeros((3, 3)), 64)


@needs_egl
def test_rendered_demonstration_shows_the_stickers_where_the_script_puts_them():
    from jaxgrasp.sim import demo_render as dr

    r = dr.DemoRenderer(side_px=32, render_px=96)
    try:
        rng = np.random.default_rng(11)
        script = ds.script_demo(rng, 1, fps=8.0)
        video = r.render(rng, script)
    finally:
        r.close()
    T = len(script.labels)
    assert video.frames.shape == (T, 32, 32, 3) and video.frames.dtype == np.uint8
    idle = script.labels == ds.IDLE
    assert np.all(np.isnan(video.hand_px[idle])) and np.all(np.isnan(video.tracks[idle, 0]))
    both = np.isfinite(video.hand_px[:, 0]) & np.isfinite(video.tracks[:, 0])
    assert both.sum() > T / 4
    # the hand sticker found where the camera model projects it (a fraction of a pixel)
    assert np.abs(video.tracks[both, :2] - video.hand_px[both]).max() < 0.5
    # the object's sticker, on its top face, in the first frame (the hand far away)
    x, y, _ = script.layout[script.target]
    top = ds.PAPER_B_OBJECTS[script.target].half_height * 2
    depth = r.camera.position_m[2] - top
    f = r.camera.pinhole.fx
    uv96 = np.array([47.5 + f * x / depth, 47.5 - f * y / depth])
    np.testing.assert_allclose(video.tracks[0, 2:], (uv96 + 0.5) / 3 - 0.5, atol=0.3)


# ------------------------------------------------------------------------ the reproduction


def test_the_lfd_actions_config_loads_and_rejects_bad_values():
    from jaxgrasp import config
    from jaxgrasp.experiments import CONFIG_DIR
    from jaxgrasp.experiments import lfd_actions as X

    cfg = config.load(CONFIG_DIR / "lfd_actions.yaml", X.Config)
    assert cfg.window == 15 and sorted(cfg.folds) == [0, 1, 2, 3, 4]
    for overrides, match in [
        (["experiment=lfd-grasp"], "experiment"),
        (["folds=[5]"], "folds"),
        (["folds=[1, 1]"], "repeat"),
        (["demos_per_demonstrator=0"], "demos_per_demonstrator"),
        (["side_px=8"], "side_px"),
    ]:
        with pytest.raises(ValueError, match=match):
            config.load(CONFIG_DIR / "lfd_actions.yaml", X.Config, overrides)


def test_table55_confusion_and_segments_by_hand():
    from jaxgrasp.experiments import lfd_actions_report as report

    truth = np.array([0, 0, 1, 1, 1, 3, 3, 0, 0, 2, 2, 2])
    pred = np.array([0, 1, 1, 2, 1, 3, 4, 0, 0, 1, 1, 2])
    demo = np.r_[np.zeros(7, int), np.ones(5, int)]
    c = report.confusion_matrix(truth, pred, 5)
    assert c[0, 0] == 3 and c[0, 1] == 1 and c[1, 2] == 1 and c[2, 1] == 2 and c.sum() == 12
    seg = report.segment_confusion(truth, pred, demo, 5)
    # segments: idle, MoveJ (2 of 3 right), pick (1 / 1 tie: the smaller label), idle, MoveL
    # (2 of 3 taken for MoveJ)
    assert seg[0, 0] == 2 and seg[1, 1] == 1 and seg[3, 3] == 1 and seg[2, 1] == 1
    assert seg.sum() == 5


@pytest.mark.slow
@needs_egl
def test_a_tiny_lfd_actions_run_and_its_rerun(tmp_path):
    from jaxgrasp import config
    from jaxgrasp.experiments import CONFIG_DIR
    from jaxgrasp.experiments import lfd_actions as X
    from jaxgrasp.experiments import lfd_actions_report as report

    cfg = config.load(CONFIG_DIR / "lfd_actions.yaml", X.Config)
    cfg = config.with_overrides(cfg, [*cfg.quick, "demos_per_demonstrator=1", "render_px=64"])
    result = X.run(cfg, tmp_path, progress=False)
    rows = {r["metric"]: r["ours"] for r in result["rows"]}
    assert 0.0 <= rows["overall frame accuracy, LSTM + 15-frame vote"] <= 1.0
    assert np.asarray(result["confusion"]["lstm_vote"]).sum() > 100
    assert 0.0 <= rows[f"overall frame accuracy, {report.BEST_NAME} (target >= 0.97)"] <= 1.0
    assert (
        np.asarray(result["confusion"][report.BEST]).sum()
        == np.asarray(result["confusion"]["lstm_vote"]).sum()
    )
    assert 0 < result["bend_threshold"]["4"] < 0.5
    for fig in result["figures"]:
        assert (tmp_path / fig).exists()
    # a second run reads the rendered demonstrations and the finished fold back
    again = X.run(cfg, tmp_path, progress=False)
    assert again["rows"] == result["rows"]


# ------------------------------------------------------------------------ grammar decoding


def test_soft_vote_is_the_mean_of_the_covering_windows():
    from jaxgrasp.learning import grammar

    p = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])  # windows of 2 over 4 frames
    np.testing.assert_allclose(
        grammar.soft_vote(p, 4, 2), [[1, 0], [0.5, 0.5], [0.25, 0.75], [0.5, 0.5]]
    )
    np.testing.assert_allclose(grammar.soft_vote(p[:1], 1, 15), p[:1])  # one short window
    with pytest.raises(ValueError, match="window_probabilities"):
        grammar.soft_vote(p, 9, 2)


def _score(p, labels):
    return np.log(np.maximum(p[np.arange(len(labels)), labels], 1e-6)).sum()


def test_grammar_decoding_is_the_best_parse_by_brute_force():
    import itertools

    from jaxgrasp.learning import grammar

    slots = ((0,), (1, 2), (3,), (0,))
    rng = np.random.default_rng(5)
    for _ in range(20):
        T = int(rng.integers(4, 10))
        p = rng.dirichlet(np.ones(4), T)
        best = -np.inf
        for cuts in itertools.combinations(range(1, T), len(slots) - 1):
            bounds = (0, *cuts, T)
            for choice in itertools.product(*slots):
                labels = np.concatenate(
                    [
                        np.full(b - a, c)
                        for a, b, c in zip(bounds[:-1], bounds[1:], choice, strict=True)
                    ]
                )
                best = max(best, _score(p, labels))
        decoded = grammar.decode(p, slots)
        assert _score(p, decoded) == pytest.approx(best, abs=1e-9)
        runs_ = ds.runs(decoded)
        assert [lab in s for (lab, _, _), s in zip(runs_, slots, strict=True)] == [True] * len(
            runs_
        )


def test_grammar_decoding_puts_pick_before_place():
    from jaxgrasp.learning import grammar

    truth = _truth((0, 10), (2, 12), (3, 10), (1, 12), (4, 10), (2, 12), (0, 10))
    p = np.full((len(truth), 5), 0.05)
    p[np.arange(len(truth)), truth] = 0.8
    # the recogniser swaps pick and place: a vote keeps the swap, the grammar cannot
    swapped = truth.copy()
    swapped[truth == 3], swapped[truth == 4] = 4, 3
    q = np.full_like(p, 0.05)
    q[np.arange(len(truth)), swapped] = 0.6
    q[np.arange(len(truth)), truth] = np.maximum(q[np.arange(len(truth)), truth], 0.3)
    slots = ((0,), (1, 2), (3,), (1, 2), (4,), (1, 2), (0,))
    np.testing.assert_array_equal(grammar.decode(p, slots), truth)
    np.testing.assert_array_equal(grammar.decode(q, slots), truth)
    with pytest.raises(ValueError, match="cannot hold"):
        grammar.decode(p[:5], slots)
    with pytest.raises(ValueError, match="outside"):
        grammar.decode(p, ((0,), (7,)))
