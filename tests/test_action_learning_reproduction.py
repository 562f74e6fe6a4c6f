"""jaxgrasp.experiments.action_learning: whole episodes on the CPU (resumable after a kill) and
the config's validation and overrides."""

import json

import numpy as np
import pytest

from jaxgrasp.sim import clutter
from jaxgrasp.sim import scene as S

EGL_OK, EGL_WHY = S.egl_available()
needs_egl = pytest.mark.skipif(not EGL_OK, reason=f"no offscreen OpenGL (EGL) here: {EGL_WHY}")


@needs_egl
@pytest.mark.slow  # ~45 s: two rendered episodes, twice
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
    with pytest.raises(ValueError, match="saved detector's folder"):
        X.Config(experiment="action-learning", detector="no/such/folder")


@needs_egl
@pytest.mark.slow  # ~45 s: the cell, three settled scenes, a detection with GrabCut outlines
def test_a_learned_detector_sees_objects_coloured_apart_from_their_class(tmp_path):
    """With ``detector`` set, the world detects with that saved network and each episode's
    objects wear colours drawn from the episode's seed, not their class's hue."""
    import colorsys

    import jax

    from jaxgrasp.experiments import action_learning as X
    from jaxgrasp.experiments import learned_detector as ld
    from jaxgrasp.learning import yolo

    model = yolo.YOLO(len(clutter.CLASS_NAMES), 1, (16,), width=4)  # untrained: plumbing only
    spec = yolo.YOLOSpec(model, 64, np.full((1, 1, 2), 0.2, np.float32))
    variables = jax.jit(model.init)(jax.random.key(0), np.zeros((1, 64, 64, 3), np.float32))
    ld.save(tmp_path / "det", spec, variables, list(clutter.CLASS_NAMES))
    cfg = X.Config(experiment="action-learning", detector=str(tmp_path / "det"), workers=1,
                   detector_threshold=1e-4)  # fmt: skip
    world = X.build_world(cfg)
    assert isinstance(world.detector, ld.LearnedDetector)
    colours = []
    for i in (0, 0, 1):
        X.start_episode(world, cfg, i)
        m = world.cell.model
        rgb = {world.cell.classes[k]: m.mat_rgba[m.material(f"obj{k}_mat").id, :3].copy()
               for k in world.cell.active}  # fmt: skip
        colours.append(rgb)
    for name, rgb in colours[0].items():
        hue = 360.0 * colorsys.rgb_to_hsv(*rgb)[0]
        assert abs((hue - clutter.CLASSES[name].hue_deg + 180) % 360 - 180) > 1.0
    assert colours[0].keys() == colours[1].keys()  # the same episode, the same paint
    for name in colours[0]:
        np.testing.assert_array_equal(colours[0][name], colours[1][name])
    views = world.perceive()
    assert views.detections and all(d.label in clutter.CLASS_NAMES for d in views.detections)
    world.cell.close()


def test_cell_overrides_reach_the_physics():
    """A config's ``cell`` entries build the world's CellConfig (YAML lists become tuples), its
    ``world`` entries the WorldConfig."""
    from jaxgrasp.experiments import action_learning as X

    cell = {"friction": 0.55, "tray_half": [0.1, 0.12]}
    cfg = X.Config(experiment="action-learning", cell=cell, world={"slip_squeeze_gain": 1.5})
    world = X.build_world(cfg)
    assert world.cell.cfg.friction == 0.55 and world.cell.cfg.tray_half == (0.1, 0.12)
    assert world.cfg.slip_squeeze_gain == 1.5
    # the default geom friction of the compiled model (MuJoCo reads it from the MJCF)
    floor = world.cell.model.geom_friction[:, 0]
    assert np.isclose(floor, 0.55).any()
    world.cell.close()
