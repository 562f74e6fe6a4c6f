"""Paper D's assembly cell: the four-point homography (exact, against a known plane map and the
cell's camera), the tools' handle / shank geometry, joint 6 from the jaw's turn (MuJoCo's TCP
site as the oracle), the cell's layouts and its camera (MuJoCo's render as the oracle), and a
part grasped and handed over by exact IK (MuJoCo physics)."""

import numpy as np
import pytest

import jaxgrasp as jg
from jaxgrasp.grasp import assembly as A
from jaxgrasp.perception.camera import apply_homography, homography


def test_four_point_homography_is_exact():
    H_true = np.array([[0.9, 0.1, 30.0], [-0.05, 1.1, -12.0], [1e-4, 2e-4, 1.0]])
    src = np.array([[0, 0], [1280, 0], [1280, 720], [0, 720]], float)
    dst = apply_homography(H_true, src)
    H = homography(src, dst)
    np.testing.assert_allclose(H, H_true, rtol=1e-9, atol=1e-12)
    grid = np.stack(np.meshgrid(np.linspace(0, 1280, 9), np.linspace(0, 720, 5)), -1).reshape(-1, 2)
    np.testing.assert_allclose(apply_homography(H, grid), apply_homography(H_true, grid),
                               rtol=0, atol=1e-9)  # fmt: skip


def test_homography_bad_input_is_named():
    with pytest.raises(ValueError, match="at least 4 point pairs"):
        homography(np.zeros((3, 2)), np.zeros((3, 2)))
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="src_xy: three of the four points are collinear"):
        homography(collinear, np.eye(4, 2))
    with pytest.raises(ValueError, match="dst_xy: three"):
        homography(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), collinear)
    line = np.c_[np.arange(6.0), 2 * np.arange(6.0)]
    with pytest.raises(ValueError, match="src_xy: all points are collinear"):
        homography(line, np.eye(6, 2))
    # more than four points: a grid whose first row is collinear is fine
    g = np.stack(np.meshgrid(np.arange(3.0), np.arange(3.0)), -1).reshape(-1, 2)
    np.testing.assert_allclose(homography(g, 2 * g + 1), [[2, 0, 1], [0, 2, 1], [0, 0, 1]],
                               atol=1e-9)  # fmt: skip
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        apply_homography(np.eye(2), np.zeros((1, 2)))


def test_tool_geometry_gives_the_known_layouts_orientation():
    """A tool at yaw psi, its handle centred 5 cm behind its origin and its shank 5 cm ahead
    (the screwdriver of table_scenes.PAPER_D): the jaw closes across it, at the handle."""
    for psi in np.linspace(-np.pi, np.pi, 13):
        axis = np.array([np.cos(psi), np.sin(psi)])
        origin = np.array([0.38, -0.04])
        g = A.tool_grasp(origin - 0.05 * axis, origin + 0.05 * axis, 0.022)
        np.testing.assert_allclose(g.position_m, [*(origin - 0.05 * axis), 0.022], atol=1e-12)
        jaw = np.array([np.cos(g.jaw_yaw_rad), np.sin(g.jaw_yaw_rad)])
        assert abs(jaw @ axis) < 1e-12  # perpendicular to the tool
        assert -np.pi / 2 <= g.jaw_yaw_rad < np.pi / 2
    ring = A.rim_grasp((0.4, 0.3), 0.055, 0.02)
    np.testing.assert_allclose(np.hypot(*ring.position_m[:2]), 0.5 - 0.055, atol=1e-12)
    assert abs(A.half_turn(ring.jaw_yaw_rad - np.arctan2(0.3, 0.4))) < 1e-12  # radial
    assert np.isnan(A.centre_grasp((0.4, 0.0), 0.03).jaw_yaw_rad)
    with pytest.raises(ValueError, match="apart"):
        A.tool_grasp((0.4, 0.0), (0.4, 0.0), 0.02)
    with pytest.raises(ValueError, match="handle_xy"):
        A.tool_grasp((0.4, np.nan), (0.4, 0.1), 0.02)


