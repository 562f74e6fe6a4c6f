"""What a sweep is: the reproduction, the swept keys and their values, the metric; and one trial.

A trial is one reproduction (``jaxgrasp reproduce NAME``) with ``--set`` overrides, run into its
own folder ``OUT/trials/<id>/`` (the id is a hash of the overrides, so a rerun of the same sweep
finds it again). ``run_trial`` writes ``trial.json`` there, atomically, when the reproduction
has finished: a trial with that file is done and never runs again; a trial killed before it
resumes from the reproduction's own checkpoints in its folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
import time
from pathlib import Path

import yaml

SEARCHES = ("grid", "optuna")
MODES = ("max", "min")
TRIAL_FILE = "trial.json"
_NUMBER = r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
_RANGE = re.compile(f"^{_NUMBER}:{_NUMBER}$")  # LOW:HIGH


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept config key: a list of values (YAML texts, as ``--set`` takes them), or, for
    optuna only, a float range [low, high], log-uniform if ``log``."""

    key: str
    choices: tuple[str, ...] | None = None
    low: float | None = None
    high: float | None = None
    log: bool = False

    @property
    def is_range(self) -> bool:
        return self.choices is None


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep over one reproduction.

    Attributes:
      reproduction: a name of ``jaxgrasp reproduce --list``.
      axes: the swept keys.
      metric: a row of the reproduction's results (its ``metric`` name, or a part of the name
        that only one row has); None: the first row.
      mode: "max" or "min": which way the metric is better (optuna's direction, the best row).
      search: "grid" (every combination of the axes' values) or "optuna" (``trials`` trials
        drawn by optuna's TPE sampler, seeded by ``seed``).
      trials: how many trials an optuna search runs.
      fixed: ``--set`` overrides of every trial (KEY=VALUE texts).
      quick: start from the reproduction's quick setting (``reproduce --quick``).
      config: the base YAML (None: the reproduction's own config file).
      seed: optuna's sampler seed.
    """

    reproduction: str
    axes: tuple[Axis, ...]
    metric: str | None = None
    mode: str = "max"
    search: str = "grid"
    trials: int | None = None
    fixed: tuple[str, ...] = ()
    quick: bool = False
    config: str | None = None
    seed: int = 0

    def __post_init__(self):
        from jaxgrasp.experiments import REPRODUCTIONS

        if self.reproduction not in REPRODUCTIONS:
            raise ValueError(
                f"reproduction must be one of {list(REPRODUCTIONS)}, got {self.reproduction!r}"
            )
        if not self.axes:
            raise ValueError("axes: a sweep needs at least one swept key (--grid KEY=V1,V2)")
        keys = [a.key for a in self.axes]
        if len(set(keys)) != len(keys):
            raise ValueError(f"axes: a key is swept twice: {keys}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.search not in SEARCHES:
            raise ValueError(f"search must be one of {SEARCHES}, got {self.search!r}")
        if self.search == "optuna":
            if not (isinstance(self.trials, int) and self.trials >= 1):
                raise ValueError(f"trials must be an int >= 1 with optuna, got {self.trials!r}")
        elif any(a.is_range for a in self.axes):
            bad = [a.key for a in self.axes if a.is_range]
            raise ValueError(f"axes {bad}: ranges need --search optuna (a grid needs values)")

    def base_overrides(self) -> list[str]:
        """The overrides every trial starts from: the quick setting, then ``fixed``."""
        quick = list(self.load_config([]).quick) if self.quick else []
        return quick + list(self.fixed)

    def config_path(self) -> Path:
        from jaxgrasp.experiments import CONFIG_DIR, REPRODUCTIONS

        return (
            Path(self.config) if self.config else CONFIG_DIR / REPRODUCTIONS[self.reproduction][1]
        )

    def module(self):
        import importlib

        from jaxgrasp.experiments import REPRODUCTIONS

        return importlib.import_module(REPRODUCTIONS[self.reproduction][0])

    def load_config(self, overrides: list[str]):
        from jaxgrasp import config as config_lib

        return config_lib.load(self.config_path(), self.module().Config, overrides)

    def check(self) -> None:
        """Every grid point (or each range's ends) builds a valid config: a bad key or value is
        an error before any trial runs."""
        base = self.base_overrides()
        for axis in self.axes:
            values = axis.choices or (repr(axis.low), repr(axis.high))
            for v in values:
                try:
                    self.load_config(base + [f"{axis.key}={v}"])
                except ValueError as err:
                    raise ValueError(f"--grid {axis.key}={v}: {err}") from None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> SweepSpec:
        data = dict(data)
        data["axes"] = tuple(
            Axis(**{**a, "choices": None if a.get("choices") is None else tuple(a["choices"])})
            for a in data["axes"]
        )
        data["fixed"] = tuple(data.get("fixed", ()))
        return cls(**data)


def split_top_level(text: str) -> list[str]:
    """``text`` split at commas outside brackets and braces: "1,[2,3],{a: 4}" -> 3 parts."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts]


def parse_axis(text: str) -> Axis:
    """``KEY=V1,V2,...`` (values as ``--set`` parses them), ``KEY=LOW:HIGH`` or
    ``KEY=log:LOW:HIGH`` (float ranges, optuna only)."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise ValueError(f"--grid must be KEY=V1,V2,... or KEY=LOW:HIGH, got {text!r}")
    rest = rest.strip()
    log = rest.startswith("log:")
    span = _RANGE.match(rest[4:] if log else rest)
    if log and span is None:
        raise ValueError(f"--grid {key}: log ranges are log:LOW:HIGH, got {rest!r}")
    if span is not None:
        low, high = float(span[1]), float(span[2])
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ValueError(f"--grid {key}: a range needs finite LOW < HIGH, got {rest!r}")
        if log and low <= 0:
            raise ValueError(f"--grid {key}: a log range needs LOW > 0, got {rest!r}")
        return Axis(key, low=low, high=high, log=log)
    choices = tuple(split_top_level(rest))
    if any(c == "" for c in choices):
        raise ValueError(f"--grid {key}: an empty value in {rest!r}")
    if len(set(choices)) != len(choices):
        raise ValueError(f"--grid {key}: a value is given twice in {rest!r}")
    return Axis(key, choices=choices)


def load_spec_file(path: str | Path) -> dict:
    """A sweep YAML (``configs/sweep_*.yaml``) as SweepSpec keyword arguments: ``reproduction``,
    ``grid`` (key -> list of values, or "LOW:HIGH" / "log:LOW:HIGH"), and optionally
    ``metric``, ``mode``, ``search``, ``trials``, ``set`` (fixed overrides), ``quick``,
    ``config``, ``seed``."""
    path = Path(path)
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a sweep file must be a mapping")
    known = {"reproduction", "grid", "metric", "mode", "search", "trials", "set", "quick",
             "config", "seed"}  # fmt: skip
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; valid keys: {sorted(known)}")
    if "reproduction" not in data or not isinstance(data.get("grid"), dict):
        raise ValueError(f"{path}: needs 'reproduction' and a 'grid' mapping")
    axes = []
    for key, values in data["grid"].items():
        if isinstance(values, str):
            axes.append(parse_axis(f"{key}={values}"))
        elif isinstance(values, list) and values:
            texts = [v if isinstance(v, str) else yaml.safe_dump(v, default_flow_style=True)
                     .strip().removesuffix("...").strip() for v in values]  # fmt: skip
            axes.append(parse_axis(f"{key}=" + ",".join(texts)))
        else:
            raise ValueError(f"{path}: grid.{key} must be a list of values or a range string")
    out = {k: v for k, v in data.items() if k not in ("grid", "set")}
    out["axes"] = tuple(axes)
    out["fixed"] = tuple(data.get("set", ()))
    return out


def grid_trials(spec: SweepSpec) -> list[dict[str, str]]:
    """Every combination of the axes' values, the last axis fastest: [{key: value text}]."""
    keys = [a.key for a in spec.axes]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(
        *(a.choices for a in spec.axes))]  # fmt: skip


def trial_id(overrides: dict[str, str]) -> str:
    """A short stable name for a trial's overrides (its folder under trials/)."""
    text = json.dumps(sorted(overrides.items()))
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def pick_metric(rows: list[dict], metric: str | None) -> dict:
    """The row of a reproduction's results that ``metric`` names: its exact name, else the one
    row whose name contains it; None: the first row."""
    if not rows:
        raise ValueError("the reproduction returned no rows")
    if metric is None:
        return rows[0]
    exact = [r for r in rows if r["metric"] == metric]
    if exact:
        return exact[0]
    hits = [r for r in rows if metric in r["metric"]]
    if len(hits) == 1:
        return hits[0]
    names = [r["metric"] for r in (hits or rows)]
    what = "matches several rows" if hits else "names no row"
    raise ValueError(f"metric {metric!r} {what}; rows: {names}")


def read_trial(folder: str | Path) -> dict | None:
    """A finished trial's record (``trial.json``), or None if it has not finished."""
    path = Path(folder) / TRIAL_FILE
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def run_trial(spec: SweepSpec, overrides: dict[str, str], trials_dir: str | Path) -> dict:
    """Run one trial in this process (or return its record if it has finished already).

    Returns the record written to ``trials_dir/<id>/trial.json``: {"trial", "overrides",
    "metric", "value", "unit", "wall_seconds", "finished_at", "rows"} (rows: every row of the
    reproduction's results, metric / ours / unit); raises ValueError for an override the config
    refuses or a metric no row has."""
    folder = Path(trials_dir) / trial_id(overrides)
    done = read_trial(folder)
    if done is not None:
        return done
    from jaxgrasp.io import write_json_atomic

    cfg = spec.load_config(spec.base_overrides() + [f"{k}={v}" for k, v in overrides.items()])
    t0 = time.perf_counter()
    result = spec.module().run(cfg, str(folder), progress=False)
    if result.get("complete") is False:  # stopped at a wall budget: not a finished trial
        raise RuntimeError(f"trial {folder.name} stopped at its wall budget; rerun to resume it")
    row = pick_metric(result["rows"], spec.metric)
    value = float(row["ours"])
    record = {
        "trial": folder.name,
        "overrides": overrides,
        "metric": row["metric"],
        "value": value if math.isfinite(value) else None,
        "unit": row.get("unit", ""),
        "wall_seconds": time.perf_counter() - t0,
        "finished_at": time.time(),  # (the order of an optuna search's trials)
        "rows": [{k: r.get(k) for k in ("metric", "ours", "unit")} for r in result["rows"]],
    }
    write_json_atomic(record, folder / TRIAL_FILE)
    return record
