"""Writing results: files replaced atomically (never half written, even when the run is killed
mid-write) and the versions a result depends on. Imports nothing else of jaxgrasp, so that any
package may use it."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import tempfile
from pathlib import Path

# the packages whose versions a result records (those that are importable)
RECORDED_PACKAGES = (
    "jaxgrasp",
    "jax",
    "jaxlib",
    "flax",
    "optax",
    "mujoco",
    "mujoco-mjx",
    "numpy",
    "torch",
    "pytorch_kinematics",
)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ""):
    """A temporary path beside ``path`` (its folder made if missing; ending in ``suffix``, for
    writers that insist on one) to write to; renamed onto ``path`` when the block ends without
    an error, removed otherwise."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    umask = os.umask(0)  # mkstemp makes the file private; a result gets the usual mode
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` at ``path`` atomically (``atomic_path``)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(obj, path: str | Path) -> None:
    """``obj`` as indented JSON at ``path``, atomically (``write_text_atomic``)."""
    write_text_atomic(path, json.dumps(obj, indent=2))


def save_npz_atomic(path: str | Path, **arrays) -> None:
    """NumPy arrays (no objects) as an ``.npz`` at ``path``, atomically."""
    import numpy as np

    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)


def load_npz(path: str | Path) -> dict:
    """The arrays of an ``.npz`` (pickled objects refused), read into memory."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def versions() -> dict[str, str]:
    """Python's version and those of ``RECORDED_PACKAGES`` that are installed."""
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in RECORDED_PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out
