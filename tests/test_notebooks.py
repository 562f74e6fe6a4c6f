"""Notebooks are import-only scripts (jupytext percent format): they must keep running."""

import pathlib
import runpy

import pytest

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.py"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("JAXGRASP_SWEEP_EPOCHS", "2")  # the sweep notebooks: smoke-size runs
    monkeypatch.setenv("JAXGRASP_SWEEP_EPISODES", "1")
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out.strip()  # it printed its results
