"""Notebooks are import-only scripts (jupytext percent format): they must keep running."""

import pathlib
import runpy

import numpy as np
import pytest

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.py"))
# every notebook runs code the default tests cover (the sweeps ~50 s each on 2 cores, the
# kinematics tour ~30 s of compiles beside another test worker): slow
SLOW = {"ik_mlp_sweep.py", "action_learning_sweep.py", "kinematics_tour.py"}
PARAMS = [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p for p in NOTEBOOKS]


@pytest.mark.parametrize("path", PARAMS, ids=lambda p: p.name)
def test_notebook_runs(path, monkeypatch, tmp_path):
    """Each notebook runs; what it computes is checked against an independent value (the
    Jacobian, known targets, the sweep's grid)."""
    monkeypatch.setenv("JAXGRASP_SWEEP_EPOCHS", "2")  # the sweep notebooks: smoke-size runs
    monkeypatch.setenv("JAXGRASP_SWEEP_EPISODES", "1")
    monkeypatch.chdir(tmp_path)
    g = runpy.run_path(str(path), run_name="__main__")
    if path.name == "kinematics_tour.py":
        import jaxgrasp as jg

        J = np.asarray(jg.jacobian(g["chain"], g["q"]))
        np.testing.assert_allclose(np.asarray(g["grad_height"]), J[2], atol=1e-5)
        assert g["rate"] >= 0.99  # targets made by fk of q inside the limits are reachable
    elif path.name == "ik_mlp_sweep.py":
        from jaxgrasp import sweep

        trials = g["result"]["trials"]
        assert [r["overrides"] for r in trials] == sweep.grid_trials(g["spec"])
        assert all(r["value"] > 0 for r in trials)
        assert (tmp_path / "out" / "ik_mlp_sweep" / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    elif path.name == "action_learning_sweep.py":
        assert len(g["by_beta"]) == len(g["beta_ps"]) and len(g["by_w"]) == len(g["weightings"])
        for rate, (lo, hi) in g["by_beta"] + g["by_w"]:
            assert 0.0 <= lo <= rate <= hi <= 1.0
        assert (tmp_path / "action_learning_sweep.png").read_bytes()[:4] == b"\x89PNG"
    else:
        pytest.fail(f"{path.name}: add what this notebook must compute to this test")
