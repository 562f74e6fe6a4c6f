import ctypes.util
import os

# offscreen rendering without a display (must be set before MuJoCo is imported)
if (
    "MUJOCO_GL" not in os.environ
    and not os.environ.get("DISPLAY")
    and ctypes.util.find_library("EGL")  # without libEGL, MuJoCo's EGL import fails outright
):
    os.environ["MUJOCO_GL"] = "egl"

# under pytest-xdist each worker is its own JAX process: on a machine with a GPU, XLA's default
# preallocation (75% of its memory per process) leaves the second worker out of memory
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import jax
import numpy as np
import pytest

import jaxgrasp as jg

ROBOTS = jg.robots.names()


@pytest.fixture
def x64():
    """Run a test in float64 (chains must be built inside it to be float64)."""
    with jax.enable_x64(True):
        yield


def random_q(chain, n: int, seed: int = 0) -> np.ndarray:
    """(n, dof) joint angles uniform inside the chain's limits, NumPy float64."""
    lo, hi = np.asarray(chain.lower, np.float64), np.asarray(chain.upper, np.float64)
    return np.random.default_rng(seed).uniform(lo, hi, (n, lo.shape[0]))


def toy_modified_chain(**extra) -> jg.DHChain:
    """A 4-joint modified (Craig) DH chain with a reversed joint, for convention tests."""
    return jg.dh_chain(
        d=[0.1, 0.0, 0.2, 0.25],
        a=[0.0, 0.05, 0.3, 0.0],
        alpha=[0.0, -1.2, 0.0, 1.3],
        sign=[1, -1, 1, 1],
        convention="modified",
        **extra,
    )


# The heaviest modules first (longest-first scheduling): --dist loadfile hands whole modules to
# whichever worker is free, in collection order, so a long module drawn last would leave the
# other worker idle at the end of the run.
HEAVIEST_FIRST = (
    "test_ik_mlp.py",
    "test_ik.py",
    "test_robot_files.py",
    "test_video_labeller.py",
    "test_learned_detector.py",
    "test_sweep.py",
    "test_grasp.py",
    "test_program.py",
    "test_packaging.py",
    "test_cli.py",
    "test_graspnet.py",
    "test_salient.py",
    "test_jacobian.py",
    "test_fk.py",
    "test_notebooks.py",
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(HEAVIEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable within a module


def pytest_xdist_auto_num_workers(config):
    """Workers for `-n auto`: one per core, at most 4 (each worker is a whole JAX process with its
    own compile cache and MuJoCo renderer, so a large host would otherwise start dozens)."""
    return max(1, min(os.cpu_count() or 1, 4))
