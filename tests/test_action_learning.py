"""Paper A's action-learning loop, stage by stage: kNN obstacles and pushes (closed forms), beta
arithmetic, the cycle logic on constructed worlds, the colour detector and top-face
localisation on synthetic images, a push in physics, and whole episodes (resumable) on the CPU."""

import dataclasses
import json

import cv2
import jax
import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp.learning import action_learning as al
from jaxgrasp.sim import clutter
from jaxgrasp.sim import scene as S

EGL_OK, EGL_WHY = S.egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


# --- kNN obstacles and pushes ------------------------------------------------------------------
def test_knn_obstacles_on_known_layouts():
    # target at the origin, circle 5 cm; neighbours of radius 2 cm at 6, 9, 20 and 40 cm
    c = np.array([[0, 0], [0.06, 0], [0, 0.09], [0.2, 0], [0, -0.4], [0.5, 0.5]], np.float32)
    r = np.full(6, 0.02, np.float32)
    o = jg.grasp.knn_obstacles(c, r, 0, span_radius=0.05)
    np.testing.assert_array_equal(o.index, [1, 2, 3, 4])  # k = 5: four nearest, nearest first
    np.testing.assert_allclose(o.distance, [0.06, 0.09, 0.2, 0.4], atol=1e-6)
    np.testing.assert_allclose(o.overlap, [0.01, -0.02, -0.13, -0.33], atol=1e-6)
    np.testing.assert_array_equal(o.is_obstacle, [True, False, False, False])
    assert int(o.worst) == 1
    # no overlap anywhere: no obstacle, worst = -1; a margin turns the 9 cm one into one
    o2 = jg.grasp.knn_obstacles(c, r, 0, span_radius=0.03)
    assert not np.any(o2.is_obstacle) and int(o2.worst) == -1
    o3 = jg.grasp.knn_obstacles(c, r, 0, span_radius=0.03, margin=0.045)
    np.testing.assert_array_equal(o3.is_obstacle, [True, True, False, False])
    assert int(o3.worst) == 1  # the most overlapping one is pushed first


def test_knn_obstacles_padding_target_index_and_batch():
    c = np.array([[0.1, 0.1], [0, 0], [0.13, 0.1], [9, 9]], np.float32)
    r = np.array([0.01, 0.01, 0.02, 0.01], np.float32)
    valid = np.array([True, True, True, False])
    o = jg.grasp.knn_obstacles(c, r, 0, span_radius=0.02, valid=valid, k=5)
    np.testing.assert_array_equal(o.index, [2, 1, -1, -1])  # padding never counts
    assert np.isinf(o.distance[2]) and not o.is_obstacle[2]
    assert int(o.worst) == 2
    # a batch of scenes with different targets equals the scenes one by one
    cb, rb = np.stack([c, c[::-1]]), np.stack([r, r[::-1]])
    vb = np.stack([valid, valid[::-1]])
    ob = jg.grasp.knn_obstacles(cb, rb, np.array([0, 3]), span_radius=0.02, valid=vb)
    o_second = jg.grasp.knn_obstacles(cb[1], rb[1], 3, span_radius=0.02, valid=vb[1])
    np.testing.assert_array_equal(ob.index[0], o.index)
    np.testing.assert_array_equal(ob.index[1], o_second.index)
    np.testing.assert_array_equal(ob.worst, [2, 1])


def test_knn_obstacles_bad_input():
    c = np.zeros((4, 2), np.float32)
    with pytest.raises(ValueError, match="centres"):
        jg.grasp.knn_obstacles(np.zeros((4, 3)), np.zeros(4), 0, span_radius=0.05)
    with pytest.raises(ValueError, match="radii"):
        jg.grasp.knn_obstacles(c, np.zeros(3), 0, span_radius=0.05)
    with pytest.raises(ValueError, match="k must"):
        jg.grasp.knn_obstacles(c, np.zeros(4), 0, span_radius=0.05, k=9)
    with pytest.raises(ValueError, match="span_radius"):
        jg.grasp.knn_obstacles(c, np.zeros(4), 0, span_radius=0.0)


def test_plan_push_geometry():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    p = jg.grasp.plan_push(
        np.array([0.0, 0.0]), np.array([0.0, 0.05]), 0.02, 0.01, lo, hi, pad_half_width=0.012
    )
    np.testing.assert_allclose(p.direction, [0, 1], atol=1e-7)
    np.testing.assert_allclose(p.start, [0, 0.05 - 0.032], atol=1e-7)  # on the target's side
    # travel: the overlap + 3 cm beyond it + the start offset
    np.testing.assert_allclose(p.end, [0, 0.05 - 0.032 + 0.01 + 0.03 + 0.032], atol=1e-7)
    clipped = jg.grasp.plan_push(
        np.array([0.0, 0.0]), np.array([0.0, 0.05]), 0.02, 0.01, lo, np.array([1.0, 0.06])
    )
    assert float(clipped.end[1]) == pytest.approx(0.06)
    same = jg.grasp.plan_push(np.zeros(2), np.zeros(2), 0.02, 0.05, lo, hi)
    np.testing.assert_allclose(same.direction, [1, 0])  # coincident centres: a defined push
    with pytest.raises(ValueError, match="finite"):
        jg.grasp.plan_push(np.array([np.nan, 0.0]), np.zeros(2), 0.02, 0.05, lo, hi)
    with pytest.raises(ValueError, match="lo must be <= hi"):
        jg.grasp.plan_push(np.zeros(2), np.ones(2), 0.02, 0.05, hi, lo)
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        jg.grasp.plan_push(np.zeros(3), np.ones(2), 0.02, 0.05, lo, hi)
    # under an outer jit (shapes checked, values traced) it gives the same push
    jitted = jax.jit(jg.grasp.plan_push)(np.zeros(2), np.zeros(2), 0.02, 0.05, lo, hi)
    np.testing.assert_allclose(jitted.end, same.end)


# --- beta ----------------------------------------------------------------------------------------
def test_stereo_consistency_of_boxes_cut_by_the_image_border():
    from jaxgrasp.sim.pick_place import stereo_consistency

    wh, s = (640, 480), 12.0
    # boxes inside the image: their centres, the left one moved d to the left (closed form)
    c = stereo_consistency((313, 158, 147, 240), (150, 161, 140, 241), 159.0, wh, s)
    assert c == pytest.approx(np.exp(-np.hypot(150 + 70 - (313 + 73.5 - 159), 3.5) / s))
    # a long bar seen close runs out of the right image: its left box moved d = 221 px and cut
    # at x = 0 agrees with it exactly (its centre is 28 px off: exp(-28 / 12) ~ 0.1)
    left, d = (165, 187, 383, 120), 221.0
    right = (0, 187, 165 + 383 - 221, 120)
    assert stereo_consistency(left, right, d, wh, s) == pytest.approx(1.0)
    # ... and disagrees by what its uncut end is off
    right_off = (0, 187, 165 + 383 - 221 - 6, 120)
    assert stereo_consistency(left, right_off, d, wh, s) == pytest.approx(np.exp(-6 / s))
    # ... by its centre if the border is not looked at (paper A's boxes)
    c = stereo_consistency(left, right, d, None, s)
    assert c == pytest.approx(np.exp(-(163.5 - (165 + 191.5 - d)) / s))
    # a box cut at both ends of x (longer than the image) leaves y alone to compare
    assert stereo_consistency((0, 100, 640, 50), (0, 104, 640, 50), d, wh, s) == pytest.approx(
        np.exp(-4 / s)
    )
    for bad in (dict(disparity_px=np.nan), dict(scale_px=0.0)):
        args = dict(disparity_px=d, scale_px=s) | bad
        with pytest.raises(ValueError, match="disparity_px|scale_px"):
            stereo_consistency(left, right, image_wh=wh, **args)


