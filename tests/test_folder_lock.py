"""One run per output folder (issue 23): a second run into a folder in use is refused and the
first's results stay intact; a stale lock is reclaimed with a note; the lock goes at the end."""
from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from cosim import folder_lock
from cosim.cli import main
from cosim.errors import CosimError
from cosim.folder_lock import FILE, FolderBusy, acquire, locked, release
from test_results_survive import SHORT  # 0.01 s, no plots
# long enough (3 s simulated, some 10 s of wall time) to be running while a second run plans
LONG = SHORT.replace("end_time = 0.01", "end_time = 3.0").replace("x_start = 97.0",
                                                                   "x_start = 40.0\nspeed = 20.0")


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid  # reaped: no process of that pid (reuse within the test is unlikely)


def _plant(folder, **owner):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / FILE).write_text(json.dumps({"host": socket.gethostname(), "started": "then",
                                           "what": "cosim run old.toml", **owner}))


@pytest.mark.slow
def test_a_second_run_into_a_folder_in_use_is_refused_and_the_first_is_intact(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text(LONG)
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(path), "-o", str(out),
                              "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = out / "timeseries.csv.partial"
    deadline = time.monotonic() + 120
    while not (partial.is_file() and partial.stat().st_size > 1000):  # the first run is stepping
        assert first.poll() is None and time.monotonic() < deadline, first.communicate()
        time.sleep(0.1)
    short = tmp_path / "short.toml"
    short.write_text(SHORT)
    assert main(["run", str(short), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"pid {first.pid}" in err and socket.gethostname() in err and str(out) in err
    assert "one run per folder" in err and "Traceback" not in err
    assert partial.is_file()  # the refused run cleared nothing of the running one
    stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True and summary["scenario"] == str(path)
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2)
    # every row whole (one column count) and the run's own length: steps + 1 rows
    assert data.shape[0] == summary["steps"] + 1 and np.isfinite(data).all()
    assert not (out / FILE).exists()  # released at the end


def test_a_stale_lock_is_reclaimed_with_a_note(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    out = tmp_path / "out"
    _plant(out, pid=_dead_pid(), pid_start=None)
    assert main(["run", str(path), "-o", str(out), "-q"]) == 0
    err = capsys.readouterr().err
    assert "reclaimed the stale lock" in err and "is gone" in err
    assert json.loads((out / "summary.json").read_text())["completed"] is True
    assert not (out / FILE).exists()


def test_a_reused_pid_is_not_the_owner(tmp_path):
    # the pid is alive but started at another time: another process, the lock is stale
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        _plant(tmp_path, pid=sleeper.pid, pid_start="1")
        notes = []
        token = acquire(tmp_path, note=notes.append)
        assert len(notes) == 1 and f"pid {sleeper.pid}" in notes[0]
        release(tmp_path, token)
        # the same pid with its own start time: the owner lives, refused
        _plant(tmp_path, pid=sleeper.pid, pid_start=folder_lock._pid_start(sleeper.pid))
        with pytest.raises(FolderBusy, match=f"pid {sleeper.pid} on host"):
            acquire(tmp_path)
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_lock_of_another_host_is_never_reclaimed(tmp_path):
    _plant(tmp_path, pid=_dead_pid(), host="elsewhere.example")
    with pytest.raises(FolderBusy) as e:
        acquire(tmp_path)
    assert "'elsewhere.example'" in str(e.value) and f"remove {tmp_path / FILE}" in str(e.value)
    assert e.value.owner["host"] == "elsewhere.example"


def test_nested_locks_of_one_process_and_release_on_error(tmp_path):
    outer = acquire(tmp_path)
    inner = acquire(tmp_path)  # the same process again (a run inside its own study): no deadlock
    release(tmp_path, inner)
    assert (tmp_path / FILE).exists()  # the outer holder still has it
    release(tmp_path, outer)
    assert not (tmp_path / FILE).exists()
    with locked(tmp_path):  # another thread of this process: refused like another process
        refused = []

        def other():
            try:
                acquire(tmp_path)
            except FolderBusy as e:
                refused.append(str(e))
        t = threading.Thread(target=other)
        t.start()
        t.join(10)
        assert refused and "another thread of this process" in refused[0]
    with pytest.raises(RuntimeError), locked(tmp_path):
        raise RuntimeError("boom")
    assert not (tmp_path / FILE).exists()
    with locked(tmp_path):  # a subfolder is not blocked by its parent's lock
        with locked(tmp_path / "cases" / "c000"):
            assert (tmp_path / "cases" / "c000" / FILE).exists()


def test_sigterm_releases_the_lock(tmp_path):
    code = (f"import time\nfrom cosim.folder_lock import locked\nwith locked({str(tmp_path)!r}):\n"
            "    print('held', flush=True)\n    time.sleep(60)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    assert (tmp_path / FILE).exists()
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=20) == 128 + signal.SIGTERM
    assert not (tmp_path / FILE).exists()


def test_a_read_only_folder_is_a_clear_error(tmp_path, monkeypatch):
    # tests run as root, which chmod does not stop: the file system's refusal is simulated
    def refuse(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(folder_lock.os, "open", refuse)
    with pytest.raises(CosimError, match=f"results directory {tmp_path}: not writable.*"
                                         "Read-only file system.*nothing was run"):
        acquire(tmp_path)


def test_a_file_given_as_the_folder_is_a_clear_error(tmp_path):
    """`-o afile` said 'not writable ... (File exists)' (mkdir's error) of a file in the way."""
    target = tmp_path / "afile"
    target.write_text("mine\n")
    with pytest.raises(CosimError, match=f"results directory {target}: is a file, not a folder; "
                                         "nothing was run"):
        acquire(target)
    assert target.read_text() == "mine\n"


@pytest.mark.parametrize("kind", ["a FIFO (named pipe)", "a directory", "a symbolic link"])
def test_a_lock_that_is_no_regular_file_is_refused_without_blocking(tmp_path, kind):
    """A FIFO planted as .cosim.lock hung the run reading it (for ever); a folder was 'being
    written, try again'. Neither is reclaimed: this tool writes a regular file only."""
    lock = tmp_path / FILE
    if kind.startswith("a FIFO"):
        os.mkfifo(lock)
    elif kind == "a directory":
        lock.mkdir()
    else:
        (tmp_path / "elsewhere").write_text("{}\n")
        lock.symlink_to(tmp_path / "elsewhere")
    result = {}

    def take():
        try:
            acquire(tmp_path)
        except CosimError as e:
            result["error"] = str(e)

    t = threading.Thread(target=take, daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive(), "acquire blocked on the lock file"
    assert result["error"] == (f"results directory {tmp_path}: its lock {lock} is not a regular "
                               f"file ({kind}): not a lock this tool wrote; remove it if no run "
                               "is using the folder")
    assert os.path.lexists(lock)  # left for the user to look at
