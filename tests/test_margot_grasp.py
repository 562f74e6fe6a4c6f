"""Paper C's whole pipeline: the config, the camera geometry against MuJoCo's render, and a
tiny run end to end with its resume (slow)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import config
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.experiments import margot_cell as C
from jaxgrasp.experiments import margot_grasp as X
from jaxgrasp.sim.scene import egl_available

EGL_OK, EGL_WHY = egl_available()
YAML = CONFIG_DIR / "margot_grasp.yaml"


def test_the_config_loads_and_rejects_bad_values():
    cfg = config.load(YAML, X.Config)
    assert cfg.trials >= 200 and len(cfg.parts) == 3
    for overrides, match in [
        (["experiment=margot-depth"], "experiment"),
        (["tracker=goturn"], "tracker"),
        (["trials=0"], "trials"),
        (["heights_m=[0.2, 0.1]"], "heights_m"),
    ]:
        with pytest.raises(ValueError, match=match):
            config.load(YAML, X.Config, overrides)


def _untrained_segmenter(folder):
    from jaxgrasp.experiments import salient_segmenter
    from jaxgrasp.learning import u2net

    model = u2net.U2Net(mid=4, out=8)
    v = jax.jit(model.init)(jax.random.key(0), jnp.zeros((1, 32, 32, 3)))
    return salient_segmenter.save(folder, salient_segmenter.SalientSegmenter(model, v, 32))


@pytest.mark.slow
@pytest.mark.skipif(not EGL_OK, reason=EGL_WHY)
def test_the_cell_sees_the_parts_where_mujoco_put_them(tmp_path):
    cfg = config.load(YAML, X.Config, [f"segmenter={_untrained_segmenter(tmp_path / 's')}"])
    cell = C.Cell(cfg)
    try:
        for i, k in enumerate((1, 2)):  # the cylinder and the prism: symmetric seen from above
            pose = cell.place(np.random.default_rng([7, i]), k)
            f = cell.renderer.render(cell.q_path[-1])
            m = f.segmentation == cell.renderer.geom_id(cfg.parts[k].name)
            ys, xs = np.nonzero(m)
            z = float(np.median(f.depth[m]))
            uv = np.array([xs.mean(), ys.mean()])
            p = cell.T_base_cam @ np.r_[cell.cam.backproject(uv, np.array(z)), 1.0]
            # the silhouette's centroid back-projected at the rendered depth: the placed centre
            assert np.hypot(*(p[:2] - pose[:2])) < 1.5e-3
            # and the right view is the left one moved by the baseline along the camera's x
            from jaxgrasp.sim import scene

            T_r = scene.camera_pose(cell.chain, cell.q_right, cell.T_fc)
            d = np.linalg.inv(cell.T_base_cam) @ T_r
            np.testing.assert_allclose(d[:3, 3], [cfg.baseline_m, 0, 0], atol=1e-4)
    finally:
        cell.close()


@pytest.mark.slow
@pytest.mark.skipif(not EGL_OK, reason=EGL_WHY)
def test_a_tiny_run_end_to_end_and_its_resume(tmp_path):
    cfg = config.load(YAML, X.Config)
    seg = _untrained_segmenter(tmp_path / "s")
    cfg = config.with_overrides(cfg, cfg.quick + [f"segmenter={seg}"])
    result = X.run(cfg, tmp_path / "run", progress=False)
    rows = {r["metric"]: r["ours"] for r in result["rows"]}
    assert 0.0 <= rows["grasp success, 3 trials"] <= 1.0
    # an untrained network finds no part: the modules after it may not run, the first ones do
    assert all(f"Table 6: {k} (median)" in rows for k in ("capture", "tracking", "segmentation"))
    log = (tmp_path / "run" / "trials.jsonl").read_text().splitlines()
    assert len(log) == 3 and json.loads(log[0])["trial"] == 0
    again = X.run(cfg, tmp_path / "run", progress=False)  # every trial read back from the log
    assert again["success"] == result["success"]
