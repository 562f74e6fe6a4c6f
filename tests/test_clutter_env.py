"""The cluttered tray as a brax environment (the RL baseline): the MJX-ready cell keeps
the CPU cell's objects (no cylinder left, contacts capped), the scenes are the CPU cell's settled
drops, bad input is named; (slow) a scripted grasp lifts a beam only when the jaw closes (MuJoCo
physics as the oracle), and the RL reproduction runs, checkpoints and resumes."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from jaxgrasp.sim import clutter, clutter_env


def test_mjx_cell_has_every_class_and_no_colliding_cylinder():
    from mujoco import mjx
    from scipy.spatial import ConvexHull

    m = clutter_env.mjx_cell_model()
    colliding = (m.geom_contype | m.geom_conaffinity) > 0
    types = {mujoco.mjtGeom(t) for t in m.geom_type[colliding]}
    assert mujoco.mjtGeom.mjGEOM_CYLINDER not in types  # MJX 3.17: no cylinder-box collision
    assert mujoco.mjtGeom.mjGEOM_MESH not in types  # convex-mesh pairs: MJX's costliest
    for i in range(len(clutter.CLASS_NAMES)):
        assert m.body(f"obj{i}").id >= 0
    # the attractor (r 18 mm, 60 mm tall) keeps its cylinder for mass and inertia, colliding
    # with nothing, and collides through spokes whose hull is the 8-gon of the same area
    cyl = m.geom("obj0_g0")
    assert cyl.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and not colliding[cyl.id]
    ref = clutter.ClutterCell().model  # the CPU cell, real cylinders
    for name in ("obj0", "obj2"):
        np.testing.assert_allclose(m.body(name).mass, ref.body(name).mass, rtol=1e-12)
        np.testing.assert_allclose(m.body(name).inertia, ref.body(name).inertia, rtol=1e-9)
    corners = []
    for k in range(clutter_env.CYLINDER_SPOKES):
        g = m.geom(f"obj0_g0_spoke{k}")
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, g.quat)
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        corners.append(g.pos + (signs * g.size) @ rot.reshape(3, 3).T)
    corners = np.concatenate(corners) - cyl.pos
    assert np.allclose(np.ptp(corners[:, 2]), 0.06, atol=1e-9)
    hull = ConvexHull(corners[:, :2])
    assert len(hull.vertices) == 2 * clutter_env.CYLINDER_SPOKES
    np.testing.assert_allclose(hull.volume, np.pi * 0.018**2, rtol=1e-9)  # 2-D: the area
    d = mjx.make_data(mjx.put_model(m))
    # point-contact pads (condim 3 only: MJX keeps max_contacts per contact dimension)
    assert set(m.geom_condim.tolist()) == {3}
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert d._impl.contact.dist.shape[0] == clutter_env.CellPhysics().max_contacts


def test_scene_table_is_the_cpu_cells_drop():
    seed = 7
    sc = clutter_env.scene_table([seed])
    cell = clutter.ClutterCell()
    rng = np.random.default_rng(seed)
    target = cell.reset(rng, int(rng.integers(4, 9)))
    assert sc["target"][0] == target
    assert sc["active"][0].sum() == len(cell.active) and sc["active"][0][target]
    for i in cell.active:
        np.testing.assert_allclose(sc["obj_qpos"][0, i], cell.object_pose(i), atol=1e-6)
    assert cell.in_tray(target)  # (a neighbour may bounce over the wall, as in the CPU run)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="n_objects"):
        clutter_env.scene_table([0], n_objects=(0, 3))
    with pytest.raises(ValueError, match="seeds"):
        clutter_env.scene_table([])
    with pytest.raises(ValueError, match="scenes lacks"):
        clutter_env.ClutterGraspEnv({"obj_qpos": np.zeros((1, 10, 7))})
    beam = clutter_env.layout_scene({"beam": (0.38, 0.0, 0.0)})
    with pytest.raises(ValueError, match="finite"):
        clutter_env.ClutterGraspEnv({**beam, "obj_qpos": beam["obj_qpos"] * np.nan})
    with pytest.raises(ValueError, match="class indices"):
        clutter_env.ClutterGraspEnv({**beam, "target": np.array([12])})
    with pytest.raises(ValueError, match="reach"):
        clutter_env.ClutterGraspEnv(clutter_env.layout_scene({"beam": (0.38, 0.0, 0.0)}), reach=0)
    with pytest.raises(ValueError, match="iterations"):
        clutter_env.CellPhysics(iterations=0)
    with pytest.raises(ValueError, match="cylinders"):
        clutter_env.CellPhysics(cylinders="capsules")
    with pytest.raises(ValueError, match="timestep"):
        clutter_env.CellPhysics(timestep=0.0)


def test_mesh_cylinders_for_comparison():
    """CellPhysics(cylinders="mesh"): the 16-sided convex prisms, corners on the circle."""
    m = clutter_env.mjx_cell_model(physics=clutter_env.CellPhysics(cylinders="mesh"))
    assert mujoco.mjtGeom.mjGEOM_CYLINDER not in set(m.geom_type.tolist())
    g = m.geom("obj0_g0")
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_MESH
    n = 2 * clutter_env.CYLINDER_MESH_SIDES
    verts = m.mesh_vert[m.mesh_vertadr[g.dataid[0]] : m.mesh_vertadr[g.dataid[0]] + n]
    assert np.allclose(np.ptp(verts[:, 2]), 0.06, atol=1e-6)
    assert np.allclose(np.hypot(verts[:, 0], verts[:, 1]), 0.018, atol=1e-6)


def test_rl_config_checks():
    from jaxgrasp.experiments.action_learning_rl import Config

    with pytest.raises(ValueError, match="multiple of num_envs"):
        Config(experiment="action-learning-rl", num_envs=3, batch_size=4, num_minibatches=1)
    with pytest.raises(ValueError, match="num_evals"):
        Config(experiment="action-learning-rl", num_evals=1)
    with pytest.raises(ValueError, match="experiment"):
        Config(experiment="action-learning")
    with pytest.raises(ValueError, match="wall_budget_s"):
        Config(experiment="action-learning-rl", wall_budget_s=-1)
    # brax's epoch rounding: 10 M steps over 13 epochs of whole training steps (163,840 each)
    cfg = Config(experiment="action-learning-rl", num_timesteps=10_000_000, num_evals=14)
    assert cfg.epoch_env_steps == 5 * 163_840 and cfg.total_env_steps == 13 * 5 * 163_840


def test_rl_scene_cache(tmp_path):
    """Scenes are dropped once (into a folder made for them) and read back for the same seeds;
    other seeds drop afresh."""
    from jaxgrasp.experiments.action_learning_rl import Config, cached_scenes
    from jaxgrasp.sim import clutter_env

    cfg = Config(experiment="action-learning-rl", n_train_scenes=2, n_eval_scenes=1,
                 scene_workers=1)  # fmt: skip
    path = tmp_path / "not_yet" / "scenes.npz"
    train, evals = cached_scenes(path, cfg)
    direct = clutter_env.scene_table([0], tuple(cfg.n_objects))  # episode 0 of seeds [0]
    for k, v in direct.items():
        np.testing.assert_array_equal(evals[k], v)
    assert train["target"].shape == (2,)
    again = cached_scenes(path, cfg)
    for k in train:
        np.testing.assert_array_equal(again[0][k], train[k])
    other = cached_scenes(path, dataclasses.replace(cfg, n_train_scenes=3))
    assert other[0]["target"].shape == (3,)


@pytest.mark.slow  # ~1.5 min of MJX compiles on 2 cores
@pytest.mark.physics_pinned  # the outcome of the MuJoCo in constraints.txt
def test_a_scripted_grasp_lifts_box_and_cylinders_only_with_the_jaw_closed():
    """The beam (a box), the upright attractor and the lying bottle (cylinders, colliding
    through spokes): each lifted > 10 cm with the jaw closed across it, not at all open."""
    import jax
    import jax.numpy as jnp

    layouts = [({"beam": (0.38, 0.0, 0.0), "sponge": (0.38, 0.08, 0.3)}, 0.02),
               ({"attractor": (0.38, 0.0, 0.0), "sponge": (0.38, 0.08, 0.3)}, 0.03),
               ({"bottle": (0.38, 0.0, 0.0), "sponge": (0.38, 0.09, 0.3)}, 0.022)]  # fmt: skip
    tables = [clutter_env.layout_scene(poses) for poses, _ in layouts]
    # each scene twice: closed, then open
    sc = {k: np.concatenate([t[k] for t in tables for _ in range(2)]) for k in tables[0]}
    env = clutter_env.ClutterGraspEnv(sc)
    s = jax.jit(jax.vmap(env.reset_to))(jnp.arange(2 * len(layouts)))
    step = jax.jit(jax.vmap(env.step))
    lo, hi = clutter_env.Z_RANGE
    # the pads' centre at the given height above the tray bottom
    z_grasp = jnp.repeat(jnp.array([-1 + 2 * (z - lo) / (hi - lo) for _, z in layouts]), 2)
    closes = jnp.tile(jnp.array([1.0, -1.0]), len(layouts))
    for k in range(65):
        z = z_grasp if k < 35 else jnp.full_like(z_grasp, 0.5)
        close = -jnp.ones_like(closes) if k < 22 else closes
        zeros = jnp.zeros_like(z)
        # the jaw closes along y (yaw 0): across the beam and the bottle, both laid along x
        s = step(s, jnp.stack([zeros, zeros, z, zeros, close], axis=1))
    lift = np.asarray(s.metrics["lift"])
    assert np.all(lift[0::2] > 0.1), lift
    assert np.all(np.abs(lift[1::2]) < 0.005), lift
    assert np.asarray(s.metrics["lifted"]).tolist() == [1.0, 0.0] * len(layouts)
    assert bool(jnp.all(jnp.isfinite(s.obs)))


@pytest.mark.slow  # ~16 min on 2 cores: PPO and evaluator compiles, three times
def test_rl_reproduction_runs_checkpoints_and_resumes(tmp_path):
    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import CONFIG_DIR
    from jaxgrasp.experiments import action_learning_rl as rl

    path = str(CONFIG_DIR / "action_learning_rl.yaml")
    quick = list(config_lib.load(path, rl.Config, []).quick) + ["al_results=''", "num_evals=3"]
    # a wall budget no epoch fits in: it stops, checkpointed, after the first epoch
    cut = config_lib.load(path, rl.Config, quick + ["wall_budget_s=0.001"])
    assert cut.epoch_env_steps == 20 and cut.total_env_steps == 40  # 40 steps, 2 epochs of 20
    part = rl.run(cut, tmp_path, progress=False)
    assert part["complete"] is False and part["env_steps"] == 20
    assert not (tmp_path / "results.json").exists()
    assert (tmp_path / "scenes.npz").exists()
    # the same folder without the budget: resumes there, on the same grid, and finishes
    cfg = config_lib.load(path, rl.Config, quick)
    res = rl.run(cfg, tmp_path, progress=False)
    curve = [json.loads(s) for s in (tmp_path / "curve.jsonl").read_text().splitlines()]
    assert [c["env_steps"] for c in curve] == [0, 20, 40]
    assert all(c["n"] == cfg.n_eval_scenes for c in curve)
    assert (tmp_path / "rl_success_vs_steps.png").exists()
    assert res["rows"][0]["ours"] == curve[-1]["rate"]
    # more steps asked of the same folder: it resumes from the checkpoint, not from scratch
    more = config_lib.load(path, rl.Config, quick + ["num_timesteps=80"])
    rl.run(more, tmp_path, progress=False)
    curve2 = [json.loads(s) for s in (tmp_path / "curve.jsonl").read_text().splitlines()]
    assert curve2[:3] == curve and curve2[-1]["env_steps"] == 80
    assert len(curve2) == 4  # the restored policy is not evaluated twice