def test_joint6_turns_the_jaw_and_nothing_else():
    """MuJoCo's TCP site on the e.DO's MJCF as the oracle: joint 6 from ``joint6_for_jaw``
    turns the jaw to the asked yaw (mod pi), keeps the TCP's position and approach axis."""
    import jax
    import jax.numpy as jnp
    import mujoco

    chain = jg.robots.load("edo")
    rng = np.random.default_rng(0)
    # vertical grasps (TCP z down) over the table in front of the robot
    r, a = rng.uniform(0.34, 0.44, 16), rng.uniform(-0.7, 0.7, 16)
    T = np.tile(np.diag([-1.0, 1.0, -1.0, 1.0]), (16, 1, 1))
    T[:, :3, 3] = np.c_[r * np.cos(a), r * np.sin(a), rng.uniform(0.02, 0.12, 16)]
    res = jg.ik(chain, jnp.asarray(T), key=jax.random.key(0))
    assert bool(np.all(res.success))
    q = np.asarray(res.q, np.float64)
    want = rng.uniform(-3.0, 3.0, 16)
    q6 = np.asarray(A.joint6_for_jaw(chain, q, want))
    assert np.all((q6 >= chain.lower[5]) & (q6 <= chain.upper[5]))
    m = jg.sim.load_model(chain)
    d = mujoco.MjData(m)
    site = m.site("tcp").id
    for k in range(16):
        d.qpos[:6] = q[k]
        mujoco.mj_kinematics(m, d)
        before_p, before_z = d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3)[:, 2].copy()
        d.qpos[5] = q6[k]
        mujoco.mj_kinematics(m, d)
        R = d.site_xmat[site].reshape(3, 3)
        np.testing.assert_allclose(d.site_xpos[site], before_p, atol=1e-9)
        np.testing.assert_allclose(R[:, 2], before_z, atol=1e-9)
        got = np.arctan2(R[1, 1], R[0, 1])
        assert abs(A.half_turn(got - want[k])) < 1e-6
    assert float(A.joint6_for_jaw(chain, q[0], np.nan)) == 0.0
    with pytest.raises(ValueError, match="6"):
        A.joint6_for_jaw(chain, q[:, :5], want)


def test_cell_camera_and_calibration(tmp_path):
    """The cell's camera model against MuJoCo's render (the marks' centroids), and the
    homography from the four marks over the whole table: exact from exact pixels, about a
    millimetre from the rendered ones."""
    from jaxgrasp.sim.assembly_cell import AssemblyCell

    cell = AssemblyCell()
    try:
        cell.place({})
        marks = np.asarray(cell.cfg.marks)
        uv_model = cell.project(np.c_[marks, np.full(4, 0.0002)])
        uv_render = cell.mark_pixels()
        np.testing.assert_allclose(uv_render, uv_model, atol=0.3)
        exact = homography(cell.project(np.c_[marks, np.zeros(4)]), marks)
        assert cell.table_error(exact)["max_m"] < 1e-9
        err = cell.table_error(cell.calibrate())
        assert err["n"] > 1000 and err["max_m"] < 2e-3, err
        assert cell.table_error(cell.calibrate(noise_px=2.0))["mean_m"] > err["mean_m"]
    finally:
        cell.close()


@pytest.mark.physics_pinned  # the outcome of the MuJoCo in constraints.txt
def test_every_part_is_grasped_and_handed_over_with_exact_ik():
    """MuJoCo physics: each of paper D's parts, laid at a random pose, is lifted and handed
    over when the arm reaches the grasp of grasp.assembly exactly (jg.ik, every waypoint
    vertical, joint 6 from the jaw's yaw); with the jaw never closing, nothing is lifted."""
    import jax
    import jax.numpy as jnp

    from jaxgrasp.sim import assembly_cell as ac

    cell = ac.AssemblyCell()
    chain = cell.chain
    rng = np.random.default_rng(3)
    try:
        for name in ac.PART_NAMES:
            r, a, yaw = rng.uniform(0.36, 0.42), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi)
            cell.place({name: (r * np.cos(a), r * np.sin(a), yaw)})
            g = ac.true_grasp(cell, name)
            T = np.tile(np.diag([-1.0, 1.0, -1.0, 1.0]), (4, 1, 1))  # TCP z down
            T[:, :3, 3] = [g.position_m + [0, 0, ac.REACH_ABOVE_M], g.position_m,
                           g.position_m + [0, 0, ac.REACH_ABOVE_M], cell.cfg.handover]  # fmt: skip
            q, prev = [], None
            for T_k in T:  # each waypoint from the last: one branch, no swing between them
                res = jg.ik(chain, jnp.asarray(T_k), key=jax.random.key(0), q_init=prev)
                assert bool(res.success), name
                q.append(np.asarray(res.q, np.float64))
                prev = res.q
            q = np.asarray(q)
            yaw_jaw = np.where(np.isnan(g.jaw_yaw_rad), 0.0, g.jaw_yaw_rad)
            q[:3, 5] = np.asarray(A.joint6_for_jaw(chain, q[:3], np.full(3, yaw_jaw)))
            out = cell.grasp_and_hand_over(name, *q)
            assert out.lifted and out.handed_over, (name, out)
        cell.place({"sheave": (0.4, 0.0, 0.0)})
        g = ac.true_grasp(cell, "sheave")
        T = np.diag([-1.0, 1.0, -1.0, 1.0])
        T[:3, 3] = g.position_m
        q = np.asarray(jg.ik(chain, jnp.asarray(T), key=jax.random.key(0)).q, np.float64)
        cell.step_to(q, 1.0)
        cell.step_to(q + [0, 0.2, 0, 0, 0, 0], 1.0)  # up and away, the jaw open
        assert abs(cell.object_pose("sheave")[2] - ac.OBJECTS[1].half_height) < 0.003
    finally:
        cell.close()


