"""Parameter sweeps and Monte Carlo studies on Dask distributed (`cosim sweep`).

A sweep file names a base scenario and what varies:

    scenario = "scheme_comparison.toml"   # relative to the sweep file; omitted: the default
    mode = "grid"                         # grid: every combination; zip: lists side by side
    samples = 20                          # Monte Carlo: 20 irregularity seeds per case
    seed = 1                              # first seed (seed, seed + 1, ...)
    timeseries = false                    # also write each case's time series and plots

    [vary]
    "train.speed" = [69.4, 83.3, 97.2]    # any scenario key, dotted

    [set]
    "simulation.distance" = 20.0          # fixed for every case

The number of cases is counted from the lists (before any case is built) and bounded by
`limits.sweep_cases`. Every case is checked (and the FMUs built) before any runs; the cases then
run on a `LocalCluster` of worker processes or on an existing scheduler, and their results come
back to this process, which writes `DIR/sweep.csv`, `DIR/cases/<id>/case.json` +
`summary.json` and `DIR/plots/`. The study folder is locked for the sweep (`cosim.folder_lock`).
A failing case is recorded with its error; a rerun into the same DIR reuses a case only if the
hash of its resolved scenario and FMU builds matches the one recorded with its results.
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .api import apply_dotted
from .errors import CosimError, ScenarioError
from .progress import progress_bar

SWEEP_KEYS = {"scenario", "mode", "samples", "seed", "timeseries", "vary", "set"}
VOLATILE = ("wall_time_s", "real_time_factor")  # summary entries that differ between runs
MIN_EVALUATED = 10.0  # m: a shared evaluation window shorter than this is warned about
SCHEMES = ("tcp",)  # scheduler address schemes: tls needs certificates, ucx/ws extra packages


def comparable(summary: dict) -> dict:
    """A summary without the entries that differ between identical runs (wall times)."""
    return {k: v for k, v in summary.items() if k not in VOLATILE}


@dataclass
class Case:
    """One run of a sweep: its id, the varied values and the Monte Carlo seed."""

    id: str
    values: dict                 # varied dotted key -> value
    seed: int | None = None      # irregularity seed of a Monte Carlo sample

    def record(self) -> dict:
        return {"id": self.id, "values": self.values, "seed": self.seed}


@dataclass
class Sweep:
    """A checked sweep file: the base scenario's tables and the cases."""

    source: str
    tables: dict                 # the base scenario with the fixed `set` merged in
    base_dir: Path
    scenario_source: str
    keys: list[str]
    cases: list[Case]
    timeseries: bool = False
    fixed: dict = field(default_factory=dict)
    evaluate: list | None = None  # the shared output.evaluate window [m] (set by check_cases)
    hashes: dict = field(default_factory=dict)  # case id -> scenario hash (set by check_cases)
    notes: list[str] = field(default_factory=list)  # what check_cases decided, for the log


def _read_text(path: Path, src: str) -> str:
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ScenarioError([f"cannot read the sweep file: {e.strerror}"], src) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError([f"not a UTF-8 text file (byte 0x{data[e.start]:02x} at offset "
                             f"{e.start}): a sweep file is TOML text"], src) from None


def count_cases(mode: str, vary: dict, samples: int | None) -> int:
    """The number of cases, from the list lengths alone (nothing is expanded)."""
    lengths = [len(v) for v in vary.values()]
    combos = math.prod(lengths) if mode == "grid" else (lengths[0] if lengths else 1)
    return combos * (samples or 1)


def sweep_limit(tables: dict) -> tuple[int | None, str | None]:
    """limits.sweep_cases of the base scenario (after [set]), or the default; or the problem."""
    from .limits import DEFAULT

    limits = tables.get("limits", {})
    v = limits.get("sweep_cases", DEFAULT.sweep_cases) if isinstance(limits, dict) else \
        DEFAULT.sweep_cases
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        return None, f"limits.sweep_cases = {v!r}: must be an integer >= 1"
    return v, None


