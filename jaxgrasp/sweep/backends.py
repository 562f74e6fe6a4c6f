"""Where a sweep's trials run: here, one after another ("local"), or on Ray Tune ("ray").

Both backends run the same trials (``spec.run_trial``) into the same folders and skip the
trials that have finished, so an interrupted sweep resumes with either. Optuna draws the trials
of an ``optuna`` search: here from a study stored in ``OUT/optuna.db`` (a rerun loads it and
goes on to the asked number of trials), on Ray through Tune's ``OptunaSearch``, told the
finished trials' values first.
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path

from jaxgrasp.sweep.spec import Axis, SweepSpec, grid_trials, read_trial, run_trial, trial_id


def _value_text(axis: Axis, value) -> str:
    """An optuna suggestion as the override text of its key."""
    return str(value) if axis.choices is not None else repr(float(value))


def _suggest(trial, spec: SweepSpec) -> dict[str, str]:
    """The overrides an optuna trial (ask / define-by-run) suggests, p0, p1, ... per axis."""
    out = {}
    for i, axis in enumerate(spec.axes):
        if axis.choices is not None:
            v = trial.suggest_categorical(f"p{i}", list(axis.choices))
        else:
            v = trial.suggest_float(f"p{i}", axis.low, axis.high, log=axis.log)
        out[axis.key] = _value_text(axis, v)
    return out


def finished(trials_dir: Path) -> list[dict]:
    """The records of every finished trial in ``trials_dir``, in the order they finished."""
    if not trials_dir.is_dir():
        return []
    recs = [read_trial(d) for d in trials_dir.iterdir() if d.is_dir()]
    recs = [r for r in recs if r is not None]
    return sorted(recs, key=lambda r: r.get("finished_at", 0.0))


def run_local(spec: SweepSpec, out: Path, progress: bool = True) -> list[dict]:
    """Run the sweep's trials in this process. Returns the errors [{"overrides", "error"}]."""
    from tqdm.auto import tqdm

    trials_dir = out / "trials"
    errors = []
    if spec.search == "grid":
        todo = [o for o in grid_trials(spec) if read_trial(trials_dir / trial_id(o)) is None]
        for overrides in tqdm(todo, desc="sweep", unit="trial", disable=not progress):
            try:
                run_trial(spec, overrides, trials_dir)
            except Exception as err:  # one failed trial does not stop the others  # noqa: BLE001
                errors.append({"overrides": overrides, "error": f"{type(err).__name__}: {err}"})
        return errors
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{(out / 'optuna.db').resolve()}"
    study = optuna.create_study(
        study_name="sweep",
        storage=storage,
        direction="maximize" if spec.mode == "max" else "minimize",
        load_if_exists=True,
    )
    # the sampler seeded by the seed and the trials so far: a continued study must not draw
    # its first points again (a sampler seeded alike would repeat its random start-up draws)
    study.sampler = optuna.samplers.TPESampler(seed=spec.seed + len(study.trials))
    State = optuna.trial.TrialState
    for t in study.get_trials(deepcopy=False, states=(State.RUNNING,)):
        study.tell(t.number, state=State.FAIL)  # a trial killed with the sweep: asked again
    counted = [t for t in study.get_trials(deepcopy=False)
               if t.state == State.COMPLETE or t.user_attrs.get("error")]  # fmt: skip
    for _ in tqdm(range(max(0, spec.trials - len(counted))), desc="sweep", unit="trial",
                  disable=not progress):  # fmt: skip
        trial = study.ask()
        overrides = _suggest(trial, spec)
        try:
            rec = run_trial(spec, overrides, trials_dir)
        except Exception as err:  # noqa: BLE001
            message = f"{type(err).__name__}: {err}"
            errors.append({"overrides": overrides, "error": message})
            trial.set_user_attr("error", message)
            study.tell(trial, state=State.FAIL)
            continue
        if rec["value"] is None:  # a non-finite metric: a failed trial for the sampler
            study.tell(trial, state=State.FAIL)
        else:
            study.tell(trial, rec["value"])
    return errors


def _space(trial, spec: SweepSpec) -> None:
    _suggest(trial, spec)


