import json
import subprocess
import sys
import time

import pytest

from jaxgrasp import cli


def test_help_on_every_subcommand(capsys):
    # the module runs as a program (once, in a subprocess), and every subcommand has --help
    out = subprocess.run(
        [sys.executable, "-m", "jaxgrasp.cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "usage: jaxgrasp" in out.stdout
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]  # argparse's subparsers
    commands = [[name] for name in sub.choices]
    (bench_sub,) = [a for a in sub.choices["bench"]._actions if a.dest == "benchmark"]
    commands += [["bench", name] for name in bench_sub.choices]
    assert ["sweep"] in commands and ["bench", "scaling"] in commands
    for argv in commands:
        with pytest.raises(SystemExit) as e:
            cli.main([*argv, "--help"])
        assert e.value.code == 0 and "usage: jaxgrasp" in capsys.readouterr().out, argv


def test_info_lists_robots(capsys):
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out
    assert "JAX devices: cpu" in out
    for name in ("edo", "prbt6", "fanuc_m10ia", "melfa_rv3sd", "ur5e"):
        assert name in out


# ~27 s of compiles for five robots; the bench's code runs on the device machine: slow
@pytest.mark.slow
def test_bench_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    argv = [
        "bench",
        "kinematics",
        "--no-anchors",
        "--no-progress",
        "--fk-batches",
        "64",
        "--ik-batches",
        "16",
        "--repeats",
        "1",
        "--ik-success",
        "8",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 0
    result = json.loads(out.read_text())
    ops = {(r["op"], r["impl"]) for r in result["rows"]}
    assert ops == {("fk", "jaxgrasp"), ("jacobian", "jaxgrasp"), ("ik", "jaxgrasp")}
    assert all(r["per_s"] > 0 for r in result["rows"])
    assert len(result["ik_success"]) == 5 and "| edo |" in capsys.readouterr().out


def test_timer_runs_until_min_seconds():
    """The bench times at least `repeats` calls, more until they add up to `min_seconds`."""
    from jaxgrasp.bench.kinematics import MAX_CALLS, _median_seconds

    calls = []

    def fn():
        calls.append(1)
        time.sleep(0.01)
        return len(calls)

    t, last = _median_seconds(fn, repeats=3, sync=lambda _: None)
    assert len(calls) == 4 and last == 4 and t >= 0.01  # warm-up + 3
    calls.clear()
    _median_seconds(fn, repeats=1, sync=lambda _: None, min_seconds=0.1)
    # warm-up + sleeps of >= 10 ms until they reach 0.1 s: at most 10, more than 1 unless the
    # machine stalls a single 10 ms sleep past 50 ms
    assert 4 <= len(calls) <= 11
    calls.clear()
    _median_seconds(lambda: calls.append(1), repeats=1, sync=lambda _: None, min_seconds=1e9)
    assert len(calls) == MAX_CALLS + 1


def test_bad_arguments():
    with pytest.raises(SystemExit):
        cli.main(["bench", "kinematics", "--fk-batches", "ten"])
    assert cli.main(["bench", "kinematics", "--robot", "kuka"]) == 2
    assert cli.main(["bench", "kinematics", "--robot", "missing.urdf"]) == 2  # no such file
    assert cli.main(["bench", "kinematics", "--min-seconds", "-1"]) == 2
    with pytest.raises(SystemExit, match="--trial-batch"):
        cli.main(["bench", "grasp", "--trial-batch", "0"])
    # the RL cell's settings are checked before any scene is dropped
    assert cli.main(["bench", "rl-env", "--physics", "solver=cg"]) == 2
    assert cli.main(["bench", "rl-env", "--physics", "max_contacts=0"]) == 2
    assert cli.main(["bench", "rl-env", "--physics", "cylinders=capsules"]) == 2


def _tiny_reproduce_args(out, *more):
    """A real but tiny ik-mlp run: 600 poses, a 2 x 8 network."""
    return [
        "reproduce",
        "ik-mlp",
        "--no-progress",
        "--out",
        str(out),
        "--set",
        "data.n_samples=600",
        "--set",
        "refine_steps=[1]",
        "--set",
        "models=[{name: tiny, depth: 2, width: 8}]",
        *more,
    ]


def test_reproduce_list_and_bad_config(tmp_path, capsys):
    assert cli.main(["reproduce", "--list"]) == 0
    assert "ik-mlp" in capsys.readouterr().out
    assert cli.main(["reproduce", "nope"]) == 2
    assert cli.main(["reproduce", "ik-mlp", "--set", "train.epoch=3"]) == 2
    assert "unknown key 'train.epoch'" in capsys.readouterr().err


def _check_ik_mlp_results(out, seeds: list) -> None:
    result = json.loads((out / "results.json").read_text())
    assert {"metric", "unit", "paper", "ours"} <= set(result["rows"][0])
    assert result["seeds"] == seeds and result["setting"].startswith("simulated")
    assert all(isinstance(r["ours"], float) for r in result["rows"])
    assert (out / "report.md").read_text().startswith("# Paper D")
    for fig in result["figures"]:
        assert (out / fig).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow  # (the default run's end to end is the resume test below, without refinement)
def test_reproduce_ik_mlp_tiny_run(tmp_path):
    """End to end with refinement and two seeds: results.json rows, report.md and PNGs (a tiny
    real training run)."""
    out = tmp_path / "run"
    argv = _tiny_reproduce_args(out, "--set", "train.epochs=2", "--set", "seeds=[0, 1]")
    assert cli.main(argv) == 0
    _check_ik_mlp_results(out, [0, 1])


def test_reproduce_resumes_only_the_same_setting(tmp_path):
    """End to end (results.json rows, report.md and PNGs of a tiny real training run); a run of
    another setting starts afresh. (Refinement: ``test_ik_mlp.test_target_pose_and_refine``
    and the slow test above.)"""
    out = tmp_path / "run"
    base = _tiny_reproduce_args(out, "--set", "seeds=[0]", "--set", "refine_steps=[]")
    assert cli.main(base + ["--set", "train.epochs=2"]) == 0
    _check_ik_mlp_results(out, [0])
    assert cli.main(base + ["--set", "train.epochs=3"]) == 0  # another setting: a fresh run
    assert len(list((out / "checkpoints").iterdir())) == 2


def test_results_versions_match_constraints_and_drift_is_reported():
    """The pinned simulator versions in the package agree with constraints.txt, and an
    environment with another MuJoCo is named in a warning (none when it matches)."""
    from pathlib import Path

    from jaxgrasp.experiments import RESULTS_VERSIONS, version_drift

    pins = {}
    for line in (Path(__file__).resolve().parents[1] / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if "==" in line:
            name, version = line.split("==")
            pins[name.strip()] = version.strip()
    for pkg, version in RESULTS_VERSIONS.items():
        assert pins[pkg] == version, pkg
    assert version_drift(dict(RESULTS_VERSIONS)) == []
    drift = version_drift({"mujoco": "4.1.0", "mujoco-mjx": "3.17.0"})
    assert len(drift) == 1 and "mujoco 4.1.0" in drift[0] and "4.0.1" in drift[0]
    assert len(version_drift({})) == len(RESULTS_VERSIONS)


def test_a_failing_anchor_is_reported_and_the_benchmark_goes_on():
    """An anchor library that raises (pytorch_kinematics' singular solve, say) gets a row that
    says so, with its error; the rows measured before and after it stand."""
    from jaxgrasp.bench import kinematics as bk

    rows = bk.Rows(bandwidth=None)
    rows.add("fk", "jaxgrasp", 1000, 1e-3)

    def singular():
        raise RuntimeError("torch.linalg.solve: the input matrix is singular.")

    bk.measure_anchor(rows, "ik", "pytorch_kinematics", 1000, singular)
    bk.measure_anchor(rows, "fk", "dh_matmul", 1000, lambda: (2e-3, {}))
    impls = [(r["impl"], "failed" in r) for r in rows.rows]
    assert impls == [("jaxgrasp", False), ("pytorch_kinematics", True), ("dh_matmul", False)]
    assert rows.rows[1]["failed"].startswith("RuntimeError: torch.linalg.solve")
    assert rows.rows[2]["per_s"] == pytest.approx(5e5)
    table = bk.format_table({"device": "cpu", "robot": "edo", "copy_bandwidth_bytes_per_s": 1e9,
                             "rows": rows.rows})  # fmt: skip
    assert "| ik | pytorch_kinematics | 1e+03 | failed: RuntimeError" in table
