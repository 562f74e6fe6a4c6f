"""Unit conversions for robot tables, which vendors and ROBOTS.md give in mm and degrees."""

import numpy as np


def mm(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64) * 1e-3


def deg(values) -> np.ndarray:
    return np.deg2rad(np.asarray(values, dtype=np.float64))


def tz(metres: float) -> np.ndarray:
    """T_flange_tcp for a tool that only extends along the flange's z axis."""
    T = np.eye(4)
    T[2, 3] = metres
    return T
