"""lfd-grasp and grasp-quality: config validation and (slow: MJX compiles) tiny end-to-end
runs."""

import json

import pytest

from jaxgrasp import config as config_lib
from jaxgrasp.experiments import CONFIG_DIR, grasp_quality, lfd_grasp


def test_configs_validate():
    with pytest.raises(ValueError, match="attempts"):
        config_lib.load(CONFIG_DIR / "lfd_grasp.yaml", lfd_grasp.Config, ["attempts=[0]"])
    with pytest.raises(ValueError, match="objects"):
        config_lib.load(CONFIG_DIR / "grasp_quality.yaml", grasp_quality.Config, ["objects=[]"])
    with pytest.raises(ValueError, match="perception.mode"):
        config_lib.load(CONFIG_DIR / "lfd_grasp.yaml", lfd_grasp.Config, ["perception.mode=eyes"])
    with pytest.raises(ValueError, match="perception.detector"):
        config_lib.load(CONFIG_DIR / "lfd_grasp.yaml", lfd_grasp.Config,
                        ["perception.mode=learned"])  # fmt: skip


@pytest.mark.slow
def test_lfd_grasp_tiny(tmp_path):
    cfg = config_lib.load(
        CONFIG_DIR / "lfd_grasp.yaml",
        lfd_grasp.Config,
        [
            "attempts=[4]",
            "chunk=4",
            "objects=[{name: square, shape: box, size: [0.03, 0.03, 0.015]}]",
            "graspnet.demos.per_demonstrator=2",
            "graspnet.train.steps=40",
        ],
    )
    lfd_grasp.run(cfg, tmp_path, progress=False)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["per_object"]["square"]["4"]["rate"] >= 0.75
    assert doc["per_object"]["square"]["4"]["graspnet"]["attempts"] == 4  # beside the scorer
    assert (tmp_path / "models" / "graspnet_demos" / "network.json").exists()
    assert (tmp_path / "grasp_success.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_grasp_quality_tiny(tmp_path):
    cfg = config_lib.load(
        CONFIG_DIR / "grasp_quality.yaml",
        grasp_quality.Config,
        ["attempts=1", "objects=[{name: rectangle, shape: box, size: [0.05, 0.02, 0.015]}]"],
    )
    grasp_quality.run(cfg, tmp_path, progress=False)
    rows = {r["metric"]: r for r in json.loads((tmp_path / "results.json").read_text())["rows"]}
    assert rows["success: top-1 grasp (n = 1)"]["ours"] in (0.0, 1.0)  # one trial: held or not
