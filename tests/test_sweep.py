"""jaxgrasp sweep: parsing, the grid, the table, resuming, and Ray Tune on a local Ray."""

import csv
import dataclasses
import json

import pytest

from jaxgrasp import cli, sweep
from jaxgrasp.experiments import CONFIG_DIR
from jaxgrasp.sweep import backends, table

# a real but tiny ik-mlp reproduction per trial (600 poses, a 2 x 8 network, 1 epoch)
TINY = (
    "data.n_samples=600",
    "refine_steps=[]",
    "seeds=[0]",
    "train.epochs=1",
    "models=[{name: tiny, depth: 2, width: 8}]",
)
METRIC = "test position error, mean ("


def tiny_spec(**kw) -> sweep.SweepSpec:
    args = dict(
        reproduction="ik-mlp",
        axes=(sweep.parse_axis("train.learning_rate=1e-3,1e-2"),),
        metric=METRIC,
        mode="min",
        fixed=TINY,
    )
    args.update(kw)
    return sweep.SweepSpec(**args)


def test_parse_axis_values_and_ranges():
    a = sweep.parse_axis("models=[{name: a, width: 8}],[{name: b, width: 16}]")
    assert a.key == "models" and a.choices == ("[{name: a, width: 8}]", "[{name: b, width: 16}]")
    assert sweep.parse_axis("train.epochs= 2, 3 ").choices == ("2", "3")
    r = sweep.parse_axis("train.learning_rate=log:1e-4:1e-2")
    assert (r.low, r.high, r.log, r.is_range) == (1e-4, 1e-2, True, True)
    assert sweep.parse_axis("x=-0.5:2").low == -0.5 and not sweep.parse_axis("x=-0.5:2").log
    for bad, match in [
        ("epochs", "KEY=V1,V2"),
        ("x=1,,2", "empty value"),
        ("x=1,1", "given twice"),
        ("x=2:1", "LOW < HIGH"),
        ("x=log:0:1", "LOW > 0"),
        ("x=log:a:b", "log:LOW:HIGH"),
    ]:
        with pytest.raises(ValueError, match=match):
            sweep.parse_axis(bad)


def test_grid_order_ids_and_metric_rows():
    spec = tiny_spec(axes=(sweep.parse_axis("a=1,2"), sweep.parse_axis("b=x,y,z")))
    grid = sweep.grid_trials(spec)
    assert len(grid) == 6 and grid[0] == {"a": "1", "b": "x"} and grid[1] == {"a": "1", "b": "y"}
    assert sweep.trial_id({"a": "1", "b": "x"}) == sweep.trial_id({"b": "x", "a": "1"})
    assert len({sweep.trial_id(g) for g in grid}) == 6
    rows = [{"metric": "m: error, mean", "ours": 1.0}, {"metric": "m: error, p95", "ours": 2.0}]
    assert sweep.spec.pick_metric(rows, None)["ours"] == 1.0
    assert sweep.spec.pick_metric(rows, "p95")["ours"] == 2.0
    assert sweep.spec.pick_metric(rows, "m: error, mean")["ours"] == 1.0
    with pytest.raises(ValueError, match="matches several rows"):
        sweep.spec.pick_metric(rows, "error")
    with pytest.raises(ValueError, match="names no row"):
        sweep.spec.pick_metric(rows, "speed")


def test_spec_validation_and_sweep_files():
    with pytest.raises(ValueError, match="reproduction must be one of"):
        tiny_spec(reproduction="ik")
    with pytest.raises(ValueError, match="ranges need --search optuna"):
        tiny_spec(axes=(sweep.parse_axis("train.learning_rate=1e-3:1e-2"),))
    with pytest.raises(ValueError, match="trials must be an int >= 1"):
        tiny_spec(search="optuna")
    with pytest.raises(ValueError, match="mode must be one of"):
        tiny_spec(mode="best")
    with pytest.raises(ValueError, match="swept twice"):
        tiny_spec(axes=(sweep.parse_axis("a=1,2"), sweep.parse_axis("a=3,4")))
    # a bad key or value is an error before any trial runs
    with pytest.raises(ValueError, match="--grid train.epoch=2: unknown key 'train.epoch'"):
        tiny_spec(axes=(sweep.parse_axis("train.epoch=2,3"),)).check()
    with pytest.raises(ValueError, match="train.learning_rate must be float"):
        tiny_spec(axes=(sweep.parse_axis("train.learning_rate=fast,slow"),)).check()
    files = sorted(CONFIG_DIR.glob("sweep_*.yaml"))
    assert files
    for f in files:
        spec = sweep.SweepSpec(**sweep.load_spec_file(f))
        spec.check()
        assert sweep.SweepSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_local_grid_sweep_table_and_resume_after_a_kill(tmp_path, monkeypatch):
    """Every trial runs; the table has a row per trial whose value is its reproduction's
    results.json row; a sweep interrupted in its second trial resumes without rerunning the
    first; another sweep in the same folder is refused."""
    spec = tiny_spec()
    out = tmp_path / "sweep"
    real_run_trial = backends.run_trial
    calls = []

    def interrupted(spec, overrides, trials_dir):
        calls.append(overrides)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the sweep killed during its second trial
        return real_run_trial(spec, overrides, trials_dir)

    monkeypatch.setattr(backends, "run_trial", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep.run(spec, out, progress=False)
    monkeypatch.setattr(backends, "run_trial", real_run_trial)
    first = out / "trials" / sweep.trial_id(calls[0])
    record = (first / "trial.json").read_text()
    assert not (out / "trials" / sweep.trial_id(calls[1]) / "trial.json").exists()
    result = sweep.run(spec, out, progress=False)
    assert (first / "trial.json").read_text() == record  # not rerun
    assert [r["overrides"] for r in result["trials"]] == sweep.grid_trials(spec)
    for r in result["trials"]:
        rows = json.loads((out / "trials" / r["trial"] / "results.json").read_text())["rows"]
        (row,) = [x for x in rows if x["metric"] == r["metric"]]
        assert r["value"] == row["ours"] and METRIC in r["metric"]
    with open(out / "sweep.csv") as f:
        lines = list(csv.DictReader(f))
    assert [x["train.learning_rate"] for x in lines] == ["1e-3", "1e-2"]
    assert [float(x["value"]) for x in lines] == [r["value"] for r in result["trials"]]
    assert result["best"]["value"] == min(r["value"] for r in result["trials"])
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "sweep.json").read_text())["best"] == result["best"]
    with pytest.raises(ValueError, match="holds another sweep"):
        sweep.run(tiny_spec(mode="max"), out, progress=False)


