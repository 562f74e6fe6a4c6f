"""Batched entry points sharded over 4 simulated CPU devices give one device's results, sharded
along the batch (tests/sharded_worker.py runs in a subprocess: the device count is fixed when
JAX starts)."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from jaxgrasp import sharding

WORKER = Path(__file__).with_name("sharded_worker.py")


def _run_worker(*checks, timeout=900):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    env.pop("JAX_PLATFORMS", None)
    r = subprocess.run(
        [sys.executable, str(WORKER), *checks],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-6000:]
    for c in checks:
        assert f"ok {c}" in r.stdout


def test_sharded_fk_and_jacobian_equal_one_device():
    _run_worker("helpers", "kinematics")


@pytest.mark.slow  # each compiles its models twice in the subprocess
def test_sharded_ik_ik_mlp_scorer_and_trainers_equal_one_device():
    _run_worker(
        "ik",
        "ik_mlp_training",
        "ik_mlp",
        "antipodal",
        "recognition_training",
        "detector_training",
        "segmentation_training",
        "grasp_network_training",
    )


@pytest.mark.slow
def test_sharded_mjx_grasp_trials_equal_one_device():
    _run_worker("grasp_trials")


def test_helpers_on_one_device():
    mesh = sharding.batch_mesh(jax.devices()[:1])
    x = np.arange(7.0)
    s = sharding.shard_batch(x, mesh)
    assert s.shape == (7,) and sharding.padded_size(7, mesh) == 7
    np.testing.assert_array_equal(np.asarray(sharding.unpad(s, 7)), x)
    r = sharding.replicate({"w": np.ones(3)}, mesh)
    assert r["w"].sharding.is_fully_replicated
    with pytest.raises(ValueError, match="devices"):
        sharding.batch_mesh([])
    with pytest.raises(ValueError, match="n must be"):
        sharding.unpad(x, 0)
    with pytest.raises(ValueError, match="leading"):
        sharding.shard_batch({"a": np.zeros(2), "b": np.float32(1.0)}, mesh)


def test_bench_scaling_runs_each_device_count_in_its_process():
    """`jaxgrasp bench scaling` on 1 and 2 simulated devices (FK only): a row per count with the
    ideal line N x one device's, and the one-device comparison with the plain call."""
    from jaxgrasp.bench import scaling

    r = scaling.run(devices=(1, 2), repeats=1, workloads=("fk",), progress=False)
    assert not r["failed"], r["failed"]
    assert [(row["workload"], row["devices"]) for row in r["rows"]] == [("fk", 1), ("fk", 2)]
    one, two = r["rows"]
    assert one["ideal_per_s"] == one["per_s"] and two["ideal_per_s"] == 2 * one["per_s"]
    assert all(row["per_s"] > 0 and row["batch"] == scaling.SIZES["fk"][0] for row in r["rows"])
    g = r["single_device_regression"]["fk"]
    assert g["ratio"] == g["sharded_per_s"] / g["plain_per_s"]
    assert "simulated CPU devices" in r["device"] and "| fk | 2 |" in scaling.format_table(r)
    with pytest.raises(ValueError, match="workloads must be among"):
        scaling.run(workloads=("pose",))
