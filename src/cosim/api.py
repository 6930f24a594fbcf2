"""The Python API: `cosim.run(scenario, **overrides)` -> `Result` (summary and time series).

    import cosim
    r = cosim.run("examples/wheel_flat.toml", **{"train.speed": 40.0})
    r.summary["max_load_reduction_rate"]
    r.timeseries.plot.scatter(x="car1.wheel[1].x", y="car1.wheel[1].F", s=1)

The time series are an xarray Dataset: time is the coordinate, every channel a variable with
its unit as an attribute. A pandas DataFrame would hold the same table, but its attributes are
experimental and lost by most operations; a Dataset keeps units per channel through selections
and writes them to netCDF/HDF5, and a study can stack runs along a case dimension.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

from .errors import CosimError


@dataclass
class Result:
    """What `run` returns.

    Attributes:
        summary: the indices and run metadata (the content of summary.json).
        files: the files written (empty unless `out_dir` was given).
        error: the CosimError that stopped the run early (results are then partial), or None.
        plan: the checked, sized run (`cosim.master.Plan`).
    """

    summary: dict
    files: list[Path] = field(default_factory=list)
    error: CosimError | None = None
    plan: object = None
    _recorder: object = None
    _dataset: object = None

    @property
    def completed(self) -> bool:
        return self.error is None

    @property
    def timeseries(self):
        """Every recorded channel as an xarray Dataset (coordinate `time` [s]; units in attrs)."""
        if self._dataset is None:
            self._dataset = to_dataset(self._recorder)
        return self._dataset


def to_dataset(recorder):
    """An xarray Dataset of a Recorder: one variable per channel, `unit` attribute on each."""
    import xarray as xr

    time, rows = recorder.table()
    data = {name: ("time", rows[:, i].copy(), {"unit": unit})
            for i, (name, unit) in enumerate(zip(recorder.names, recorder.units))}
    return xr.Dataset(data, coords={"time": ("time", time.copy(), {"unit": "s"})})


def apply_dotted(raw: dict, overrides: dict, problems: list[str]) -> dict:
    """A copy of `raw` with {"key.path": value} merged in; malformed paths become problems.

    Key paths are those of `--set` and of the error messages (`cosim.overrides`):
    `train.speed`, `irregularity.random[0].seed` (0-based), and inside `parameters` / `map` the
    rest of the path is one FMU name (`train.parameters.carbody.mass`). A table value merges
    into the table it replaces (the other keys stay). None is refused (a problem), not taken as
    "not given": an override that changes nothing is a mistake.
    """
    from .overrides import _set, split_path
    from .scenario import SCHEMA

    out = copy.deepcopy(raw)
    for key, value in overrides.items():
        if (where := _none_in(value)) is not None:  # TOML has no null: None would mean "absent"
            problems.append(f"{key}{where} = None: not a value (leave the key out for its default)")
            continue
        parts = split_path(key, SCHEMA)
        why = parts if isinstance(parts, str) else _set(out, parts, copy.deepcopy(value))
        if why:
            problems.append(f"{key}: {why} (a key path is like irregularity.random[0].seed)")
    return out


def _none_in(value, path: str = "") -> str | None:
    """The key path (relative, "" for the value itself) of the first None inside value, or None."""
    stack = [(value, path)]
    while stack:
        v, p = stack.pop()
        if v is None:
            return p
        if isinstance(v, dict):
            stack.extend((w, f"{p}.{k}") for k, w in v.items())
        elif isinstance(v, (list, tuple)):
            stack.extend((w, f"{p}[{i}]") for i, w in enumerate(v))
    return None


def plan(scenario=None, *, source: str = "<dict>", base_dir=None, **overrides):
    """Load, merge the dotted overrides into, check and plan a scenario (ScenarioError lists
    every problem). `scenario`: a TOML path, a dict of tables, or None (the default scenario);
    a dict's relative file names are taken from `base_dir` (default: the working directory)."""
    from .master import plan_run
    from .scenario import check_scenario, read_toml

    if isinstance(scenario, dict):
        raw, base = scenario, Path(base_dir) if base_dir else Path.cwd()
    else:
        raw, source, base = read_toml(scenario)
    problems: list[str] = []
    sc = check_scenario(apply_dotted(raw, overrides, problems), source, base, problems)
    return plan_run(sc, problems)


def run(scenario=None, *, out_dir=None, progress: bool = True, source: str = "<dict>",
        base_dir=None, **overrides) -> Result:
    """Run a scenario and return its `Result`.

    Args:
        scenario: a scenario TOML path, a dict of tables (as the TOML would give), or None for
            the embedded default scenario.
        out_dir: write timeseries.csv/.h5, summary.json and plots there (None: write nothing).
        progress: show progress (a widget in notebooks, a bar on a terminal, plain lines otherwise).
        source, base_dir: for a dict, its name in messages and the directory its relative
            file names (measured profiles, FMUs) are taken from (default: working directory).
        **overrides: dotted scenario keys, e.g. ``**{"train.speed": 80.0, "simulation.dt": 5e-5}``.

    Raises ScenarioError (every problem listed) before anything runs; a run that stops early
    (divergence, interrupt) returns a Result with `error` set and the partial results.
    """
    from .master import run_scenario

    p = plan(scenario, source=source, base_dir=base_dir, **overrides)
    outcome = run_scenario(p, Path(out_dir) if out_dir else None, progress=progress,
                           write=out_dir is not None)
    return Result(outcome.summary, outcome.files, outcome.error, p, outcome.recorder)