def test_cell_renders_label_parts_and_leave_distractors_out():
    """The assembly-d-distractors scene: every annotation is one of the seven classes, its box
    holds the camera model's projection of that label's parts' centre, and the distractors in
    the image are never annotated."""
    from jaxgrasp.experiments import assembly_data as ad
    from jaxgrasp.sim import assembly_cell as ac
    from jaxgrasp.sim import detection_data as dd

    renderer = dd.SCENES["assembly-d-distractors"]()
    try:
        assert renderer.distractors == (0, 3) and len(ad.CLASS_NAMES) == 7
        seen_distractor = False
        for k in range(3):
            rgb, anns = renderer.sample(np.random.default_rng(k), dd.Randomisation(objects=(4, 5)))
            cell = renderer.cell
            assert rgb.shape == (720, 1280, 3)
            seen_distractor |= any(n in cell.placed for n in ("allen_key", "wrench", "pliers"))
            assert {a["category"] for a in anns} <= set(ad.CLASS_NAMES)
            for name in cell.placed:
                if name not in ac.PART_NAMES:
                    continue
                for label, xy in ac.part_centres_xy(cell, name).items():
                    box = [a["bbox"] for a in anns if a["category"] == label]
                    assert len(box) == 1, (name, label)
                    x, y, w, h = box[0]
                    z = 0.5 * ac.OBJECTS[cell.names.index(name)].half_height
                    u, v = cell.project(np.array([*xy, z]))
                    assert x - 3 <= u <= x + w + 3 and y - 3 <= v <= y + h + 3, (label, box)
        assert seen_distractor
    finally:
        renderer.close()


@pytest.mark.slow  # ~30 s: a short MLP training and the refine's compile
def test_arm_joints_reach_a_requests_waypoints():
    """A request's four waypoints through the IK MLP (a short training of paper D's network)
    and ``ik_mlp.refine``: the refined TCP within 0.1 mm and 0.01 deg of every waypoint, judged
    by MuJoCo's TCP site; joint 4 at 0, the jaw turned as asked; the MLP's own errors reported
    as jg.fk measures them."""
    import jax
    import mujoco

    from jaxgrasp.experiments import assembly_pipeline as ap
    from jaxgrasp.learning import ik_mlp
    from jaxgrasp.learning.train import Trainer, TrainSettings

    chain = jg.robots.load("edo")
    task = ik_mlp.make_task(chain, fixed_joints={3: 0.0, 5: 0.0}, orientation_axis="z")
    model = ik_mlp.IKMLP(n_out=4)
    _, X, o = ik_mlp.dataset(task, jax.random.key(0), 2000)
    settings = TrainSettings(epochs=100, batch_size=250, learning_rate=3e-3)
    params = Trainer(model, task, settings, 2000).fit(0, (X, o), (X[:200], o[:200]),
                                                      progress=False).params  # fmt: skip
    grasp = A.tool_grasp((0.37, 0.02), (0.43, 0.05), 0.022)
    P, yaw = ap.waypoints(grasp, (0.0, 0.38, 0.2))
    alone = ap.arm_joints(model, params, task, P, yaw, refine_steps=0)
    refined = ap.arm_joints(model, params, task, P, yaw, refine_steps=5)
    m = jg.sim.load_model(chain)
    d = mujoco.MjData(m)
    site = m.site("tcp").id
    for k in range(4):
        for joints in (alone, refined):
            d.qpos[:6] = joints.q[k]
            mujoco.mj_kinematics(m, d)
            err = np.linalg.norm(d.site_xpos[site] - P[k])
            np.testing.assert_allclose(joints.pos_err_m[k], err, atol=2e-6)
        R = d.site_xmat[site].reshape(3, 3)  # the refined joints
        assert refined.pos_err_m[k] < 1e-4 and np.degrees(refined.rot_err_rad[k]) < 0.01
        assert abs(A.half_turn(np.arctan2(R[1, 1], R[0, 1]) - yaw[k])) < 1e-4
        assert refined.q[k, 3] == 0.0
    assert np.all(alone.pos_err_m > refined.pos_err_m)
    with pytest.raises(ValueError, match="positions_m"):
        ap.arm_joints(model, params, task, P[:, :2], yaw)
    with pytest.raises(ValueError, match="paper D"):
        ap.arm_joints(model, params, ik_mlp.make_task(chain), P, yaw)


