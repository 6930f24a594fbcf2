"""Results survive (issue 12 item 2): a bad folder is refused before the run, signals and a full
disk leave readable files and an honest summary, stale files of an earlier run are removed."""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cosim import results
from cosim.cli import main
from cosim.interrupt import StopRequest, catching

SHORT = """
[simulation]
end_time = 0.01
[train]
x_start = 97.0
[output]
plots = false
"""
LONG = SHORT.replace("end_time = 0.01", "end_time = 1.0").replace("x_start = 97.0", "x_start = 40.0")


@pytest.fixture
def scenario(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SHORT)
    return p


def load_csv(path):
    """The one-line reads the results docs promise (numpy; pandas.read_csv reads it as is)."""
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_a_folder_under_a_file_is_refused_before_the_run(scenario, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    assert main(["run", str(scenario), "-o", str(tmp_path / "a_file" / "sub"), "-q"]) == 2
    out, err = capsys.readouterr()
    assert "results directory" in err and "not writable" in err and "nothing was run" in err
    assert "steps" not in out and "Traceback" not in err  # nothing was computed


@pytest.mark.parametrize("name", [".summary-reserve", ".cosim-write-test"])
def test_a_fifo_left_under_a_working_file_name_does_not_block_the_run(tmp_path, name):
    """The reserve and the write probe were opened for writing as found: a FIFO there blocked
    the run for ever. They are removed first (a folder there is named in the error)."""
    import threading

    from cosim.errors import CosimError
    from cosim.results import prepare_directory

    os.mkfifo(tmp_path / name)
    t = threading.Thread(target=prepare_directory, args=(tmp_path, "<test>"), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive()
    # the reserve is now a regular file of the run; the probe is removed after its write
    assert (tmp_path / name).is_file() == (name == ".summary-reserve")
    (tmp_path / name).unlink(missing_ok=True)
    (tmp_path / name).mkdir()
    with pytest.raises(CosimError, match=f"not writable \\({tmp_path / name}: Is a directory\\)"):
        prepare_directory(tmp_path, "<test>")


def test_an_atomic_write_does_not_block_on_a_fifo_under_its_temporary_name(tmp_path):
    import threading

    from cosim.results import atomic

    os.mkfifo(tmp_path / ".summary.json.tmp")  # e.g. in a sweep's case folder
    t = threading.Thread(target=atomic, args=(tmp_path / "summary.json",
                                              lambda tmp: tmp.write_text("{}\n")), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive() and (tmp_path / "summary.json").read_text() == "{}\n"


def test_stale_files_of_an_earlier_run_are_removed(scenario, tmp_path):
    out = tmp_path / "out"
    (out / "plots").mkdir(parents=True)
    for name in ("timeseries.h5", "timeseries.csv.partial", "plots/carbody.png", ".summary.json.tmp"):
        (out / name).write_text("old")
    (out / "summary.json").write_text('{"completed": true}')
    (out / "notes.txt").write_text("mine")
    scenario.write_text(SHORT + "hdf5 = false\n")
    assert main(["run", str(scenario), "-o", str(out), "-q"]) == 0
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert left == ["notes.txt", "summary.json", "timeseries.csv"]  # the user's file is kept
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is True and s["reason"] is None and s["files"] == ["timeseries.csv"]


def _run_and_signal(tmp_path, signals):
    path = tmp_path / "long.toml"
    path.write_text(LONG)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(path), "-o", str(out), "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = out / "timeseries.csv.partial"
    deadline = time.monotonic() + 120
    while not (partial.is_file() and partial.stat().st_size > 10_000):  # the run is streaming
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.2)
    for s in signals:
        p.send_signal(s)
        time.sleep(0.05)
    stdout, stderr = p.communicate(timeout=120)
    return p.returncode, out, stderr


@pytest.mark.parametrize("signals, reason", [
    ([signal.SIGTERM], "terminated"),
    ([signal.SIGINT, signal.SIGINT], "interrupted"),  # the second Ctrl-C cuts nothing short
])
@pytest.mark.slow
def test_a_signal_stops_the_run_and_keeps_readable_results(tmp_path, signals, reason):
    import h5py

    code, out, err = _run_and_signal(tmp_path, signals)
    assert code == 3, err
    assert "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is False and s["reason"] == reason, s
    assert signal.Signals(signals[0]).name in s["error"]
    header, data = load_csv(out / "timeseries.csv")
    assert header[0] == "time [s]" and 10 < len(data) < 10_001  # stopped before the end
    assert s["steps"] == len(data) - 1  # the summary describes exactly what was recorded
    with h5py.File(out / "timeseries.h5") as f:
        assert len(f["time"]) == len(data)
    assert not (out / "timeseries.csv.partial").exists()


def test_a_full_disk_while_streaming_stops_the_run_honestly(scenario, tmp_path, monkeypatch):
    """ENOSPC on the 3rd chunk: the CSV is cut back to its last complete row, the run stops,
    the HDF5 (from memory) and the summary say what happened."""
    monkeypatch.setattr(results.CsvStream, "flush_seconds", 0.0)  # a chunk every step
    real, calls = np.savetxt, []

    def savetxt(f, rows, **kw):
        calls.append(len(rows))
        if len(calls) == 3 and not isinstance(f, (str, os.PathLike)):
            f.write("12345,6")  # half a row, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(f, rows, **kw)

    monkeypatch.setattr(results.np, "savetxt", savetxt)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "-o", str(out), "-q"]) == 3
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is False and s["reason"] == "write-failed"
    assert "No space left on device" in s["error"]
    assert s["write_errors"]["timeseries.csv"] == ("writing timeseries.csv.partial failed (No "
                                                   "space left on device) after 2 complete rows; "
                                                   "kept as timeseries.csv.partial")
    header, data = load_csv(out / "timeseries.csv.partial")  # complete rows only
    assert len(data) == 2 and data.shape[1] == len(header)
    assert "timeseries.h5" in s["files"]


def test_a_failed_hdf5_write_leaves_no_half_file(scenario, tmp_path, monkeypatch):
    def broken(path, *a, **kw):
        path.write_bytes(b"\x89HDF half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(results, "_write_hdf5", broken)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "-o", str(out), "-q"]) == 3  # run complete, results not
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is False and s["write_errors"] == {"timeseries.h5": "No space left on device"}
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeseries.csv"]


def test_signals_are_noted_not_raised():
    """A handler that raised could interrupt an FMU callback or a file write half-way."""
    stop = StopRequest()
    with catching(stop):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # delivered here: noted, no KeyboardInterrupt
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
    assert stop.signal == signal.SIGINT  # the first one decides
    with pytest.raises(results.CosimError, match="stopped by SIGINT at t = 0.500000 s"):
        stop.observe(5, 0.5)
