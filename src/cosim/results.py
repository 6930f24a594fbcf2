"""Results: timeseries.csv, timeseries.h5 (with units), summary.json, and how they survive.

Survival: the output folder is checked writable before the run (`prepare_directory`), which
also removes the result files of an earlier run there (only the names this module writes:
an old complete summary must not sit beside a new partial series), writes a summary saying
the run is under way and reserves room for the final one (a full disk still gets it). The time series is streamed to `timeseries.csv.partial` during
the run (`CsvStream`, a flush every few seconds), renamed to `timeseries.csv` at the end;
every other file is written under a temporary name and renamed, so a file of the final name
is always complete. A write that fails (a full disk) stops the run; the CSV is cut back to
its last complete row; `summary.json`, written last, says what was written and why the run
is incomplete (`completed: false`, `reason`, `error`).

The summary's indices are computed by `cosim.indices`.

CSV header: `time [s]`, then `channel [unit]`, e.g. `car1.wheel[1].F [N]`: read it with
`pandas.read_csv(path)` or `numpy.loadtxt(path, delimiter=",", skiprows=1)`.
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import time as _time
from pathlib import Path

import numpy as np

from .errors import CosimError
from .bands import THIRD_OCTAVE_CSV, write_third_octave_csv
from .indices import lowpass, summarize  # noqa: F401  the indices live in cosim.indices
from .plots3d import PLOTS_3D

CSV, H5, SUMMARY = "timeseries.csv", "timeseries.h5", "summary.json"
PARTIAL = CSV + ".partial"
PLOTS = ("wheel_forces.png", "displacements.png", "carbody.png", "carbody_spectrum.png",
         "monitors.png", "irregularity.png", "irregularity_psd.png") + PLOTS_3D  # cosim.plots(3d)
FLUSH_SECONDS = 2.0  # the streamed CSV is at most this much wall time behind the run
RESERVE, RESERVE_BYTES = ".summary-reserve", 128 << 10  # room kept for the summary on a full disk


def csv_header(names, units) -> str:
    """`time [s],car1.wheel[1].F [N],...` (a unit-less channel gets [1])."""
    return ",".join(["time [s]", *(f"{n} [{u or '1'}]" for n, u in zip(names, units))])


def write_csv(path: Path, names, time, rows, units=None) -> None:
    """The whole table at once, under a temporary name renamed into place."""
    units = units or [""] * len(names)

    def write(tmp):
        np.savetxt(tmp, np.column_stack([time, rows]), delimiter=",",
                   header=csv_header(names, units), comments="", fmt="%.9g")
    atomic(path, write)


def atomic(path: Path, write) -> Path:
    """`write(tmp)` then rename tmp -> path: a file of this name is always complete."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.unlink(missing_ok=True)  # whatever is there (a FIFO would block the write)
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def prepare_directory(out: Path, scenario: str = "") -> None:
    """Before a run: `out` exists and is writable, an earlier run's result files are gone.

    Raises CosimError naming the folder and the reason (a path under a file, read-only, ...).
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".cosim-write-test"
        probe.unlink(missing_ok=True)  # a FIFO left under this name would block the write
        probe.write_bytes(b"x")
        probe.unlink()
        from .snapshots import FILES as SNAPSHOTS
        from .structure_plots import PLOTS as STRUCTURE_PLOTS

        for name in (CSV, PARTIAL, H5, SUMMARY, *SNAPSHOTS,
                     *(f"plots/{p}" for p in PLOTS + STRUCTURE_PLOTS)):
            (out / name).unlink(missing_ok=True)
        for old in (out / THIRD_OCTAVE_CSV, *out.glob("plots/third_octave_*.png")):  # cosim.bands
            old.unlink(missing_ok=True)
        for tmp in out.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
        (out / RESERVE).unlink(missing_ok=True)  # (a FIFO planted there hung the run)
        with open(out / RESERVE, "wb") as f:  # freed just before the final summary is written
            f.write(bytes(RESERVE_BYTES))
            os.fsync(f.fileno())
        atomic(out / SUMMARY, lambda tmp: tmp.write_text(json.dumps(
            {"completed": False, "reason": "running",
             "error": "the run was started and has not finished (if no process is running, "
                      "it ended without writing its results: see timeseries.csv.partial)",
             "scenario": scenario}, indent=2) + "\n"))
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        raise CosimError(f"results directory {out}: not writable ({where}{e.strerror or e}); "
                         "nothing was run") from None


class CsvStream:
    """Observer: appends the recorder's new rows to timeseries.csv.partial every few seconds.

    A failed write (a full disk) cuts the file back to its last complete row and raises
    CosimError: the run stops, the rows written so far stay readable.
    """

    flush_seconds = FLUSH_SECONDS

    def __init__(self, out: Path, recorder):
        self.path = Path(out) / PARTIAL
        self.recorder = recorder
        self.written = 0  # recorder rows already in the file
        self._last = _time.monotonic()
        self._file = None
        self._good = 0  # file size after the last complete flush
        self.broken = None  # the reason, once a write failed (the file is then left alone)

    def observe(self, n: int, t: float, ex=None, iterations: int = 1) -> None:
        if _time.monotonic() - self._last >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        from .errors import RunStopped

        self._last = _time.monotonic()
        if self.broken:
            raise RunStopped(f"{self.broken}: the run was stopped", reason="write-failed")
        try:
            if self._file is None:
                self._file = open(self.path, "w", newline="")
                self._file.write(csv_header(self.recorder.names, self.recorder.units) + "\n")
                self._commit()
            while self.written < self.recorder.count:  # in chunks: a full disk keeps what fits
                end = min(self.written + self.CHUNK, self.recorder.count)
                np.savetxt(self._file, np.column_stack([self.recorder.time[self.written:end],
                                                        self.recorder.rows[self.written:end]]),
                           delimiter=",", fmt="%.9g")
                self._commit()
                self.written = end
        except OSError as e:
            self._cut()
            self.broken = (f"writing {self.path.name} failed ({e.strerror or e}) after "
                           f"{self.written} complete rows")
            raise RunStopped(f"{self.broken}: the run was stopped", reason="write-failed") from None

    CHUNK = 256  # rows per write

    def _commit(self) -> None:
        """Make what was written durable and remember where the last complete row ends."""
        self._file.flush()
        os.fsync(self._file.fileno())
        self._good = self._file.tell()

    def _cut(self) -> None:
        """Back to the last complete row (closing may write more of the buffer first)."""
        try:
            if self._file is not None:
                self._file.close()
        except OSError:
            pass
        self._file = None
        try:
            os.truncate(self.path, self._good)
        except OSError:
            pass

    def close(self) -> Path | None:
        """Final flush; rename to timeseries.csv (None and the partial file kept if it fails)."""
        try:
            self.flush()
        except CosimError:
            return None
        self._file.close()
        self._file = None
        final = self.path.with_name(CSV)
        os.replace(self.path, final)
        return final


def write_hdf5(path: Path, names, units, time, rows, attrs: dict) -> None:
    """One dataset per channel with its unit, plus `time`; run metadata as file attributes."""
    atomic(path, lambda tmp: _write_hdf5(tmp, names, units, time, rows, attrs))


def _write_hdf5(path: Path, names, units, time, rows, attrs: dict) -> None:
    import h5py

    with h5py.File(path, "w") as f:
        d = f.create_dataset("time", data=time)
        d.attrs["unit"] = "s"
        g = f.create_group("channels")
        for i, (name, unit) in enumerate(zip(names, units)):
            d = g.create_dataset(name, data=rows[:, i], compression="gzip", shuffle=True)
            d.attrs["unit"] = unit
        for k, v in attrs.items():
            f.attrs[k] = json.dumps(v) if isinstance(v, (dict, list)) else v


def versions() -> dict:
    import fmpy
    import numpy
    import pythonfmu
    import scipy

    from . import __version__

    return {"cosim": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "fmpy": fmpy.__version__, "pythonfmu": pythonfmu.__version__}


def write_results(out: Path, recorder, summary: dict, hdf5: bool = True, stream=None,
                  extra=None) -> list[Path]:
    """Write the time series (CSV, HDF5), `extra(out)` (plots) and summary.json, last.

    stream: the run's CsvStream (its file is completed and renamed) or None (CSV written now).
    A file that cannot be written is named in the summary (`write_errors`, `completed`
    false; `summary` is updated in place) and the others are still written; a summary that
    cannot be written raises CosimError. Returns the paths written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    time, rows = recorder.table()
    written, failed = [], {}

    def attempt(name, fn):
        try:
            result = fn()
        except OSError as e:
            failed[name] = e.strerror or str(e)
            return
        written.extend(result if isinstance(result, list) else [result] if result else [])

    if stream is not None:
        attempt(CSV, lambda: stream.close() or _kept_partial(stream, failed))
    else:
        attempt(CSV, lambda: write_csv(out / CSV, recorder.names, time, rows, recorder.units)
                or out / CSV)
    if hdf5:
        need, free = 8 * (rows.size + len(time)) + (1 << 20), shutil.disk_usage(out).free
        if free < need:  # HDF5 on a full disk can crash the process (seen: SIGSEGV in libhdf5)
            failed[H5] = f"not written: {free} bytes free on the disk, it needs up to {need}"
        else:
            attempt(H5, lambda: write_hdf5(out / H5, recorder.names, recorder.units, time, rows,
                                           {"summary": summary}) or out / H5)
    attempt(THIRD_OCTAVE_CSV, lambda: write_third_octave_csv(out / THIRD_OCTAVE_CSV, summary))
    if extra is not None:
        attempt("plots", lambda: extra(out))
    if failed:
        summary.update(completed=False, write_errors=failed,
                       reason=summary.get("reason") or "write-failed",
                       error=summary.get("error") or "writing the results failed: " + "; ".join(
                           f"{k}: {v}" for k, v in failed.items()))
    summary["files"] = [p.name if p.parent == out else str(p.relative_to(out)) for p in written]
    (out / RESERVE).unlink(missing_ok=True)
    try:
        atomic(out / SUMMARY, lambda tmp: tmp.write_text(
            json.dumps(summary, indent=2, default=_json_default) + "\n"))
    except OSError as e:
        raise CosimError(f"{out / SUMMARY}: cannot be written ({e.strerror or e}); written: "
                         f"{', '.join(str(p) for p in written) or 'nothing'}") from None
    return written + [out / SUMMARY]


def write_failure(out: Path, scenario: str, error: BaseException) -> None:
    """summary.json of a run that failed before its first step (nothing else was written)."""
    reason = "interrupted" if isinstance(error, KeyboardInterrupt) else "failed"
    (Path(out) / RESERVE).unlink(missing_ok=True)
    try:
        atomic(Path(out) / SUMMARY, lambda tmp: tmp.write_text(json.dumps(
            {"completed": False, "reason": reason, "error": str(error) or type(error).__name__,
             "scenario": scenario, "files": []}, indent=2) + "\n"))
    except OSError:
        pass  # the error being raised says more than this one


def _kept_partial(stream, failed) -> Path:
    failed.setdefault(CSV, f"{stream.broken}; kept as {stream.path.name}")
    return stream.path


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)
