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
