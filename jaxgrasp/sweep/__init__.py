"""Hyperparameter sweeps of a reproduction (``jaxgrasp sweep``): a grid or an optuna search,
run here or on Ray Tune, resumable, with a results table and plots.

    from jaxgrasp import sweep

    spec = sweep.SweepSpec("ik-mlp", axes=(sweep.parse_axis("train.learning_rate=1e-3,3e-3"),),
                           metric="position error, mean", mode="min", quick=True)
    table = sweep.run(spec, "out/sweep-lr")           # backend="ray" for Ray Tune
    table["best"]["overrides"], table["best"]["value"]

Each trial is the reproduction with ``--set`` overrides, in ``OUT/trials/<id>/`` (its
results.json, report.md and checkpoints); ``OUT/sweep.csv``, ``sweep.json`` and ``sweep.png``
hold the table and the plot. The same command again resumes: finished trials are read, not
rerun; a trial killed midway resumes from its checkpoints. See docs/sweeps.md.
"""

from __future__ import annotations

import json
from pathlib import Path

from jaxgrasp.sweep import backends, table
from jaxgrasp.sweep.spec import (
    Axis,
    SweepSpec,
    grid_trials,
    load_spec_file,
    parse_axis,
    read_trial,
    run_trial,
    trial_id,
)

__all__ = [
    "Axis",
    "BACKENDS",
    "SweepSpec",
    "grid_trials",
    "load_spec_file",
    "parse_axis",
    "read_trial",
    "run",
    "run_trial",
    "trial_id",
]

BACKENDS = ("local", "ray")
SPEC_FILE = "sweep_spec.json"


def run(
    spec: SweepSpec,
    out: str | Path,
    *,
    backend: str = "local",
    progress: bool = True,
    ray_address: str | None = None,
    ray_num_cpus: int | None = None,
    max_concurrent: int | None = None,
) -> dict:
    """Run (or resume) a sweep into ``out`` and write its table.

    Args:
      spec: the sweep.
      out: the sweep's folder; one that holds another sweep is refused (a ValueError).
      backend: "local" (trials one after another in this process) or "ray" (Ray Tune: one GPU
        per trial where there are GPUs).
      progress: progress bars (local) / Tune's status table (ray).
      ray_address, ray_num_cpus: for ``ray.init`` when no Ray is running in this process.
      max_concurrent: trials at once on Ray (None: as many as the resources allow).

    Returns:
      The table (also ``out/sweep.json``): {"trials": [records], "best": record, "errors",
      "metric", "mode", ...}; a record is ``run_trial``'s.
    """
    from jaxgrasp.io import write_json_atomic

    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    spec.check()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / SPEC_FILE
    new = json.loads(json.dumps(spec.to_dict()))
    if spec_path.is_file():
        old = json.loads(spec_path.read_text())
        # more (or fewer) trials of one optuna search continue it; anything else is another sweep
        if {**old, "trials": None} != {**new, "trials": None}:
            raise ValueError(
                f"out: {out} holds another sweep ({spec_path}); give another --out to start one"
            )
    write_json_atomic(new, spec_path)
    if backend == "local":
        errors = backends.run_local(spec, out, progress=progress)
    else:
        errors = backends.run_ray(spec, out, progress=progress, address=ray_address,
                                  num_cpus=ray_num_cpus, max_concurrent=max_concurrent)  # fmt: skip
    trials_dir = out / "trials"
    if spec.search == "grid":
        records = [read_trial(trials_dir / trial_id(o)) for o in grid_trials(spec)]
        records = [r for r in records if r is not None]
    else:
        records = backends.finished(trials_dir)
    return table.write(spec, out, records, errors, backend)
