"""jaxgrasp: differentiable robot kinematics and grasping research in JAX.

The top level re-exports the public API. ``jaxgrasp.sim`` (MuJoCo / MJX) is imported lazily on first
use, so a user who only wants FK/IK never loads MuJoCo or OpenCV.
"""

from __future__ import annotations

import importlib

from jaxgrasp import robots
from jaxgrasp.kinematics import (
    DHChain,
    IKResult,
    SerialChain,
    dh_chain,
    fk,
    fk_and_jacobian,
    ik,
    jacobian,
    link_frames,
    se3,
    serial_chain,
)

__version__ = "0.1.0"

_LAZY = ("sim", "bench", "learning", "perception", "grasp", "sharding")

__all__ = [
    "DHChain",
    "IKResult",
    "SerialChain",
    "__version__",
    "bench",
    "dh_chain",
    "fk",
    "fk_and_jacobian",
    "grasp",
    "ik",
    "jacobian",
    "learning",
    "link_frames",
    "perception",
    "robots",
    "se3",
    "serial_chain",
    "sharding",
    "sim",
]


def __getattr__(name: str):
    if name in _LAZY:
        return importlib.import_module(f"jaxgrasp.{name}")
    raise AttributeError(f"module 'jaxgrasp' has no attribute {name!r}")
