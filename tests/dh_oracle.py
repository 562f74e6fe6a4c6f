"""An independent NumPy float64 DH implementation (4x4 matrix products), the test oracle."""

import numpy as np


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _tz(d):
    T = np.eye(4)
    T[2, 3] = d
    return T


def _tx(a):
    T = np.eye(4)
    T[0, 3] = a
    return T


def dh_frames(d, a, alpha, offset, sign, q, modified=False):
    """Frames after each joint for one configuration q, list of (4, 4)."""
    T = np.eye(4)
    out = []
    for i in range(len(d)):
        theta = sign[i] * q[i] + offset[i]
        if modified:
            A = _rx(alpha[i]) @ _tx(a[i]) @ _rz(theta) @ _tz(d[i])
        else:
            A = _rz(theta) @ _tz(d[i]) @ _tx(a[i]) @ _rx(alpha[i])
        T = T @ A
        out.append(T)
    return out


def fk(chain, q):
    """(B, 4, 4) T_base_tcp for q (B, n)."""
    p = {
        k: np.asarray(getattr(chain, k), np.float64) for k in ("d", "a", "alpha", "offset", "sign")
    }
    tool = np.asarray(chain.tool, np.float64)
    modified = chain.convention == "modified"
    return np.stack([dh_frames(**p, q=qi, modified=modified)[-1] @ tool for qi in np.atleast_2d(q)])