@pytest.mark.slow  # ~20 s: the refinement's compile and two executions
@pytest.mark.physics_pinned  # the outcome of the MuJoCo in constraints.txt
def test_a_request_picks_the_part_asked_for_or_says_not_found():
    """The pipeline on a constructed scene with the segmentation as its detector and exact
    joints (a stand-in IK net whose prediction the refinement corrects): the requested tool is
    chosen among the others and a distractor, grasped and handed over; a part not on the table
    is "not found", nothing grasped; an unknown part name is refused."""
    import jax

    from jaxgrasp.experiments import assembly_pipeline as ap
    from jaxgrasp.learning import ik_mlp
    from jaxgrasp.sim import assembly_cell as ac

    cell = ac.AssemblyCell()
    try:
        cell.place({"screwdriver": (0.38, 0.06, 0.4), "ratchet": (0.37, -0.16, -1.2),
                    "bearing_cap": (0.32, 0.22, 0.0), "wrench": (0.4, -0.02, 1.4)})  # fmt: skip
        H = cell.calibrate()
        task = ik_mlp.make_task(cell.chain, fixed_joints={3: 0.0, 5: 0.0}, orientation_axis="z")
        model = ik_mlp.IKMLP(n_out=4, depth=1, width=8)
        params = model.init(jax.random.key(0), np.zeros((1, 6), np.float32))
        net = ap.IKNet(model, params, task)
        det = ap.TruthDetector(cell)
        out = ap.serve_request(cell, det, H, "screwdriver", net, refine_steps=60)
        assert out.found and out.chosen_objects == ("screwdriver", "screwdriver")
        assert out.grasp_error_m < 0.01 and out.tcp_pos_err_m < 1e-4, out
        assert out.handover.lifted and out.handover.handed_over, out.handover
        assert len(out.descent) == 4 and out.descent[0].tcp_height_m > out.descent[-1].tcp_height_m
        missing = ap.serve_request(cell, det, H, "sheave", net, refine_steps=60)
        assert not missing.found and missing.handover is None and missing.grasp is None
        with pytest.raises(ValueError, match="part must be one of"):
            ap.serve_request(cell, det, H, "hammer", net)
    finally:
        cell.close()


def test_random_layouts_keep_every_grasp_reachable():
    """Random layouts (parts and distractors apart): after settling, every part's grasp point
    lies where vertical grasps and the reaching pose above them are reachable, and every
    distractor lies wholly inside the camera's image (its rendered pixels off the border)."""
    from jaxgrasp.sim import assembly_cell as ac

    cell = ac.AssemblyCell()
    rng = np.random.default_rng(0)
    lo, hi = cell.cfg.grasp_r
    body = {o.name: cell.model.body(f"obj{i}").id for i, o in enumerate(ac.OBJECTS)}
    n_parts = n_distractors = 0
    for _ in range(12):
        poses = cell.random_layout(rng, 4, 2)
        cell.place(poses)
        seen = cell.model.geom_bodyid[np.maximum(cell.render(segmentation=True), 0)]
        for name in poses:
            if name in ac.PART_NAMES:
                n_parts += 1
                r = np.hypot(*ac.true_grasp(cell, name).position_m[:2])
                assert lo - 0.005 <= r <= hi + 0.005, (name, r)
            else:
                n_distractors += 1
                mask = seen == body[name]
                border = mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any()
                assert mask.sum() > 200 and not border, name
    assert n_parts >= 36 and n_distractors >= 20  # of 48 and 24 asked for
    cell.close()


def test_cell_bad_input_is_named():
    from jaxgrasp.sim import assembly_cell as ac

    cell = ac.AssemblyCell()
    with pytest.raises(ValueError, match="poses: unknown objects"):
        cell.place({"hammer": (0.4, 0.0, 0.0)})
    cell.place({"belt": (0.4, 0.0, 0.0)})
    with pytest.raises(ValueError, match="q_arm"):
        cell.step_to(np.zeros(5), 0.1)
    with pytest.raises(ValueError, match="q_arm"):
        cell.grasp_and_hand_over("belt", np.zeros(6), np.full(6, np.nan), np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="not on the table"):
        cell.grasp_and_hand_over("sheave", *np.zeros((4, 6)))
    with pytest.raises(ValueError, match="parts must be"):
        cell.random_layout(np.random.default_rng(0), 6, 0)
    with pytest.raises(ValueError, match="z_m"):
        A.centre_grasp((0.4, 0.0), np.nan)