def load_sweep(path) -> Sweep:
    """Read and check a sweep file; ScenarioError lists every problem of the file."""
    path = Path(path)
    src = str(path)
    try:
        spec = tomllib.loads(_read_text(path, src))
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"not valid TOML: {e}"], src) from None
    problems = [f"{k}: unknown key (known: {', '.join(sorted(SWEEP_KEYS))})"
                for k in spec if k not in SWEEP_KEYS]
    mode = spec.get("mode", "grid")
    if mode not in ("grid", "zip"):
        problems.append(f"mode = {mode!r}: must be grid or zip")
    samples, seed = spec.get("samples"), spec.get("seed", 1)
    for name, v, low in (("samples", samples, 1), ("seed", seed, 0)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
            problems.append(f"{name} = {v!r}: must be an integer >= {low}")
    vary, fixed = spec.get("vary", {}), spec.get("set", {})
    for name, table in (("vary", vary), ("set", fixed)):
        if not isinstance(table, dict):
            problems.append(f"{name}: must be a table of dotted scenario keys")
    if isinstance(vary, dict):
        for k, v in vary.items():
            if not isinstance(v, list) or not v:
                problems.append(f"vary.{k} = {v!r}: must be a non-empty list of values")
        lengths = {len(v) for v in vary.values() if isinstance(v, list)}
        if mode == "zip" and len(lengths) > 1:
            problems.append("vary: mode = zip needs lists of one length, got "
                            + ", ".join(f"{k} ({len(v)})" for k, v in vary.items()
                                        if isinstance(v, list)))  # the others are named above
    timeseries = spec.get("timeseries", False)
    if not isinstance(timeseries, bool):
        problems.append(f"timeseries = {timeseries!r}: must be true or false")
    scenario = spec.get("scenario")
    if scenario is not None and not isinstance(scenario, str):
        problems.append(f"scenario = {scenario!r}: must be a path (string)")
        scenario = None
    if problems:
        raise ScenarioError(problems, src)
    tables, scenario_source, base_dir = _base_tables(scenario, path.resolve().parent, src)
    if samples is not None and not _random_tables(tables):
        raise ScenarioError([f"samples = {samples}: the scenario {scenario_source} has no "
                             "[[irregularity.random]] table whose seed could vary"], src)
    tables = apply_dotted(tables, fixed, problems)
    problems = [f"set.{p}" for p in problems]
    # the bound first, from the list lengths: a million cases are refused, never expanded
    n = count_cases(mode, vary, samples)
    limit, why = sweep_limit(tables)
    if why:
        problems.append(why)
    elif n > limit:
        shape = " x ".join(str(len(v)) for v in vary.values()) or "1"
        problems.append(f"{n} cases ({mode} of {shape} values x {samples or 1} sample(s)): at most "
                        f"limits.sweep_cases = {limit} (raise it in the base scenario's [limits] "
                        "or with \"limits.sweep_cases\" in [set])")
    if problems:
        raise ScenarioError(problems, src)
    apply_dotted(tables, {k: v[0] for k, v in vary.items()}, found := [])  # key paths only
    problems += [f"vary.{p}" for p in found]
    if problems:
        raise ScenarioError(problems, src)
    keys = list(vary)
    combos = itertools.product(*vary.values()) if mode == "grid" else zip(*vary.values())
    seeds = [None] if samples is None else [seed + j for j in range(samples)]
    width = max(3, len(str(n - 1)))
    runs = ((dict(zip(keys, c)), s) for c in combos for s in seeds)
    cases = [Case(f"c{i:0{width}d}", values, s) for i, (values, s) in enumerate(runs)]
    return Sweep(src, tables, base_dir, scenario_source, keys, cases, timeseries, fixed)


def _base_tables(scenario, sweep_dir: Path, src: str) -> tuple[dict, str, Path]:
    """The base scenario's tables, source and directory (relative to the sweep file)."""
    from .scenario import read_toml

    if scenario is None:
        return read_toml(None)
    p = Path(scenario).expanduser()
    try:
        return read_toml(p if p.is_absolute() else sweep_dir / p)
    except ScenarioError as e:
        raise ScenarioError([f"scenario = {scenario!r}: {q}" for q in e.problems], src) from None


def _random_tables(tables: dict) -> list:
    irr = tables.get("irregularity", {})
    random = irr.get("random", []) if isinstance(irr, dict) else []
    return random if isinstance(random, list) else [random]


def case_tables(sweep: Sweep, case: Case, n_samples: int | None = None) -> dict:
    """The scenario tables of one case: base + fixed set + its values + its seed, and the
    sweep's shared evaluation window (when check_cases chose one).

    With several random irregularity tables, table k of sample seed s gets seed s + k·1000
    (distinct profiles per table and per sample).
    """
    tables = apply_dotted(sweep.tables, case.values, [])  # key paths checked by load_sweep
    if case.seed is not None:
        for k, table in enumerate(_random_tables(tables)):
            table["seed"] = case.seed + 1000 * k
    if sweep.evaluate is not None:
        tables.setdefault("output", {})["evaluate"] = list(sweep.evaluate)
    return tables


def scenario_hash(resolved: dict, fmus: dict) -> str:
    """SHA-256 of a run's resolved scenario and its FMUs' SHA-256 (role -> {"sha256"}): what a
    case's results were computed from (file paths of the FMUs aside: a remote worker's differ)."""
    shas = {role: (h or {}).get("sha256") for role, h in sorted(fmus.items())}
    text = json.dumps({"scenario": resolved, "fmus": shas}, sort_keys=True, separators=(",", ":"),
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _with(resolved: dict, seed: int | None, evaluate) -> dict:
    """The resolved scenario of a case planned with another seed and the shared window: only
    the random tables' seeds and output.evaluate differ (`case_tables`)."""
    out = json.loads(json.dumps(resolved))
    if seed is not None:
        for k, table in enumerate(out.get("irregularity", {}).get("random", [])):
            table["seed"] = seed + 1000 * k
    if evaluate is not None:
        out.setdefault("output", {})["evaluate"] = list(evaluate)
    return out


def _geometry(plan) -> tuple[float, float, str]:
    """A planned case's evaluation window by default: (x0, x1, why x0) [m] of the leading wheel."""
    from .indices import START_SETTLING_TIME

    sc = plan.scenario
    speed = sc["train"]["speed"]
    static = sc["simulation"]["start"] == "static"
    settle = START_SETTLING_TIME * speed if static else sc["simulation"]["run_in"]
    return plan.x_start + settle, plan.x_start + speed * plan.end_time, \
        "the start's settling distance" if static else "the run-in"


def check_cases(sweep: Sweep, progress: bool = False) -> None:
    """Plan every distinct case (seeds aside) before anything runs: every problem of every
    case in one ScenarioError, naming the case and its values. Builds the FMUs once.

    Also sets `sweep.hashes` (each case's scenario hash) and, when the scenario and the varied
    keys leave output.evaluate unset, `sweep.evaluate`: the stretch of track every case
    evaluates (from the latest end of a start transient to the earliest end of a run), so the
    cases' indices are comparable; an empty shared stretch keeps each case's own default.
    """
    from .api import plan
    from .provenance import fmu_hashes, resolved_scenario

    sweep.evaluate, sweep.notes = None, []  # planned without a shared window: chosen from the plans
    problems, planned = [], {}  # values key -> (resolved, fmus, geometry)
    bar = None
    if progress and len(sweep.cases) > 1:
        bar = progress_bar(len(sweep.cases), "case")
    for case in sweep.cases:
        if bar:
            bar.update(1)
        key = json.dumps(case.values, sort_keys=True, default=str)
        if key in planned:
            continue  # the same values with another seed: only the seed differs
        planned[key] = None
        try:
            p = plan(case_tables(sweep, case), source=sweep.scenario_source,
                     base_dir=sweep.base_dir)
        except ScenarioError as e:
            label = ", ".join(f"{k} = {v!r}" for k, v in case.values.items()) or "base scenario"
            problems += [f"case {case.id} ({label}): {p}" for p in e.problems]
            continue
        except CosimError as e:
            problems.append(f"case {case.id}: {e}")
            continue
        planned[key] = (resolved_scenario(p), fmu_hashes(p), _geometry(p))
    if bar:
        bar.close()
    if problems:
        raise ScenarioError(problems, sweep.source)
    output = sweep.tables.get("output", {})
    varied = any(k == "output.evaluate" or k.startswith("output.evaluate") for k in sweep.keys)
    if not (isinstance(output, dict) and output.get("evaluate") is not None) and not varied:
        x0, why = max((g[0], g[2]) for _, _, g in planned.values())
        x1 = min(g[1] for _, _, g in planned.values())
        if x1 > x0:
            # inward to the µm: a window start rounded down would fall inside a transient
            sweep.evaluate = [math.ceil(x0 * 1e6) / 1e6, math.floor(x1 * 1e6) / 1e6]
            sweep.notes.append(f"every case is evaluated over the same {x1 - x0:.2f} m (leading "
                               f"wheel from {x0:.2f} to {x1:.2f} m: from the end of the latest "
                               f"start transient ({why}) to the end of the shortest run; "
                               "output.evaluate sets another)")
            if x1 - x0 < MIN_EVALUATED:
                sweep.notes.append(f"warning: only {x1 - x0:.2f} m evaluated per case: run longer "
                                   "(\"simulation.distance\" in [set]) for indices worth comparing")
        else:
            sweep.notes.append("warning: the cases share no stretch of track after their start "
                               "transients: each keeps its own default window (its run after the "
                               "transient, or the whole run if shorter; run longer: "
                               "\"simulation.distance\" in [set])")
    sweep.hashes = {}
    for case in sweep.cases:
        resolved, fmus, _ = planned[json.dumps(case.values, sort_keys=True, default=str)]
        sweep.hashes[case.id] = scenario_hash(_with(resolved, case.seed, sweep.evaluate), fmus)


# --- one case (runs in a worker) -----------------------------------------------------------
@dataclass
class Recorded:
    """A run's channels without the FMU system (what a worker sends back)."""

    names: list[str]
    units: list[str]
    time: object
    rows: object

    @property
    def count(self) -> int:
        return len(self.time)

    def table(self):
        return self.time, self.rows


def run_case(tables: dict, source: str, base_dir: str, fmus: dict | None = None,
             timeseries: bool = False) -> dict:
    """Plan and run one case; never raises: {"status", "error", "summary", "recorded"}.

    `fmus` (cache path -> bytes) puts the client's FMU builds into this worker's cache
    when they are missing (a worker on another machine); on the client's machine they are there.
    """
    from .api import plan
    from .master import run_scenario

    try:
        if fmus:
            _materialize(fmus)
        p = plan(tables, source=source, base_dir=base_dir)
        outcome = run_scenario(p, None, progress=False, write=False)
    except CosimError as e:
        return {"status": "failed", "error": str(e), "summary": None, "recorded": None}
    except Exception as e:  # noqa: BLE001 - one case's bug must not stop the study
        return {"status": "failed", "error": f"{type(e).__name__}: {e}", "summary": None,
                "recorded": None}
    rec = None
    if timeseries:
        time, rows = outcome.recorder.table()
        rec = Recorded(list(outcome.recorder.names), list(outcome.recorder.units),
                       time.copy(), rows.copy())
    status = "done" if outcome.error is None else "failed"
    return {"status": status, "error": str(outcome.error) if outcome.error else None,
            "summary": outcome.summary, "recorded": rec}


def _materialize(fmus: dict) -> None:
    from .build import default_cache_dir

    root = default_cache_dir()
    for rel, data in fmus.items():
        target = root / rel
        if not target.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_suffix(f".tmp{os.getpid()}")
            tmp.write_bytes(data)
            tmp.replace(target)


def _fmu_payload() -> dict:
    """The built FMUs of the cache (path relative to it -> bytes), for remote workers."""
    from .build import default_cache_dir

    root = default_cache_dir() / "fmus"
    out = {}
    for p in root.rglob("*"):
        if p.is_file() and (p.suffix == ".fmu" or p.name.endswith(".key")):
            out[str(p.relative_to(root.parent))] = p.read_bytes()
    return out


# --- the study -----------------------------------------------------------------------------
def _read_json(path: Path):
    """A JSON file of the study folder through the bounded regular-file reader (a FIFO planted
    as case.json hung the rerun): FileNotFoundError if it is missing, ValueError if it is bad."""
    from .files import read_input

    if not os.path.lexists(path):
        raise FileNotFoundError(path)
    try:
        return json.loads(read_input(path, path.name))
    except CosimError as e:  # not a regular file, too big, unreadable
        raise ValueError(str(e)) from None


def stale_reason(case_dir: Path, case: Case, expected: str, timeseries: bool = False) -> str | None:
    """Why the case must run (again), or None if its stored results are of this very scenario.

    Done means: case.json says done and carries `expected` (the hash of the case's resolved
    scenario and FMU builds), and summary.json's own resolved scenario and FMU hashes give the
    same hash; a case.json written by hand or by an older version is not trusted.
    """
    try:
        record = _read_json(case_dir / "case.json")
    except FileNotFoundError:
        return "not run yet"
    except (OSError, ValueError):
        return "its case.json is unreadable"
    if not isinstance(record, dict):
        return "its case.json is not a table"
    if record.get("status") != "done":
        return f"the earlier run ended {record.get('status')!r}"
    stored = record.get("scenario_hash")
    if stored is None:
        return "its case.json has no scenario hash (not written by this cosim sweep)"
    if stored != expected:
        return "the scenario changed since it ran (base scenario, [set], its values or the FMUs)"
    try:
        summary = _read_json(case_dir / "summary.json")
        actual = scenario_hash(summary["resolved_scenario"], summary["fmus"])
    except FileNotFoundError:
        return "its summary.json is missing"
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return "its summary.json is unreadable or lacks the resolved scenario"
    if actual != expected:
        return "its summary.json is of another scenario than its case.json says"
    if timeseries and not (case_dir / "timeseries.csv").is_file():
        return "it ran without its time series (timeseries = true now)"
    return None


def check_address(scheduler: str) -> tuple[str, int]:
    """(host, port) of a `tcp://HOST:PORT` (or `HOST:PORT`) scheduler address; CosimError
    naming the address and the rule otherwise."""
    scheme, sep, rest = scheduler.partition("://")
    if not sep:
        scheme, rest = "tcp", scheduler
    if scheme not in SCHEMES:
        raise CosimError(f"--scheduler {scheduler}: the {scheme}:// protocol is not supported, only "
                         "tcp://HOST:PORT (tls:// needs certificates cosim has no way to pass, "
                         "ucx:// and ws:// need packages that are not installed)")
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CosimError(f"--scheduler {scheduler}: expected tcp://HOST:PORT, e.g. "
                         "tcp://10.0.0.5:8786")
    return host, int(port)


def probe_scheduler(scheduler: str, timeout: float) -> None:
    """Is a Dask scheduler listening at the address? A Dask comm sends its handshake (a
    length-prefixed msgpack frame naming its compression and pickle protocol) right after
    connecting; a listener that sends nothing within `timeout` [s] or something else is not one.
    Raises CosimError "no Dask scheduler at ADDRESS (...)"."""
    host, port = check_address(scheduler)
    data = b""
    deadline = time.monotonic() + timeout  # for the whole handshake: a trickle must not hang
    try:
        with socket.create_connection((host, port), timeout=timeout) as s:
            while len(data) < 8 or len(data) < 8 + int.from_bytes(data[:8], "little"):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError
                s.settimeout(left)
                chunk = s.recv(4096)
                if not chunk:
                    break
                data += chunk
                if len(data) >= 8 and int.from_bytes(data[:8], "little") > 1 << 16:
                    break  # no handshake is that long: not a Dask comm
    except TimeoutError:
        if not data:
            raise CosimError(f"no Dask scheduler at {scheduler} (a listener accepted but sent no "
                             f"Dask handshake within {timeout:g} s)") from None
        raise CosimError(f"no Dask scheduler at {scheduler} (a listener sent {len(data)} bytes "
                         f"but no complete Dask handshake within {timeout:g} s)") from None
    except OSError as e:
        raise CosimError(f"no Dask scheduler at {scheduler} (cannot connect: "
                         f"{e.strerror or e})") from None
    if not data:
        raise CosimError(f"no Dask scheduler at {scheduler} (the listener closed the connection "
                         "without a Dask handshake)")
    if b"pickle-protocol" not in data[:8 + (1 << 16)]:
        raise CosimError(f"no Dask scheduler at {scheduler} (the listener answered {data[:24]!r}, "
                         "not a Dask handshake)")


def _timeout_s(timeout) -> float:
    from dask.utils import parse_timedelta

    return float(parse_timedelta(timeout, default="s"))


WORKERS_PER_CORE = 4  # a case is one CPU-bound process: more workers than this only wait


def check_workers(workers: int | None) -> None:
    """--workers: an integer in 1..4 x the cores (100000 processes hung the machine's start)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise CosimError(f"--workers {workers}: the number of worker processes must be an "
                         "integer >= 1 (omitted: one per core)")
    cores = os.cpu_count() or 1
    if workers is not None and workers > WORKERS_PER_CORE * cores:
        raise CosimError(f"--workers {workers}: at most {WORKERS_PER_CORE * cores} worker "
                         f"processes ({WORKERS_PER_CORE} x the {cores} cores: each case is one "
                         "CPU-bound process, more would only wait; omitted: one per core)")


def connect(workers: int | None = None, scheduler: str | None = None, timeout: str = "10s"):
    """A Dask client: on the scheduler at ADDRESS (probed first; given up after `timeout`), or
    on a new LocalCluster of `workers` processes (default: the number of cores).
    Returns (client, cluster or None)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise CosimError("cosim sweep needs dask.distributed: pip install 'dask[distributed]'") from None
    check_workers(workers)
    if scheduler:
        probe_scheduler(scheduler, _timeout_s(timeout))
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError) as e:
            raise CosimError(f"cannot reach the Dask scheduler at {scheduler!r}: {e}") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def _stderr(line: str) -> None:
    print(f"cosim: {line}", file=sys.stderr)


def run_sweep(sweep: Sweep, out_dir, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, log=None) -> list[dict]:
    """Check every case, run those not done yet on Dask, write the table, cases and plots.

    The study folder is locked meanwhile (one sweep per folder). log: called with each line
    for the user (default: stderr). Returns the rows of sweep.csv (one per case, in case order).
    """
    from .folder_lock import locked

    log = log or _stderr
    out = Path(out_dir)
    check_workers(workers)
    if scheduler:
        check_address(scheduler)
    check_cases(sweep, progress)
    for line in sweep.notes:
        log(f"sweep: {line}")
    with locked(out, f"cosim sweep {sweep.source}", note=log, kind="study folder"):
        try:
            return _study(sweep, out, workers, scheduler, progress, log)
        except OSError as e:
            where = e.filename or out
            raise CosimError(f"study folder {out}: cannot write {where} "
                             f"({e.strerror or e})") from None


def _study(sweep: Sweep, out: Path, workers, scheduler, progress: bool, log) -> list[dict]:
    (out / "cases").mkdir(parents=True, exist_ok=True)
    why = {c.id: stale_reason(out / "cases" / c.id, c, sweep.hashes[c.id], sweep.timeseries)
           for c in sweep.cases}
    todo = [c for c in sweep.cases if why[c.id] is not None]
    fresh = sum(why[c.id] == "not run yet" for c in todo)
    log(f"sweep: {len(sweep.cases) - len(todo)} case(s) reused (their scenario hash matches), "
        f"{fresh} new, {len(todo) - fresh} to run again")
    for c in todo:
        if why[c.id] != "not run yet":
            log(f"sweep: {c.id} runs again: {why[c.id]}")
    if todo:
        client, cluster = connect(workers, scheduler)
        try:
            _run_on(client, sweep, todo, out, progress, remote=scheduler is not None, why=why)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    ran = {c.id: f"ran: {why[c.id]}" for c in todo}
    rows = [_row(sweep, c, out / "cases" / c.id, ran.get(c.id, "reused")) for c in sweep.cases]
    write_table(out / "sweep.csv", rows)
    from .sweep_plots import write_sweep_plots

    write_sweep_plots(out, sweep.keys, rows, monte_carlo=any(c.seed is not None for c in sweep.cases))
    return rows


def _run_on(client, sweep: Sweep, cases: list[Case], out: Path, progress: bool,
            remote: bool, why: dict) -> None:
    from dask.distributed import as_completed

    fmus = client.scatter(_fmu_payload(), broadcast=True) if remote else None
    futures = {}
    for case in cases:
        f = client.submit(run_case, case_tables(sweep, case), sweep.scenario_source,
                          str(sweep.base_dir), fmus, sweep.timeseries, key=f"cosim-{case.id}",
                          pure=False)
        futures[f] = case
    bar = None
    if progress:
        bar = progress_bar(len(cases), "case")
    try:
        for future in as_completed(futures):
            case = futures[future]
            try:
                result = future.result()
            except Exception as e:  # noqa: BLE001 - a worker that died: record, go on
                result = {"status": "failed", "error": f"the worker failed: {type(e).__name__}: {e}",
                          "summary": None, "recorded": None}
            _write_case(out / "cases" / case.id, case, result, sweep.scenario_source,
                        sweep.hashes[case.id], why[case.id])
            if bar:
                bar.update(1)
                bar.set_postfix_str(f"{case.id} {result['status']}")
    finally:
        if bar:
            bar.close()


def _write_case(case_dir: Path, case: Case, result: dict, scenario_source: str,
                expected: str, reason: str) -> None:
    """The case's results, then case.json with the scenario hash they were computed from
    (written last: a case interrupted in between has no case.json and runs again)."""
    from .results import _json_default, write_results

    case_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("summary.json", "case.json"):
        (case_dir / stale).unlink(missing_ok=True)
    if result["summary"] is not None:
        if result["recorded"] is not None:
            write_results(case_dir, result["recorded"], result["summary"])
            from .plots import write_plots

            if result["recorded"].count > 1:
                write_plots(case_dir, result["recorded"], result["summary"])
        else:
            (case_dir / "summary.json").write_text(
                json.dumps(result["summary"], indent=2, default=_json_default) + "\n")
    record = {**case.record(), "scenario": scenario_source, "status": result["status"],
              "error": result["error"], "scenario_hash": expected, "ran_because": reason}
    (case_dir / "case.json").write_text(json.dumps(record, indent=2, default=str) + "\n")


# --- the table -----------------------------------------------------------------------------
SKIP = ("scenario", "versions", "resolved_scenario", "fmus", "warnings", "error", "completed")


def flatten(summary: dict, prefix: str = "") -> dict:
    """Numeric leaves of a summary as dotted columns (metadata and text left out)."""
    out = {}
    for k, v in summary.items():
        if not prefix and k in SKIP:
            continue
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[name] = v
        elif v is None:
            out[name] = None
    return out


def _row(sweep: Sweep, case: Case, case_dir: Path, run: str = "") -> dict:
    try:
        record = _read_json(case_dir / "case.json")
    except (OSError, ValueError):
        record = {"status": "not run", "error": None}
    row = {"case": case.id, **case.values}
    if case.seed is not None:
        row["seed"] = case.seed
    row["status"] = record.get("status")
    row["error"] = record.get("error") or ""
    row["run"] = run  # "reused" or "ran: why" (not run yet, the scenario changed, ...)
    try:
        row.update(flatten(_read_json(case_dir / "summary.json")))
    except (OSError, ValueError):
        pass
    return row


def write_table(path: Path, rows: list[dict]) -> None:
    """sweep.csv: one row per case; columns in first-seen order, empty where a case has none."""
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, restval="")
        w.writeheader()
        for row in rows:
            w.writerow({k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
                        for k, v in row.items()})