def test_a_failing_trial_is_reported_and_the_others_go_on(tmp_path, monkeypatch):
    spec = tiny_spec(axes=(sweep.parse_axis("train.learning_rate=1e-3,2e-3,3e-3"),))

    def fake(spec, overrides, trials_dir):  # (no reproduction: the backend's bookkeeping only)
        lr = overrides["train.learning_rate"]
        if lr == "2e-3":
            raise RuntimeError("diverged")
        rec = {"trial": sweep.trial_id(overrides), "overrides": overrides, "metric": "m",
               "value": float(lr), "unit": "mm", "wall_seconds": 0.0, "rows": []}  # fmt: skip
        (trials_dir / rec["trial"]).mkdir(parents=True)
        (trials_dir / rec["trial"] / "trial.json").write_text(json.dumps(rec))
        return rec

    monkeypatch.setattr(backends, "run_trial", fake)
    result = sweep.run(spec, tmp_path / "s", progress=False)
    assert [r["value"] for r in result["trials"]] == [1e-3, 3e-3]
    assert result["errors"] == [
        {"overrides": {"train.learning_rate": "2e-3"}, "error": "RuntimeError: diverged"}
    ]
    assert result["best"]["value"] == 1e-3  # mode min


def test_optuna_search_continues_its_study(tmp_path):
    """Optuna draws the trials from its stored study: asking for more trials later runs only
    the new ones."""
    spec = tiny_spec(
        search="optuna",
        trials=2,
        axes=(sweep.parse_axis("train.learning_rate=log:1e-3:1e-2"),),
        seed=3,
    )
    out = tmp_path / "opt"
    first = sweep.run(spec, out, progress=False)
    assert len(first["trials"]) == 2 and not first["errors"]
    lr = [float(r["overrides"]["train.learning_rate"]) for r in first["trials"]]
    assert all(1e-3 <= v <= 1e-2 for v in lr) and lr[0] != lr[1]
    more = sweep.run(dataclasses.replace(spec, trials=3), out, progress=False)
    assert len(more["trials"]) == 3
    assert [r["trial"] for r in more["trials"][:2]] == [r["trial"] for r in first["trials"]]
    assert table.best_trial(spec, more["trials"])["value"] == min(
        r["value"] for r in more["trials"]
    )


def test_cli_sweep_help_and_errors(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["sweep", "--help"])
    assert e.value.code == 0 and "--backend" in capsys.readouterr().out
    assert cli.main(["sweep", "nope", "--grid", "a=1,2"]) == 2
    assert "CONFIG must be a sweep YAML" in capsys.readouterr().err
    assert cli.main(["sweep", "ik-mlp", "--grid", "train.lr=1,2"]) == 2
    assert "unknown key 'train.lr'" in capsys.readouterr().err


# Ray's start and a worker process that compiles its trial afresh: ~30 s alone, ~60 s beside
# another test worker
@pytest.mark.slow
def test_ray_tune_runs_only_the_unfinished_trials(tmp_path):
    """On a local Ray (2 CPUs): a grid of which one trial already finished here runs the other
    on Tune (one Tune trial), and the table holds both, equal to the same trials run here."""
    ray = pytest.importorskip("ray")
    spec = tiny_spec()
    out = tmp_path / "ray"
    done = sweep.run_trial(spec, {"train.learning_rate": "1e-3"}, out / "trials")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    try:
        result = sweep.run(spec, out, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert not result["errors"] and len(result["trials"]) == 2
    assert result["trials"][0] == done  # read, not rerun
    (tune_run,) = (out / "ray").iterdir()
    assert len([p for p in tune_run.iterdir() if p.is_dir()]) == 1  # Tune ran one trial
    local = sweep.run_trial(spec, {"train.learning_rate": "1e-2"}, tmp_path / "here")
    assert result["trials"][1]["value"] == local["value"]  # the same run in a Ray worker