def _ray_trial(config: dict, spec_dict: dict, trials_dir: str) -> None:
    """Ray Tune's trainable: one trial in a Ray worker process."""
    # several trials share a GPU's host: no process may take 75% of its memory up front (read
    # when JAX first makes its GPU client, so setting it here, before any JAX work, is in time)
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    from ray import tune

    spec = SweepSpec.from_dict(spec_dict)
    if "overrides" in config:  # grid: the trial's overrides as JSON
        overrides = json.loads(config["overrides"])
    else:  # optuna: p0, p1, ... per axis
        overrides = {a.key: _value_text(a, config[f"p{i}"]) for i, a in enumerate(spec.axes)}
    rec = run_trial(spec, overrides, trials_dir)
    value = rec["value"]
    tune.report({"value": math.nan if value is None else value, "trial_id": rec["trial"]})


def run_ray(
    spec: SweepSpec,
    out: Path,
    progress: bool = True,
    address: str | None = None,
    num_cpus: int | None = None,
    max_concurrent: int | None = None,
) -> list[dict]:
    """Run the sweep's unfinished trials on Ray Tune: one GPU per trial where the cluster has
    GPUs (else one CPU), Tune's state and logs in ``OUT/ray/``. Uses the Ray this process
    already started (``ray.init``), else starts one (``address``: an existing cluster's).
    Returns the errors [{"overrides", "error"}]."""
    import ray
    from ray import tune

    trials_dir = (out / "trials").resolve()
    started = False
    if not ray.is_initialized():
        env = {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
        if "MUJOCO_GL" in os.environ:
            env["MUJOCO_GL"] = os.environ["MUJOCO_GL"]
        ray.init(address=address, num_cpus=num_cpus, include_dashboard=False,
                 runtime_env={"env_vars": env}, logging_level="WARNING")  # fmt: skip
        started = True
    try:
        gpus = int(ray.cluster_resources().get("GPU", 0))
        resources = {"cpu": 1, "gpu": 1} if gpus else {"cpu": 1}
        done = finished(trials_dir)
        if spec.search == "grid":
            todo = [o for o in grid_trials(spec) if read_trial(trials_dir / trial_id(o)) is None]
            param_space = {"overrides": tune.grid_search([json.dumps(o) for o in todo])}
            tune_config = tune.TuneConfig(max_concurrent_trials=max_concurrent)
            n_todo = len(todo)
        else:
            from ray.tune.search.optuna import OptunaSearch

            keys = [a.key for a in spec.axes]
            known = [r for r in done if sorted(r["overrides"]) == sorted(keys)
                     and r["value"] is not None]  # fmt: skip
            points = [{f"p{i}": _point(a, r["overrides"][a.key]) for i, a in enumerate(spec.axes)}
                      for r in known]  # fmt: skip
            search = OptunaSearch(
                # define-by-run, the same p0, p1, ... as the local study (Tune pickles it)
                space=functools.partial(_space, spec=spec),
                metric="value",
                mode=spec.mode,
                seed=spec.seed + len(done),  # (a continued search draws new points)
                points_to_evaluate=points or None,
                evaluated_rewards=[r["value"] for r in known] or None,
            )
            n_todo = max(0, spec.trials - len(done))
            param_space = {}
            tune_config = tune.TuneConfig(
                search_alg=search, num_samples=n_todo, max_concurrent_trials=max_concurrent
            )
        if n_todo == 0:
            return []
        storage = (out / "ray").resolve()
        runs = len(list(storage.iterdir())) if storage.is_dir() else 0
        trainable = tune.with_resources(
            tune.with_parameters(_ray_trial, spec_dict=spec.to_dict(), trials_dir=str(trials_dir)),
            resources,
        )
        tuner = tune.Tuner(
            trainable,
            param_space=param_space,
            tune_config=tune_config,
            run_config=tune.RunConfig(
                name=f"tune-{runs}", storage_path=str(storage), verbose=1 if progress else 0
            ),
        )
        grid = tuner.fit()
        errors = []
        for res in grid:
            if res.error is not None:
                cfg = res.config or {}
                overrides = (json.loads(cfg["overrides"]) if "overrides" in cfg else
                             {a.key: _value_text(a, cfg.get(f"p{i}")) for i, a in
                              enumerate(spec.axes)})  # fmt: skip
                errors.append({"overrides": overrides, "error": str(res.error).strip()[-2000:]})
        return errors
    finally:
        if started:
            ray.shutdown()


def _point(axis: Axis, text: str):
    return text if axis.choices is not None else float(text)
