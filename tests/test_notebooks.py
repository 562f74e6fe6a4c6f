"""Notebooks are import-only scripts (jupytext percent format): they must keep running."""

import pathlib
import runpy

import pytest

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.py"))
# the sweeps (~50 s each on 2 cores) run code the default tests cover: slow
SLOW = {"ik_mlp_sweep.py", "action_learning_sweep.py"}
PARAMS = [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p for p in NOTEBOOKS]


@pytest.mark.parametrize("path", PARAMS, ids=lambda p: p.name)
def test_notebook_runs(path, capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("JAXGRASP_SWEEP_EPOCHS", "2")  # the sweep notebooks: smoke-size runs
    monkeypatch.setenv("JAXGRASP_SWEEP_EPISODES", "1")
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out.strip()  # it printed its results