def test_beta_arithmetic():
    w = al.weight_vector()
    assert w.sum() == pytest.approx(100.0)
    assert al.assess(np.ones(8)) == pytest.approx(100.0)
    assert al.assess(np.zeros(8)) == pytest.approx(0.0)
    one = np.zeros(8)
    one[al.INDICATORS.index("obstacle_clearance")] = 0.5
    assert al.assess(one) == pytest.approx(0.5 * al.DEFAULT_WEIGHTS["obstacle_clearance"])
    # equal weights of any scale: beta = 100 x the mean score
    eq = al.weight_vector(dict.fromkeys(al.INDICATORS, 3.0))
    s = np.linspace(0, 1, 8)
    assert al.assess(s, eq) == pytest.approx(100 * s.mean())
    assert al.assess(np.stack([s, np.ones(8)]), eq).shape == (2,)
    nan = np.ones(8)
    nan[0] = np.nan  # a missing measurement earns nothing
    assert al.assess(nan) == pytest.approx(100.0 - al.DEFAULT_WEIGHTS["detection_confidence"])
    with pytest.raises(ValueError, match="\\[0, 1\\]"):
        al.assess(np.full(8, 1.5))
    with pytest.raises(ValueError, match="shape"):
        al.assess(np.ones(7))
    with pytest.raises(ValueError, match="missing"):
        al.weight_vector({"detection_confidence": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        al.weight_vector({**al.DEFAULT_WEIGHTS, "grasp_quality": -1.0})


# --- the cycle logic on constructed worlds -------------------------------------------------------
class FakeWorld:
    """Plans with given indicator scores; grasps succeed from the n-th on; records calls."""

    def __init__(self, scores=1.0, succeed_from=1, cause="position", push=None, remedied=None):
        self.scores, self.succeed_from, self.cause = scores, succeed_from, cause
        self.push_plan, self.remedied = push, remedied
        self.grasps, self.pushes, self.plans = 0, 0, []

    def plan(self, corrections, failures, *, close_view):
        self.plans.append((corrections, failures, close_view))
        s = self.scores
        if self.remedied is not None and self.remedied in corrections:
            s = 1.0
        return al.Plan(np.full(8, s), grasp="g", push=self.push_plan, corrections=corrections)

    def push(self, plan):
        self.pushes += 1

    def grasp(self, plan):
        self.grasps += 1
        ok = self.grasps >= self.succeed_from
        return al.Outcome(ok, None if ok else self.cause)


def _run(world, learning, limit=3, beta_p=65.0, memory=None, label="beam"):
    return al.run_episode(
        world,
        label=label,
        episode=0,
        cycle_limit=limit,
        beta_p=beta_p,
        learning=learning,
        memory=memory or al.Memory(),
    )


@pytest.mark.parametrize("learning", [False, True])
def test_cycles_stop_at_success_and_at_the_limit(learning):
    w = FakeWorld(succeed_from=2)
    r = _run(w, learning)
    assert r.success and r.cycles == 2 and r.success_cycle == 2 and w.grasps == 2
    w = FakeWorld(succeed_from=99)
    r = _run(w, learning, limit=3)
    assert not r.success and r.cycles == 3 and r.success_cycle is None and w.grasps == 3
    assert [a.cause for a in r.attempts] == ["position"] * 3


def test_learning_never_grasps_below_the_pass_grade():
    w = FakeWorld(scores=0.4, succeed_from=99)  # beta = 40 < 65, and no remedy raises it
    r = _run(w, learning=True, limit=3)
    assert w.grasps == 0 and not r.success and r.cycles == 3
    assert all(a.beta < a.beta_p and a.action in ("look", "replan") for a in r.attempts)
    # without learning the same world grasps every cycle, whatever beta is
    w = FakeWorld(scores=0.4, succeed_from=99)
    _run(w, learning=False, limit=3)
    assert w.grasps == 3


def test_remedies_raise_beta_in_the_same_cycle():
    # every indicator weak; the remedy "orientation" makes the plan good: grasp in cycle 1
    w = FakeWorld(scores=0.3, remedied="orientation")
    r = _run(w, learning=True)
    assert r.success and r.cycles == 1 and w.grasps == 1
    assert r.attempts[0].action == "replan+grasp" and "orientation" in r.attempts[0].corrections


def test_reflection_corrects_the_cause_and_memory_carries_it():
    memory = al.Memory()
    w = FakeWorld(succeed_from=2, cause="slip")
    r = _run(w, learning=True, memory=memory)
    assert r.success
    assert "slip" not in w.plans[0][0] and "slip" in w.plans[1][0]  # corrected after failing
    assert w.plans[1][1] == frozenset({"slip"})  # and the world is told of the failure
    # a later episode of the same class starts corrected; another class does not
    w2 = FakeWorld()
    _run(w2, learning=True, memory=memory)
    assert "slip" in w2.plans[0][0]
    w3 = FakeWorld()
    _run(w3, learning=True, memory=memory, label="ring")
    assert w3.plans[0][0] == frozenset()
    # without learning nothing is corrected
    w4 = FakeWorld(succeed_from=2, cause="slip")
    _run(w4, learning=False, memory=memory)
    assert all(p[0] == frozenset() for p in w4.plans)


def test_fixed_corrections_without_learning():
    # the ablation: every plan corrected from the first cycle, but no gate, pushes or memory
    w = FakeWorld(scores=0.2, succeed_from=2, push={"start": 0})
    fixed = frozenset({"position", "slip"})
    r = al.run_episode(
        w,
        label="beam",
        episode=0,
        cycle_limit=3,
        beta_p=65.0,
        learning=False,
        memory=al.Memory(),
        fixed_corrections=fixed,
    )
    assert r.success and w.grasps == 2 and w.pushes == 0
    assert all(p[0] == fixed for p in w.plans)


def test_obstacles_are_pushed_only_with_learning():
    w = FakeWorld(push={"start": 0})
    r = _run(w, learning=True)
    assert w.pushes == 1 and r.attempts[0].action == "push+grasp"
    w = FakeWorld(push={"start": 0})
    _run(w, learning=False)
    assert w.pushes == 0


def test_episode_arguments_are_checked():
    with pytest.raises(ValueError, match="cycle_limit"):
        _run(FakeWorld(), True, limit=0)
    with pytest.raises(ValueError, match="beta_p"):
        _run(FakeWorld(), True, beta_p=120)


# --- perception on synthetic images ----------------------------------------------------------
def _hue_rgb(hue_deg):
    import colorsys

    return [int(255 * v) for v in colorsys.hsv_to_rgb(hue_deg / 360, 0.9, 0.85)]


def test_colour_detector_on_drawn_objects():
    img = np.full((240, 320, 3), 60, np.uint8)  # grey tray
    cv2.rectangle(img, (20, 30), (79, 59), _hue_rgb(0), -1)  # 60 x 30 px "attractor"
    cv2.circle(img, (200, 120), 25, _hue_rgb(180), -1)  # "ring"
    # a "beam" cut in two by a grey bar (an occluder): one detection, lower confidence
    cv2.rectangle(img, (100, 180), (299, 199), _hue_rgb(36), -1)
    cv2.rectangle(img, (240, 170), (259, 210), (60, 60, 60), -1)
    det = jg.perception.ColourDetector({"attractor": 0, "beam": 36, "ring": 180}).detect(img)
    by = {d.label: d for d in det}
    assert set(by) == {"attractor", "beam", "ring"}
    assert by["attractor"].bbox == (20, 30, 60, 30)
    assert by["attractor"].bbox_centre == (50.0, 45.0)  # paper A eqs. 26-27
    assert by["attractor"].confidence > 0.95 and by["attractor"].area_px == 60 * 30
    x, y, w, h = by["ring"].bbox
    assert abs(x + w / 2 - 200.5) <= 1 and abs(y + h / 2 - 120.5) <= 1
    # the beam: 140 + 40 px long pieces -> the largest holds 140 / 180 of the mask (times the
    # hue agreement, a little below 1 after 8-bit hue quantisation)
    assert 0.9 * 140 / 180 < by["beam"].confidence < 140 / 180 + 0.01
    assert by["beam"].bbox == (100, 180, 200, 20)


def test_colour_detector_bad_arguments():
    with pytest.raises(ValueError, match="hue_tolerance_deg"):
        jg.perception.ColourDetector({"a": 0, "b": 20}, hue_tolerance_deg=14)
    with pytest.raises(ValueError, match="rgb"):
        jg.perception.ColourDetector({"a": 0}).detect(np.zeros((10, 10), np.uint8))


def test_top_face_of_a_raised_box():
    cam = jg.perception.PinholeCamera.from_dfov(320, 240, 60.0)
    depth = np.full((240, 320), 0.30, np.float32)  # the tray bottom 30 cm away
    depth[100:140, 200:260] = 0.27  # a box 3 cm tall
    depth[100:140, 200:210] = np.nan  # no match at its left edge
    region = np.zeros((240, 320), bool)
    region[96:144, 196:264] = True  # the detector's mask spills over the edges
    face = jg.perception.top_face(depth, region, cam)
    assert face.depth_m == pytest.approx(0.27)
    ys, xs = np.nonzero(face.mask)
    assert ys.min() >= 100 and ys.max() < 140 and xs.min() >= 210 and xs.max() < 260
    np.testing.assert_allclose(
        face.p_cam, cam.backproject(np.array([xs.mean(), ys.mean()]), np.array(0.27))
    )
    assert 0.5 < face.valid_fraction < 1.0
    with pytest.raises(ValueError, match="no valid depth"):
        jg.perception.top_face(np.full((240, 320), np.nan, np.float32), region, cam)


# --- physics ---------------------------------------------------------------------------------
def test_push_moves_the_obstacle_away_from_the_target_in_physics():
    from jaxgrasp.sim import pick_place

    cell = clutter.ClutterCell()
    tx, ty = cell.cfg.tray_center
    cell.place({"sponge": (tx, ty, 0.0), "attractor": (tx, ty + 0.06, 0.0)})
    i_t, i_o = cell.class_index("sponge"), cell.class_index("attractor")
    t0, o0 = cell.object_pose(i_t)[:2], cell.object_pose(i_o)[:2]
    obs = jg.grasp.knn_obstacles(
        np.array([t0, o0], np.float32),
        np.array([0.04, 0.018], np.float32),
        0,
        span_radius=0.05,
        k=2,
    )
    assert bool(obs.is_obstacle[0])
    lo = np.array([tx - 0.09, ty - 0.11])
    hi = np.array([tx + 0.09, ty + 0.11])
    p = jg.grasp.plan_push(t0, o0, 0.018, float(obs.overlap[0]), lo, hi)
    world = pick_place.PickPlaceWorld.__new__(pick_place.PickPlaceWorld)  # physics only
    world.cell, world.cfg = cell, pick_place.WorldConfig()
    world.push(al.Plan(np.ones(8), push={"start": np.asarray(p.start), "end": np.asarray(p.end)}))
    t1, o1 = cell.object_pose(i_t)[:2], cell.object_pose(i_o)[:2]
    gap0, gap1 = np.linalg.norm(o0 - t0), np.linalg.norm(o1 - t1)
    assert gap1 > gap0 + 0.03  # the obstacle is off the target's circle now
    assert np.linalg.norm(t1 - t0) < 0.01  # and the target stayed where it was
    obs1 = jg.grasp.knn_obstacles(
        np.array([t1, o1], np.float32),
        np.array([0.04, 0.018], np.float32),
        0,
        span_radius=0.05,
        k=2,
    )
    assert not bool(obs1.is_obstacle[0])


@needs_egl
def test_episodes_end_to_end_and_resume(tmp_path):
    """Two whole episodes with action learning on the CPU (render, detect, localise, push,
    grasp, verify), logged; a run killed after the first resumes and gives the same records."""
    from jaxgrasp.experiments import action_learning as X

    cfg = X.Config(experiment="action-learning", n_episodes=2, n_objects=[4, 5], workers=1)
    log = tmp_path / "a.jsonl"
    eps = X.run_condition(cfg, "al", 2, str(log))
    assert len(eps) == 2
    for e in eps:
        assert 1 <= e["cycles"] <= 2 and len(e["attempts"]) == e["cycles"]
        assert e["label"] in clutter.CLASS_NAMES and 4 <= e["n_objects"] <= 5
        if e["success"]:
            assert e["success_cycle"] == e["cycles"]
        assert all(0 <= a["beta"] <= 100 for a in e["attempts"])
    # kill after the first episode, mid-way through writing the second line
    lines = log.read_text().splitlines()
    log.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    again = X.run_condition(cfg, "al", 2, str(log))
    strip = lambda e: {k: v for k, v in e.items() if k != "seconds"}  # noqa: E731
    assert [strip(e) for e in again] == [strip(e) for e in eps]
    assert len(log.read_text().splitlines()) == 2
    json.loads(log.read_text().splitlines()[1])


def test_config_validation():
    from jaxgrasp.experiments import action_learning as X

    with pytest.raises(ValueError, match="experiment"):
        X.Config(experiment="ik-mlp")
    with pytest.raises(ValueError, match="n_objects"):
        X.Config(experiment="action-learning", n_objects=[1, 12])
    with pytest.raises(ValueError, match="beta_p"):
        X.Config(experiment="action-learning", beta_p=101)
    with pytest.raises(ValueError, match="weights"):
        X.Config(experiment="action-learning", weights={"nope": 1.0})
    with pytest.raises(ValueError, match="cell has unknown keys"):
        X.Config(experiment="action-learning", cell={"pad_colour": 1})
    with pytest.raises(ValueError, match="world has unknown keys"):
        X.Config(experiment="action-learning", world={"palm": True})


def test_cell_overrides_reach_the_physics():
    """A config's ``cell`` entries build the world's CellConfig (YAML lists become tuples), its
    ``world`` entries the WorldConfig."""
    from jaxgrasp.experiments import action_learning as X

    cell = {"friction": 0.55, "tray_half": [0.1, 0.12]}
    cfg = X.Config(experiment="action-learning", cell=cell, world={"palm_check": True})
    world = X._world(cfg)
    assert world.cell.cfg.friction == 0.55 and world.cell.cfg.tray_half == (0.1, 0.12)
    assert world.cfg.palm_check
    # the default geom friction of the compiled model (MuJoCo reads it from the MJCF)
    floor = world.cell.model.geom_friction[:, 0]
    assert np.isclose(floor, 0.55).any()
    world.cell.close()


def test_pad_torsional_friction_option():
    """Torsional pads compile as condim-4 pads under elliptic cones; point contacts (the
    default) as condim 3 under pyramidal ones; a negative or non-finite value is refused."""
    import mujoco

    chain = jg.robots.load("melfa_rv3sd")
    for tors, condim, cone in ((0.0, 3, mujoco.mjtCone.mjCONE_PYRAMIDAL),
                               (0.005, 4, mujoco.mjtCone.mjCONE_ELLIPTIC)):  # fmt: skip
        cfg = clutter.CellConfig(pad_torsional_friction_m=tors)
        m = mujoco.MjModel.from_xml_string(clutter.cell_mjcf(chain, ["beam"], cfg))
        assert m.opt.cone == cone and m.geom("pad_l").condim[0] == condim
        if tors:
            assert np.isclose(m.geom("pad_l").friction[1], tors)
    for bad in (-0.001, float("nan")):
        with pytest.raises(ValueError, match="pad_torsional_friction_m"):
            clutter.cell_mjcf(chain, ["beam"], clutter.CellConfig(pad_torsional_friction_m=bad))


def test_rim_grasps_of_a_drawn_ring():
    """Rays from the hole's centre cross the band: p1 on the hole's edge (r 28 px), p2 on the
    outer edge (r 40 px), width 12 px; a disk (no hole) and a small hole give none."""
    from jaxgrasp.sim import pick_place as PP

    mask = np.zeros((200, 200), np.uint8)
    cv2.circle(mask, (100, 90), 40, 1, -1)
    cv2.circle(mask, (100, 90), 28, 0, -1)
    m = 0.001  # m / px
    g = PP.rim_grasps(mask.astype(bool), m, pad_area_m2=24e-3 * 8e-3, max_width_m=0.076)
    assert len(g) == 16
    for p1, p2, w in g:
        assert abs(np.hypot(*(p1 - [100, 90])) - 28.5) < 1.5
        assert abs(np.hypot(*(p2 - [100, 90])) - 40.5) < 1.5
        assert abs(w - 0.012) < 1.6e-3
    disk = np.zeros((200, 200), bool)
    disk[cv2.circle(np.zeros((200, 200), np.uint8), (100, 90), 40, 1, -1) > 0] = True
    assert PP.rim_grasps(disk, m, pad_area_m2=24e-3 * 8e-3, max_width_m=0.076) == []
    small = mask.copy()
    cv2.circle(small, (100, 90), 28, 1, -1)
    cv2.circle(small, (100, 90), 5, 0, -1)  # a hole smaller than two pads
    assert PP.rim_grasps(small.astype(bool), m, pad_area_m2=24e-3 * 8e-3, max_width_m=0.076) == []


def test_balanced_grasp_of_drawn_shapes():
    """Across two crossed bars, a box and a ring the balanced grasp goes through the centroid
    and its contacts are the local width (the band within a pad's length), not the whole
    extent; across two handles in a V it slides a pad's half length towards the narrow end,
    where the pads touch the wide end of their band at the centroid."""
    from jaxgrasp.sim import pick_place as PP

    def drawn(boxes, size=240):
        mask = np.zeros((size, size), np.uint8)
        for centre, wh, ang in boxes:
            cv2.fillConvexPoly(mask, np.round(cv2.boxPoints((centre, wh, ang))).astype(np.int32), 1)
        return mask.astype(bool)

    cross = drawn([((120.0, 120.0), (200.0, 10.0), a) for a in (15.0, -15.0)])
    p1, p2, w = PP.balanced_grasp(cross, (120.0, 120.0), np.pi / 2, 0.001, 0.006)
    # the band |x - 120| <= 6 px: the bars' half width 5 px / cos 15 deg + 6 px * tan 15 deg
    half = 5 / np.cos(np.deg2rad(15)) + 6 * np.tan(np.deg2rad(15))
    assert abs(w - 2 * (half + 0.5) * 0.001) < 2.5e-3
    assert abs(p1[0] - 120) < 1e-9 and abs(p2[0] - 120) < 1e-9 and p1[1] < 120 < p2[1]
    assert w < 0.5 * np.ptp(np.nonzero(cross)[0]) * 0.001
    box = drawn([((120.0, 120.0), (100.0, 30.0), 0.0)])
    p1, p2, w = PP.balanced_grasp(box, (120.0, 120.0), np.pi / 2, 0.001, 0.012)
    assert abs(p1[0] - 120) < 1e-9 and abs(w - 0.031) < 1.5e-3
    ring = np.zeros((240, 240), np.uint8)
    cv2.circle(ring, (120, 120), 60, 1, -1)
    cv2.circle(ring, (120, 120), 45, 0, -1)
    p1, p2, w = PP.balanced_grasp(ring.astype(bool), (120.0, 120.0), 0.0, 0.001, 0.012)
    assert abs(p1[1] - 120) < 1e-9 and abs(w - 0.121) < 1.5e-3
    # the V: handles 100 x 12 px at y = 120 +- 15, 7 deg apart either way, narrow at +x
    vee = drawn([((120.0, 135.0), (100.0, 12.0), -7.0), ((120.0, 105.0), (100.0, 12.0), 7.0)])
    ys, xs = np.nonzero(vee)
    c = (xs.mean(), ys.mean())
    p1, p2, w = PP.balanced_grasp(vee, c, np.pi / 2, 0.001, 0.012)
    assert abs(p1[0] - c[0] - 12.0) <= 1.0 and abs(p2[0] - p1[0]) < 1e-9
    assert PP.balanced_grasp(np.zeros((10, 10), bool), (5.0, 5.0), 0.0, 0.001, 0.006) is None


def test_turned_balanced_grasps_of_drawn_shapes():
    """Across two crossed bars every turned grasp goes through the crossing (the centroid) and
    its width is the chord there: for a bar of half width h at angle a to the jaws' normal the
    line through the centre leaves it at h / cos(a), so turned grasps get wider; turns whose
    chord exceeds ``max_width_m`` are left out. For two handles in a V (the balanced grasp slides
    off the centroid) no turned grasp is given. Bad arguments are named."""
    from jaxgrasp.sim import pick_place as PP

    def drawn(boxes, size=240):
        mask = np.zeros((size, size), np.uint8)
        for centre, wh, ang in boxes:
            cv2.fillConvexPoly(mask, np.round(cv2.boxPoints((centre, wh, ang))).astype(np.int32), 1)
        return mask.astype(bool)

    bar = drawn([((120.0, 120.0), (200.0, 20.0), 0.0)])  # half width 10 px along y
    out = PP.balanced_grasps(bar, (120.0, 120.0), np.pi / 2, 0.001, 0.006, turn_rad=0.3, turns=2)
    assert [round(t, 6) for _, t in out] == [0.0, 0.3, 0.3, 0.6, 0.6]
    for (p1, p2, w), t in out:
        assert np.linalg.norm(0.5 * (p1 + p2) - 120.0) <= 1.5  # through the centroid
        # a balanced grasp's width is the outermost pad contacts': the chord through the centre
        # plus what the pad band (6 px either side) adds along a slanted edge
        chord = 2 * 10.5 / np.cos(t) + 2 * 6 * np.tan(t)
        assert abs(w / 0.001 - chord) <= 3.0, (t, w, chord)
    narrow = PP.balanced_grasps(
        bar, (120.0, 120.0), np.pi / 2, 0.001, 0.006, turn_rad=0.3, turns=2, max_width_m=0.03
    )
    assert [round(t, 6) for _, t in narrow] == [0.0, 0.3, 0.3]
    vee = drawn([((120.0, 135.0), (100.0, 12.0), -7.0), ((120.0, 105.0), (100.0, 12.0), 7.0)])
    ys, xs = np.nonzero(vee)
    out = PP.balanced_grasps(
        vee, (xs.mean(), ys.mean()), np.pi / 2, 0.001, 0.012, turn_rad=0.3, turns=2
    )
    assert len(out) == 1 and out[0][1] == 0.0
    assert PP.balanced_grasps(np.zeros((10, 10), bool), (5.0, 5.0), 0.0, 0.001, 0.006) == []
    with pytest.raises(ValueError, match="turns"):
        PP.balanced_grasps(bar, (120.0, 120.0), 0.0, 0.001, 0.006, turns=-1)
    with pytest.raises(ValueError, match="turn_rad"):
        PP.balanced_grasps(bar, (120.0, 120.0), 0.0, 0.001, 0.006, turn_rad=np.nan)
    with pytest.raises(ValueError, match="max_width_m"):
        PP.balanced_grasps(bar, (120.0, 120.0), 0.0, 0.001, 0.006, max_width_m=np.nan)


def test_turned_balanced_grasps_hold_scissors_and_not_pliers_in_physics():
    """The oracle is MuJoCo: scissors alone in the tray, grasped through their crossing with the
    jaws turned 30 deg from the minor axis (as ``balanced_grasps`` plans from their drawn top
    view), are held and carried into the bin; pliers grasped through their centroid turned the
    same way swing out, which is why ``balanced_grasps`` turns only shapes balanced about their
    centroid."""
    from jaxgrasp.sim import pick_place as PP

    cell = clutter.ClutterCell()
    g = cell.gripper
    res = 0.0005
    held = {}
    for name in ("scissors", "pliers"):
        mask = clutter.CLASSES[name].footprint_mask(res, 256)  # origin at (128, 128)
        ys, xs = np.nonzero(mask)
        c = np.array([xs.mean(), ys.mean()])
        turned = PP.balanced_grasps(mask, c, np.pi / 2, res, g.pad_half[0], turn_rad=0.52, turns=1)
        assert len(turned) == (3 if name == "scissors" else 1)
        p1, p2, w = PP.balanced_grasp(mask, c, np.pi / 2 + 0.52, res, g.pad_half[0])
        off = (0.5 * (p1 + p2) - 128) * res  # the grasp centre in the object frame [m]
        i = cell.class_index(name)
        for yaw in (0.4, -2.0):
            cell.place({name: (0.38, 0.0, yaw)})
            x0, y0 = cell.object_pose(i)[:2]
            rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            x, y = np.array([x0, y0]) + rot @ off
            # the gripper's y axis (its closing) at the turned direction
            held[name, yaw] = _grasp_and_carry(cell, i, x, y, yaw + 0.52, w)
    cell.close()
    assert held == {(n, y): n == "scissors" for n in ("scissors", "pliers") for y in (0.4, -2.0)}


@needs_egl
def test_balanced_grasps_are_not_turned_for_a_partly_hidden_target():
    """The oracle is MuJoCo's layout: with ``balanced_turns_min_seen``, a wrench alone in the
    tray (its mask covers its footprint) gets the slip correction's balanced grasp turned; with
    a sponge laid across its bar, covering 60 mm of it, it does not (the mask's centroid is off
    the wrench's centre of mass), unless the setting is 0."""
    from jaxgrasp.sim import pick_place

    cfg = pick_place.WorldConfig(balanced_turns=3, balanced_turns_min_seen=0.8)
    world = pick_place.PickPlaceWorld(clutter.ClutterCell(), cfg)
    cell = world.cell
    turned = []
    balanced = world._balanced
    world._balanced = lambda *a, turn=True: turned.append(turn) or balanced(*a, turn=turn)
    fixes, failed = frozenset({"slip", "orientation"}), frozenset({"slip"})
    for hidden in (False, True):
        world.new_episode(np.random.default_rng(0), 2)
        cell.place({"wrench": (0.38, 0.0, 0.0), "sponge": (0.58, 0.1, 0.0)}, settle_s=0.05)
        if hidden:
            _lay_across(cell, "sponge", -0.03, 0.0)
            assert "sponge" in cell.resting_on(cell.class_index("wrench"))
        world.target = cell.class_index("wrench")
        world.plan(fixes, failed, close_view=False)
        assert turned[-1] == (not hidden), hidden
    world.cfg = dataclasses.replace(cfg, balanced_turns_min_seen=0.0)
    world.plan(fixes, failed, close_view=False)
    assert turned[-1]
    cell.close()


def test_footprint_areas_of_the_classes():
    # closed forms: a disc, boxes, two crossed blades (their overlap a rhombus), a capsule pair
    res = 0.0005
    cl = clutter.CLASSES
    assert cl["attractor"].footprint_area_m2 == pytest.approx(np.pi * 0.018**2, rel=0.03)
    assert cl["beam"].footprint_area_m2 == pytest.approx(0.12 * 0.024, rel=0.05)
    assert cl["sponge"].footprint_area_m2 == pytest.approx(0.09 * 0.06, rel=0.03)
    blades = 2 * 0.11 * 0.01 - 0.01 * 0.01 / np.sin(0.52)
    assert cl["scissors"].footprint_area_m2 == pytest.approx(blades, rel=0.05)
    m = cl["screwdriver"].footprint_mask(res)
    ys, xs = np.nonzero(m)  # round ends: from the handle's -0.035 - 0.035 - 0.013 m to the
    # shaft's 0.05 + 0.045 + 0.004 m along x, 26 mm across the handle
    assert (xs.max() - xs.min() + 1) * res == pytest.approx(0.182, abs=2 * res)
    assert (ys.max() - ys.min() + 1) * res == pytest.approx(0.026, abs=2 * res)
    with pytest.raises(ValueError, match="res_m"):
        cl["beam"].footprint_mask(0.0)


def _grasp_and_carry(
    cell, i: int, x: float, y: float, yaw: float, width_m: float, squeeze_gain: float = 1.0
) -> bool:
    """Grasp at (x, y) [m] with the gripper's closing axis at world ``yaw`` [rad], the jaws open
    24 mm wider than ``width_m``, the pads' centre 23 mm up, the fingers' gain scaled by
    ``squeeze_gain``; lift, carry to the bin, release. Returns whether object i lies in the bin."""
    g = cell.gripper
    f_open = max(0.0, 0.5 * (g.max_opening - (width_m + 0.024)))
    f_sq = 0.5 * g.max_opening + 0.02
    seg = clutter.Segment
    bx, by = cell.cfg.bin_center
    cell.execute(
        (x, y, 0.16, yaw, f_open),
        [
            seg((x, y, 0.023, yaw, f_open), 0.5),
            seg((x, y, 0.023, yaw, f_sq), 0.4),
            seg((x, y, 0.18, yaw, f_sq), 0.8),
            seg((bx, by, 0.18, yaw, f_sq), 1.3),
            seg((bx, by, 0.1, yaw, 0.0), 0.3),
        ],
        squeeze_gain=squeeze_gain,
    )
    return cell.in_bin(i)


def test_a_harder_squeeze_holds_scissors_grasped_off_their_crossing_in_physics():
    """Why the slip correction squeezes harder (``WorldConfig.slip_squeeze_gain``): the oracle is
    MuJoCo, scissors alone in the tray, grasped across their blades 15 mm along the bisector
    from the crossing (the centre of mass) at two yaws. With the gripper's own gain the blades
    turn out of the pads in the lift; with twice the gain the pads' friction holds the turning
    moment and the scissors reach the bin. The gain applies to that trajectory alone."""
    cell = clutter.ClutterCell()
    res = 0.0005
    mask = clutter.CLASSES["scissors"].footprint_mask(res, 256)  # origin at (128, 128)
    s = 0.015
    ys = np.nonzero(mask[:, int(round(128 + s / res))])[0]
    w = (np.ptp(ys) + 1) * res  # the blades' extent across the bisector there
    i = cell.class_index("scissors")
    acts = cell._finger_actuators
    kp0 = cell.model.actuator_gainprm[acts, 0].copy()
    held = {}
    for gain in (1.0, 2.0):
        for yaw in (0.4, -2.0):
            cell.place({"scissors": (0.38, 0.0, yaw)})
            x0, y0 = cell.object_pose(i)[:2]
            x, y = x0 + s * np.cos(yaw), y0 + s * np.sin(yaw)
            held[gain, yaw] = _grasp_and_carry(cell, i, x, y, yaw, w, squeeze_gain=gain)
            np.testing.assert_array_equal(cell.model.actuator_gainprm[acts, 0], kp0)
    with pytest.raises(ValueError, match="squeeze_gain"):
        cell.execute((0.38, 0.0, 0.16, 0.0, 0.0), [], squeeze_gain=0.0)
    cell.close()
    assert held == {(g, y): g == 2.0 for g in (1.0, 2.0) for y in (0.4, -2.0)}


def test_balanced_grasp_holds_pliers_where_the_centroid_grasp_slips_in_physics():
    """The oracle is MuJoCo: pliers alone in the tray, grasped across their handles from their
    drawn top view, at the mask's centroid (the pads touch the handles only at the V's wide end:
    the pliers swing out of the jaws) and where ``balanced_grasp`` puts it (held and carried
    into the bin), at two orientations."""
    from jaxgrasp.sim import pick_place as PP

    cell = clutter.ClutterCell()
    res = 0.0005
    mask = clutter.CLASSES["pliers"].footprint_mask(res, 256)
    ys, xs = np.nonzero(mask)
    c = np.array([xs.mean(), ys.mean()])
    p1, p2, w = PP.balanced_grasp(mask, c, np.pi / 2, res, cell.gripper.pad_half[0])
    shift_m = (0.5 * (p1 + p2) - c)[0] * res  # along the handles, towards the narrow end
    assert 0.008 < shift_m < 0.016
    i = cell.class_index("pliers")
    held = {}
    for yaw in (0.4, -2.0):
        for name, s in (
            ("centroid", (c[0] - 128) * res),
            ("balanced", (c[0] - 128) * res + shift_m),
        ):
            cell.place({"pliers": (0.38, 0.0, yaw)})
            x0, y0 = cell.object_pose(i)[:2]
            x, y = x0 + s * np.cos(yaw), y0 + s * np.sin(yaw)
            # the gripper's y axis (its closing) across the V
            held[name, yaw] = _grasp_and_carry(cell, i, x, y, yaw, w)
    cell.close()
    assert held == {(n, y): n == "balanced" for n in ("centroid", "balanced") for y in (0.4, -2.0)}


def test_contact_quality_closed_forms():
    """A line across a box's parallel faces at angle a to their normals scores cos(a) (1 across
    them); rim grasps of a ring push along its radii (1); a point away from any edge scores 0."""
    from jaxgrasp.sim import pick_place as PP

    box = np.zeros((120, 120), bool)
    box[20:100, 40:70] = True  # faces at x = 39.5 and x = 69.5
    for a in (0.0, 0.2, 0.5):
        dy = 30.0 * np.tan(a)
        q = PP.contact_quality(box, (39.5, 60.0 - dy / 2), (69.5, 60.0 + dy / 2))
        assert q == pytest.approx(np.cos(a), abs=0.01)
    assert PP.contact_quality(box, (10.0, 10.0), (20.0, 10.0)) == 0.0
    ring = np.zeros((200, 200), np.uint8)
    cv2.circle(ring, (100, 90), 40, 1, -1)
    cv2.circle(ring, (100, 90), 28, 0, -1)
    rims = PP.rim_grasps(ring.astype(bool), 0.001, pad_area_m2=24e-3 * 8e-3, max_width_m=0.076)
    assert min(PP.contact_quality(ring.astype(bool), p1, p2) for p1, p2, _ in rims) > 0.98
    with pytest.raises(ValueError, match="p1 and p2"):
        PP.contact_quality(box, (np.nan, 1.0), (2.0, 2.0))
    with pytest.raises(ValueError, match="smoothing_px"):
        PP.contact_quality(box, (1.0, 1.0), (2.0, 2.0), smoothing_px=0.0)


def test_grasp_candidates_bad_input():
    from jaxgrasp.sim import pick_place as PP

    with pytest.raises(ValueError, match="mask"):
        PP.rim_grasps(np.zeros((4, 4, 3), bool), 0.001, pad_area_m2=1e-4, max_width_m=0.07)
    with pytest.raises(ValueError, match="m_per_px"):
        PP.rim_grasps(np.zeros((4, 4), bool), 0.0, pad_area_m2=1e-4, max_width_m=0.07)
    with pytest.raises(ValueError, match="finite"):
        PP.balanced_grasp(np.zeros((4, 4), bool), (np.nan, 1.0), 0.0, 0.001, 0.006)
    with pytest.raises(ValueError, match="pad_half_length_m"):
        PP.balanced_grasp(np.ones((4, 4), bool), (1.0, 1.0), 0.0, 0.001, 0.0)


@needs_egl
def test_pads_landing_on_a_neighbour_lower_the_clearance_and_push_it():
    """With the corrections the obstacle clearance is the share of the planned pads' footprints
    (and the palm's) off other objects. A pen along a beam, 36 mm off its axis: the pads of the
    grasp across the beam (inner faces 24 mm out, 8 mm thick) land on it (clearance < 0.9) and
    the push moves the pen away from the beam. An attractor (r 18 mm) off the beam's side, 45 mm
    along it: inside the kNN circles with the wider obstacle margin (their clearance would be
    0.75), off the pads (clearance 1)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    k = al.INDICATORS.index("obstacle_clearance")
    fixes = frozenset({"orientation", "obstacle"})
    for name, xy in (("correction_pen", (0.38, 0.036)), ("attractor", (0.425, 0.035))):
        world.new_episode(np.random.default_rng(0), 2)
        world.cell.place({"beam": (0.38, 0.0, 0.0), name: (*xy, 0.0)})
        world.target = world.cell.class_index("beam")
        plan = world.plan(fixes, frozenset(), close_view=False)
        assert plan is not None
        if name == "correction_pen":
            assert plan.indicators[k] < 0.9
            assert plan.push is not None and plan.push["label"] == name
            assert plan.push["end"][1] > plan.push["start"][1] > 0.0  # away from the beam
        else:
            assert plan.indicators[k] == 1.0
    # with palm_check: the palm (the bar that carries the fingers) reaches 58 mm each way along
    # the closing direction, its underside 20 mm above the pads' centre: an attractor (60 mm
    # tall) 70 mm beside the scissors, off the pads and outside the kNN circles, stands under
    # its end: the plan names it, lowers the clearance and pushes it away, the rear pad
    # starting beyond the scissors; at 100 mm it is out of reach: no push; without palm_check
    # (the default) the plan does not look
    _palm_layout(world, 0.07)
    plan = world.plan(fixes, frozenset(), close_view=False)
    assert plan.info["palm_seen"] is None and plan.push is None
    world.cfg = dataclasses.replace(world.cfg, palm_check=True)
    plan = world.plan(fixes, frozenset(), close_view=False)
    assert plan.info["palm_seen"] == "attractor" and plan.indicators[k] < 1.0
    pu = plan.push
    assert pu is not None and pu["label"] == "attractor" and "then" not in pu
    assert pu["end"][1] > pu["start"][1] > 0.03
    _palm_layout(world, 0.10)
    plan = world.plan(fixes, frozenset(), close_view=False)
    assert plan.info["palm_seen"] is None and plan.push is None and plan.indicators[k] == 1.0
    world.cell.close()


def _palm_layout(world, attractor_y: float):
    """Scissors at (0.38, 0) along x, an attractor (60 mm tall) at (0.38, attractor_y)."""
    world.new_episode(np.random.default_rng(0), 2)
    world.cell.place({"scissors": (0.38, 0.0, 0.0), "attractor": (0.38, attractor_y, 0.0)})
    world.target = world.cell.class_index("scissors")


@needs_egl
@pytest.mark.slow  # ~40 s on 2 cores: two grasps and a push in physics
def test_the_palm_push_lets_the_descent_reach_its_height():
    """The oracle is MuJoCo, in the palm layout of the test above: without the push the
    descent stops on the attractor (more than blocked_descent_m high: an obstacle failure);
    after the plan's push the attractor stands out of reach, the plan sees the palm clear and
    the descent reaches its height."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(
        clutter.ClutterCell(), pick_place.WorldConfig(palm_check=True)
    )
    cell, cfg = world.cell, world.cfg
    fixes = frozenset({"orientation", "obstacle"})
    for push in (False, True):
        _palm_layout(world, 0.07)
        plan = world.plan(fixes, frozenset(), close_view=False)
        if push:
            world.push(plan)
            assert cell.object_pose(cell.class_index("attractor"))[1] > 0.07 + 0.02
            plan = world.plan(fixes, frozenset(), close_view=False)
            assert plan.info["palm_seen"] is None
        out = world.grasp(plan)
        stop = out.info["descent_z"] - out.info["descent_z_cmd"]
        if push:
            assert stop < cfg.blocked_descent_m
        else:
            assert stop > cfg.blocked_descent_m and out.cause == "obstacle"
    cell.close()


def test_chained_pushes_keep_their_order():
    from jaxgrasp.sim import pick_place

    a, b, c = ({"label": n} for n in "abc")
    assert pick_place._chain(None, a) == a
    chain = pick_place._chain(pick_place._chain(a, b), c)
    assert [chain["label"], chain["then"]["label"], chain["then"]["then"]["label"]] == list("abc")
    assert "then" not in a  # the pushes themselves are not changed
    assert pick_place._chain(a, None) == a
    # less the pushes of one neighbour (a lift takes it away): the others keep their order
    rest = pick_place._without(pick_place._chain(chain, {"label": "b", "k": 2}), "b")
    assert rest == {"label": "a", "then": {"label": "c"}}
    assert pick_place._without(a, "a") is None and pick_place._without(None, "a") is None


def _lay_across(cell, other: str, along_m: float, blade: float) -> None:
    """Lay ``other`` across the scissors' blade at angle ``blade`` [rad], ``along_m`` from the
    scissors' origin at (0.38, 0), resting on the blade (8 mm thick), and let it settle."""
    a = cell._obj_qadr[cell.class_index(other)]
    q = blade + np.pi / 2
    z = 0.008 + clutter.CLASSES[other].half_height + 0.002
    xy = [0.38 + along_m * np.cos(blade), along_m * np.sin(blade)]
    cell.data.qpos[a : a + 7] = [*xy, z, np.cos(q / 2), 0, 0, np.sin(q / 2)]
    cell.step(0.5)


def _beam_on_blade(world, yaw: float, blade: float) -> None:
    """A new two-object episode: the scissors at (0.38, 0) with yaw ``yaw`` [rad], the target,
    and a beam laid across their blade at angle ``blade`` 30 mm from the crossing, resting on
    it."""
    cell = world.cell
    world.new_episode(np.random.default_rng(0), 2)
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": (0.58, 0.1, 0.0)}, settle_s=0.05)
    _lay_across(cell, "beam", 0.03, blade)
    s = cell.class_index("scissors")
    assert cell.resting_on(s) == ["beam"]
    world.target = s


@needs_egl
def test_a_neighbour_resting_on_the_target_is_pushed_off_above_it_after_a_slip():
    """The oracle is MuJoCo: a beam laid across one blade of the scissors, 30 mm from their
    crossing, pins that blade: the slip correction's grasp slips with the beam on it. The
    plan's pin push (its top stands a blade's thickness above its class's height, and it
    touches the scissors' mask) runs along the blade, away from the scissors, the pad above
    the blade; after it nothing rests on the scissors and the grasp holds. A beam beside the
    scissors on the tray is no pin (no raised push)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    cell = world.cell
    fixes = frozenset({"slip", "orientation"})
    yaw, blade = 0.4, 0.4 + 0.26  # the scissors' +yaw blade
    s = cell.class_index("scissors")
    held = {}
    for push in (False, True):
        _beam_on_blade(world, yaw, blade)
        plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        pu = plan.push
        pu = pu if pu is None or "z_pad" in pu else pu.get("then")  # after any kNN push
        assert pu is not None and pu["label"] == "beam" and pu["z_pad"] > 0.008 + 0.004
        u = (pu["end"] - pu["start"]) / np.linalg.norm(pu["end"] - pu["start"])
        assert u @ np.array([np.cos(blade), np.sin(blade)]) > 0.9  # along the blade, outwards
        if push:
            world._push_one(pu)  # the pin push alone
            assert cell.resting_on(s) == []
            plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
        held[push] = world.grasp(plan).verified
    assert held == {False: False, True: True}
    world.new_episode(np.random.default_rng(0), 2)
    side = (0.38 - 0.05 * np.sin(yaw), 0.05 * np.cos(yaw), yaw)
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": side})
    world.target = s
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    assert plan.push is None or ("z_pad" not in plan.push and "then" not in plan.push)
    cell.close()


@needs_egl
def test_a_neighbour_resting_on_the_target_is_lifted_off_and_set_aside_with_pin_removal():
    """The oracle is MuJoCo: with ``pin_removal`` the beam laid across a blade of the scissors
    (as above) is picked up and set down on the table outside the tray view instead of
    pushed: nothing rests on the scissors afterwards (ground truth contacts), the beam lies
    at ``aside_xy`` and is no longer detected in the tray view, the arm reaches that place,
    and the grasp holds."""
    from jaxgrasp.sim import pick_place

    cfg = pick_place.WorldConfig(pin_removal=True)
    world = pick_place.PickPlaceWorld(clutter.ClutterCell(), cfg)
    cell = world.cell
    fixes = frozenset({"slip", "orientation"})
    yaw, blade = 0.4, 0.4 + 0.26
    s, b = cell.class_index("scissors"), cell.class_index("beam")
    _beam_on_blade(world, yaw, blade)
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    pick = plan.push  # the lift first, and no kNN push of the beam it takes away
    assert pick["remove"] and pick["label"] == "beam" and "then" not in pick
    world.push(plan)
    assert world._set_aside_count == 1
    assert cell.resting_on(s) == []
    aside = world.aside_xy(0)
    assert np.linalg.norm(cell.object_pose(b)[:2] - aside) < 0.04
    assert world._reachable(aside, 0.08, 0.0)
    q_tray, _ = world._tray_q
    seen = {d.label for d in world.detector.detect(cell.render(q_tray, rgb_only=True).rgb)}
    assert "beam" not in seen and "scissors" in seen
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    assert world.grasp(plan).verified
    cell.close()


@needs_egl
def test_resting_on_names_the_objects_lying_on_a_target():
    """The oracle is the layout: a beam laid across a blade of the scissors rests on them, a
    beam beside them on the tray does not, and nothing rests on the beam."""
    cell = clutter.ClutterCell()
    yaw = 0.4
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": (0.58, 0.1, 0.0)}, settle_s=0.05)
    _lay_across(cell, "beam", 0.03, yaw + 0.26)
    s, b = cell.class_index("scissors"), cell.class_index("beam")
    assert cell.resting_on(s) == ["beam"] and cell.resting_on(b) == []
    cell.place({"scissors": (0.38, 0.0, yaw), "beam": (0.38 - 0.05 * np.sin(yaw), 0.05, yaw)})
    assert cell.resting_on(s) == []
    with pytest.raises(ValueError, match="i must be"):
        cell.resting_on(len(cell.classes))
    cell.close()


@needs_egl
def test_two_neighbours_resting_on_the_target_are_pushed_off_in_turn():
    """The oracle is MuJoCo: a beam across one blade of the scissors and a correction pen
    across the other: the cycle's push pushes one pin, looks again, and pushes the other, so
    that nothing rests on the scissors (ground truth contacts) and the grasp holds. At the
    gripper's own squeeze: twice it (the thin-target default) presses this 13 mm-wide grasp of
    the blades out of the pads in the carry (1.5 holds; README, the squeeze's trade)."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(
        clutter.ClutterCell(), pick_place.WorldConfig(slip_squeeze_gain=1.0)
    )
    cell = world.cell
    fixes = frozenset({"slip", "orientation"})
    yaw = 0.4
    world.new_episode(np.random.default_rng(0), 3)
    layout = {"scissors": (0.38, 0.0, yaw), "beam": (0.58, 0.1, 0.0)}
    cell.place({**layout, "correction_pen": (0.58, -0.1, 0.0)}, settle_s=0.05)
    _lay_across(cell, "beam", 0.03, yaw + 0.26)
    _lay_across(cell, "correction_pen", 0.035, yaw - 0.26)
    s = cell.class_index("scissors")
    assert cell.resting_on(s) == ["beam", "correction_pen"]
    world.target = s
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    world.push(plan)
    assert world._pin_pushes >= 2  # one pin each, then a look that may push again
    assert cell.resting_on(s) == []
    plan = world.plan(fixes, frozenset({"slip"}), close_view=False)
    assert world.grasp(plan).verified
    cell.close()


@needs_egl
def test_a_target_dropped_in_the_carry_is_found_by_the_slip_search():
    """A target on the table between the tray and the bin (where a carry drops it) is outside
    the tray view: not detected without corrections, found and localised (to within 1 cm of
    the ground truth) with the slip correction's search of the carry path."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    world.cell.place({"wrench": (0.13, 0.25, 0.5), "sponge": (0.38, 0.0, 0.0)})
    world.target = world.cell.class_index("wrench")
    truth = world.cell.object_pose(world.target)[:2]
    assert world.plan(frozenset(), frozenset(), close_view=False) is None
    plan = world.plan(frozenset({"slip"}), frozenset({"slip"}), close_view=False)
    assert plan is not None
    assert np.linalg.norm(np.asarray(plan.info["truth_xy"]) - truth) < 1e-9
    assert np.linalg.norm(np.asarray(plan.grasp["xy"]) - truth) < 0.01
    world.cell.close()


@needs_egl
def test_a_descent_blocked_by_a_neighbour_is_an_obstacle_failure():
    """The oracle is MuJoCo: the grasp of lone pliers (10 mm thick; with the slip and
    orientation corrections, a grasp that holds them) is planned, then the layout
    changes under it. A beam (24 mm tall) beside the pliers under one pad: the descent stops
    on the beam's top, more than 10 mm above the commanded height, the jaws close on nothing
    above the pliers, and the failure is an obstacle. The pliers moved 60 mm away (nothing
    under the pads): the descent reaches its height (within the position servo's lag), the jaws
    close on nothing, and the failure is the position. The lone pliers: the descent reaches
    its height and the grasp holds."""
    from jaxgrasp.sim import pick_place

    world = pick_place.PickPlaceWorld(clutter.ClutterCell())
    cell = world.cell
    t = cell.class_index("pliers")
    pliers, away = (0.38, 0.0, 0.3), (0.58, 0.1, 0.0)
    fixes = frozenset({"slip", "orientation"})  # the grasp that holds lone pliers
    out = {}
    for name in ("lone", "beam_under_a_pad", "moved"):
        world.new_episode(np.random.default_rng(0), 2)
        cell.place({"pliers": pliers, "beam": away})
        world.target = t
        plan = world.plan(fixes, frozenset(), close_view=False)
        assert plan is not None
        g, yaw = plan.grasp, plan.grasp["yaw"]
        if name == "beam_under_a_pad":  # the beam's long axis across the jaws' axis
            jaw = np.array([-np.sin(yaw), np.cos(yaw)])  # the gripper's y axis (closing)
            d = 0.5 * g["opening"] + cell.gripper.pad_half[1] + 0.004
            cell.place({"pliers": pliers, "beam": (*(np.asarray(g["xy"]) + d * jaw), yaw)})
        if name == "moved":
            cell.place({"pliers": (0.38, -0.06, 0.3), "beam": away})
        out[name] = world.grasp(plan)
    lift = {k: o.info["descent_z"] - o.info["descent_z_cmd"] for k, o in out.items()}
    assert out["lone"].verified and lift["lone"] < 0.008
    assert not out["moved"].verified and out["moved"].cause == "position"
    assert lift["moved"] < 0.008
    o = out["beam_under_a_pad"]
    assert not o.verified and o.cause == "obstacle"
    assert lift["beam_under_a_pad"] > 0.01 and o.info["opening_close"] < 0.003
    cell.close()


def test_world_config_rejects_negative_and_non_finite_settings():
    from jaxgrasp.sim import pick_place

    assert pick_place.WorldConfig().blocked_descent_m == 0.01
    with pytest.raises(ValueError, match="blocked_descent_m"):
        pick_place.WorldConfig(blocked_descent_m=-0.01)
    with pytest.raises(ValueError, match="mu"):
        pick_place.WorldConfig(mu=float("nan"))
    with pytest.raises(ValueError, match="slip_squeeze_gain"):
        pick_place.WorldConfig(slip_squeeze_gain=0.0)


def test_squeeze_gain_only_after_a_slip_and_for_thin_targets():
    from jaxgrasp.sim.pick_place import WorldConfig, squeeze_gain

    slip, other = frozenset({"slip", "position"}), frozenset({"position"})
    every = WorldConfig(slip_squeeze_gain=2.0, slip_squeeze_max_top_m=0.0)
    assert squeeze_gain(every, slip, 0.05) == 2.0 and squeeze_gain(every, other, 0.008) == 1.0
    thin = WorldConfig(slip_squeeze_gain=2.0, slip_squeeze_max_top_m=0.015)
    assert squeeze_gain(thin, slip, 0.008) == 2.0  # scissors lying flat: 8 mm
    assert squeeze_gain(thin, slip, 0.026) == 1.0  # a screwdriver's handle: 26 mm
    assert squeeze_gain(WorldConfig(), slip, 0.008) == 2.0  # the default: thin targets
    assert squeeze_gain(WorldConfig(slip_squeeze_gain=1.0), slip, 0.008) == 1.0  # off
    # a class the catalogue knows: its height, not the stereo top (a screwdriver's shaft, 9 mm)
    assert squeeze_gain(thin, slip, 0.009, "screwdriver") == 1.0  # 26 mm high
    assert squeeze_gain(thin, slip, 0.036, "scissors") == 2.0  # 8 mm, read on a neighbour
    assert squeeze_gain(thin, slip, 0.008, "another_detector_label") == 2.0
