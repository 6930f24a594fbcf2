"""`cosim sweep` on Dask: a sweep equals its cases run one by one, failures stay local, reruns
skip only what is done of this very scenario, bad cases are all reported before anything runs,
absurd sizes, bad addresses and bad folders are refused cleanly and fast."""
from __future__ import annotations

import errno
import json
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

import cosim
from cosim.cli import main
from cosim.errors import CosimError, ScenarioError
from cosim.results import _json_default
from cosim import folder_lock
from cosim.sweep import (case_tables, check_cases, comparable, connect, load_sweep, run_sweep,
                         stale_reason)

BASE = """
[simulation]
distance = 0.4
[train]
x_start = 40.0
[track]
length = 70.0
[[irregularity.random]]
spectrum = "german-low"
wavelength = [1.0, 30.0]
seed = 1
[output]
plots = false
"""


@pytest.fixture
def study(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)

    def write(text: str):
        p = tmp_path / "sweep.toml"
        p.write_text('scenario = "base.toml"\n' + text)
        return p
    return write


def _json(summary):
    return json.loads(json.dumps(summary, default=_json_default))


@pytest.mark.slow
def test_sweep_on_two_workers_equals_the_runs_one_by_one(study, tmp_path):
    path = study('samples = 3\nseed = 5\n[vary]\n"train.speed" = [60.0, 80.0]\n')
    rows = run_sweep(load_sweep(path), tmp_path / "out", workers=2, progress=False)
    assert [r["status"] for r in rows] == ["done"] * 6
    assert [(r["train.speed"], r["seed"]) for r in rows] == \
        [(60.0, 5), (60.0, 6), (60.0, 7), (80.0, 5), (80.0, 6), (80.0, 7)]
    sweep = load_sweep(path)
    forces = set()
    for case in sweep.cases:
        # the same case run here, in this process, by the public API with the seed set by hand
        tables = json.loads(json.dumps(case_tables(sweep, case)))
        assert tables["irregularity"]["random"][0]["seed"] == case.seed
        one = cosim.run(tables, progress=False, base_dir=sweep.base_dir,
                        source=sweep.scenario_source)
        stored = json.loads((tmp_path / "out" / "cases" / case.id / "summary.json").read_text())
        # bit-identical: every index and count equal, only the wall times differ
        assert comparable(stored) == comparable(_json(one.summary)), case.id
        forces.add(stored["max_force_N"])
    assert len(forces) == 6  # the seeds really changed the profile
    table = (tmp_path / "out" / "sweep.csv").read_text().splitlines()
    assert table[0].startswith("case,train.speed,seed,status,error,") and len(table) == 7
    plots = {p.name for p in (tmp_path / "out" / "plots").iterdir()}
    assert {"max_force_N_vs_train.speed.png", "max_force_N_distribution.png"} <= plots


@pytest.mark.slow
def test_a_failing_case_leaves_the_others_and_a_rerun_skips_them(study, tmp_path):
    # zip: case c001 runs with a force limit below the static load, so it diverges at t = 0
    path = study('mode = "zip"\ntimeseries = true\n[vary]\n"train.speed" = [60.0, 60.0, 70.0]\n'
                 '"simulation.max_force" = [2e6, 5e4, 2e6]\n')
    out = tmp_path / "out"
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)
    assert [r["status"] for r in rows] == ["done", "failed", "done"]
    assert "wheel-rail force" in rows[1]["error"] and rows[0]["max_force_N"] > 0
    # timeseries = true: the done cases also have their time series and plots
    assert (out / "cases" / "c000" / "timeseries.csv").is_file()
    assert (out / "cases" / "c002" / "plots" / "wheel_forces.png").is_file()
    done = out / "cases" / "c000" / "summary.json"
    stamp = done.stat().st_mtime_ns
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)
    assert [r["status"] for r in rows] == ["done", "failed", "done"]
    assert done.stat().st_mtime_ns == stamp  # skipped: not run again
    assert json.loads((out / "cases" / "c001" / "case.json").read_text())["status"] == "failed"


def test_every_bad_case_is_reported_before_anything_runs(study, tmp_path, capsys):
    path = study('[vary]\n"train.speed" = [60.0, -1.0]\n"simulation.dtt" = [1e-4]\n')
    with pytest.raises(ScenarioError) as e:
        run_sweep(load_sweep(path), tmp_path / "out", workers=1, progress=False)
    text = str(e.value)
    assert "case c000 (train.speed = 60.0, simulation.dtt = 0.0001): simulation.dtt: unknown key" in text
    assert "case c001" in text and "train.speed = -1.0: must be >= 0" in text
    assert not (tmp_path / "out").exists()  # nothing ran, nothing was written
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 2  # no traceback
    assert "problem(s)" in capsys.readouterr().err


def test_bad_sweep_files_are_refused_with_every_problem(study, tmp_path):
    with pytest.raises(ScenarioError) as e:
        load_sweep(study('mode = "zip"\nsamples = 0\nfoo = 1\n[vary]\n"a.b" = [1, 2]\n"c.d" = [1]\n'))
    text = str(e.value)
    assert "foo: unknown key" in text and "samples = 0: must be an integer >= 1" in text
    assert "mode = zip needs lists of one length" in text
    (tmp_path / "smooth.toml").write_text("[simulation]\ndistance = 1.0\n")
    p = tmp_path / "mc.toml"
    p.write_text('scenario = "smooth.toml"\nsamples = 3\n')
    with pytest.raises(ScenarioError, match="no \\[\\[irregularity.random\\]\\] table"):
        load_sweep(p)


def test_an_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(CosimError, match="no Dask scheduler at tcp://127.0.0.1:9 "
                                         "\\(cannot connect: Connection refused\\)"):
        connect(scheduler="tcp://127.0.0.1:9", timeout="1s")


# --- reruns: a case is reused only if its scenario hash matches ----------------------------
def _log():
    lines = []
    return lines, lines.append


@pytest.mark.slow
def test_a_rerun_reuses_only_cases_of_the_same_scenario(study, tmp_path):
    out = tmp_path / "out"
    path = study('samples = 2\n[set]\n"train.speed" = 60.0\n')
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)
    assert [r["run"] for r in rows] == ["ran: not run yet"] * 2
    stamps = [(out / "cases" / c / "summary.json").stat().st_mtime_ns for c in ("c000", "c001")]
    lines, log = _log()
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False, log=log)
    # the same scenario (seeds included): both reused, nothing ran
    assert [r["run"] for r in rows] == ["reused", "reused"]
    assert [(out / "cases" / c / "summary.json").stat().st_mtime_ns
            for c in ("c000", "c001")] == stamps
    assert "2 case(s) reused" in "\n".join(lines)
    # [set] changed: every case runs again, with the reason in the log, the table and case.json
    path = study('samples = 2\n[set]\n"train.speed" = 61.0\n')
    lines, log = _log()
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False, log=log)
    why = "the scenario changed since it ran"
    assert all(r["run"].startswith(f"ran: {why}") and r["status"] == "done" for r in rows)
    assert sum(f"c00{i} runs again: {why}" in line for line in lines for i in (0, 1)) == 2
    assert why in json.loads((out / "cases" / "c000" / "case.json").read_text())["ran_because"]
    speed = json.loads((out / "cases" / "c000" / "summary.json").read_text())
    assert speed["resolved_scenario"]["train"]["speed"] == 61.0
    # the base scenario changed (not the sweep file): run again too
    (tmp_path / "base.toml").write_text(BASE.replace("x_start = 40.0", "x_start = 40.5"))
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)
    assert all(r["run"].startswith(f"ran: {why}") for r in rows)


@pytest.mark.slow
def test_a_planted_case_json_is_not_trusted(study, tmp_path):
    out = tmp_path / "out"
    path = study("")  # one case: the base scenario
    case = out / "cases" / "c000"
    case.mkdir(parents=True)
    (case / "case.json").write_text(json.dumps({"id": "c000", "values": {}, "seed": None,
                                                "status": "done", "error": None}))
    (case / "summary.json").write_text(json.dumps({"max_force_N": 1.0}))
    lines, log = _log()
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False, log=log)
    assert rows[0]["run"] == "ran: its case.json has no scenario hash (not written by this cosim sweep)"
    assert rows[0]["max_force_N"] > 1e4  # the planted 1 N was replaced by a real run
    assert any("c000 runs again: its case.json has no scenario hash" in line for line in lines)
    # the right hash copied beside a summary of another scenario: refused as well
    record = json.loads((case / "case.json").read_text())
    summary = json.loads((case / "summary.json").read_text())
    summary["resolved_scenario"]["train"]["speed"] += 1.0
    (case / "summary.json").write_text(json.dumps(summary))
    assert record["scenario_hash"] and record["status"] == "done"
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)
    assert rows[0]["run"] == "ran: its summary.json is of another scenario than its case.json says"
    # done and matching now; asked for its time series, which it did not record: not done
    sweep = load_sweep(path)
    check_cases(sweep)
    assert stale_reason(case, sweep.cases[0], sweep.hashes["c000"]) is None
    assert stale_reason(case, sweep.cases[0], sweep.hashes["c000"], timeseries=True) == \
        "it ran without its time series (timeseries = true now)"


def test_a_fifo_planted_in_a_case_folder_does_not_hang_the_rerun(tmp_path):
    """A FIFO as case.json (or summary.json) blocked the rerun's read for ever: now the case is
    not done, and runs again."""
    case = tmp_path / "c000"
    case.mkdir()
    os.mkfifo(case / "case.json")
    result = {}
    t = threading.Thread(target=lambda: result.update(
        why=stale_reason(case, None, "h" * 64)), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive() and result["why"] == "its case.json is unreadable"
    (case / "case.json").unlink()
    (case / "case.json").write_text(json.dumps({"status": "done", "scenario_hash": "h" * 64}))
    os.mkfifo(case / "summary.json")
    t = threading.Thread(target=lambda: result.update(
        why=stale_reason(case, None, "h" * 64)), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive()
    assert result["why"] == "its summary.json is unreadable or lacks the resolved scenario"


def test_the_cases_share_one_evaluation_window_by_default(study, tmp_path):
    # speeds 60 and 80 m/s from x_start = 40 m, 8.5 m each: the static start's transient lasts
    # 0.1 s (cosim.indices.START_SETTLING_TIME), 8 m at 80 m/s, so every case is evaluated from
    # 40 + 8 = 48 m to 40 + 8.5 = 48.5 m (exact arithmetic of the inputs: tolerance 1e-9 m)
    path = study('[vary]\n"train.speed" = [60.0, 80.0]\n[set]\n"simulation.distance" = 8.5\n')
    sweep = load_sweep(path)
    check_cases(sweep)
    assert sweep.evaluate == pytest.approx([48.0, 48.5], abs=1e-9)
    assert "every case is evaluated over the same 0.50 m" in sweep.notes[0]
    assert "warning: only 0.50 m evaluated" in sweep.notes[1]
    assert case_tables(sweep, sweep.cases[1])["output"]["evaluate"] == sweep.evaluate
    # too short to share a window: each case keeps its own default, and the log says so
    short = load_sweep(study('[vary]\n"train.speed" = [60.0, 80.0]\n'))
    check_cases(short)
    assert short.evaluate is None and "share no stretch of track" in short.notes[0]
    # output.evaluate given: taken as is
    given = load_sweep(study('[vary]\n"train.speed" = [60.0, 80.0]\n[set]\n'
                             '"simulation.distance" = 8.5\n"output.evaluate" = [41.0, 48.0]\n'))
    check_cases(given)
    assert given.evaluate is None and given.notes == []


@pytest.mark.slow
def test_the_shared_window_is_what_the_runs_evaluate(study, tmp_path):
    path = study('mode = "zip"\n[vary]\n"train.speed" = [60.0, 80.0]\n'
                 '[set]\n"simulation.distance" = 8.5\n')
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1, progress=False)
    for c in ("c000", "c001"):
        e = json.loads((out / "cases" / c / "summary.json").read_text())["evaluation"]
        assert (e["x0_m"], e["x1_m"], e["from"]) == (48.0, 48.5, "output.evaluate")
    rows = run_sweep(load_sweep(path), out, workers=1, progress=False)  # the window is hashed
    assert [r["run"] for r in rows] == ["reused", "reused"]


# --- sizes, files, folders, addresses: clean errors, fast ----------------------------------
@pytest.mark.parametrize("text, count", [
    ('[vary]\n"train.speed" = [%s]\n"train.x_start" = [%s]\n'
     % (", ".join(["60.0"] * 1000), ", ".join(["40.0"] * 1000)), "1000000 cases (grid of 1000 x 1000"),
    ("samples = 1000000\n", "1000000 cases (grid of 1 values x 1000000 sample(s))"),
])
def test_a_million_cases_are_refused_before_any_is_built(study, text, count):
    path = study(text)
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as e:
        load_sweep(path)
    # counted from the list lengths: nothing expanded (a bound of 2 s on a loaded machine;
    # expanding and planning 10^6 cases takes hours)
    assert time.perf_counter() - t0 < 2.0
    assert count in str(e.value) and "at most limits.sweep_cases = 10000" in str(e.value)


def test_the_case_bound_is_a_limits_key(study):
    assert len(load_sweep(study('samples = 3\n[set]\n"limits.sweep_cases" = 3\n')).cases) == 3
    with pytest.raises(ScenarioError, match="3 cases .* at most limits.sweep_cases = 2"):
        load_sweep(study('samples = 3\n[set]\n"limits.sweep_cases" = 2\n'))
    with pytest.raises(ScenarioError, match="limits.sweep_cases = 0: must be an integer >= 1"):
        load_sweep(study('[set]\n"limits.sweep_cases" = 0\n'))


def test_a_binary_sweep_file_is_a_clear_error(tmp_path, capsys):
    p = tmp_path / "sweep.toml"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff")
    with pytest.raises(ScenarioError, match="not a UTF-8 text file \\(byte 0x89 at offset 0\\)"):
        load_sweep(p)
    assert main(["sweep", str(p), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "not a UTF-8 text file" in err and "Traceback" not in err


def test_a_read_only_study_folder_is_a_clear_error(study, tmp_path, monkeypatch, capsys):
    # tests run as root, which chmod does not stop: the file system's refusal is simulated for
    # the study folder's lock only (the scenario files are still read, through the same os.open)
    real_open = os.open

    def refuse(path, *a, **k):
        if os.path.basename(path) == folder_lock.FILE:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real_open(path, *a, **k)

    monkeypatch.setattr(folder_lock.os, "open", refuse)
    out = tmp_path / "ro"
    assert main(["sweep", str(study("")), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"study folder {out.resolve()}: not writable" in err and "Read-only file system" in err
    assert "Traceback" not in err


def test_a_folder_in_use_refuses_a_second_sweep(study, tmp_path, capsys):
    out = tmp_path / "out"
    code = (f"import time\nfrom cosim.folder_lock import locked\nwith locked({str(out)!r}):\n"
            "    print('held', flush=True)\n    time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["sweep", str(study("")), "-o", str(out), "-q"]) == 2
        err = capsys.readouterr().err
        assert f"study folder {out.resolve()} is in use by pid {holder.pid}" in err
        assert not (out / "cases").exists()  # nothing was written
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_no_workers_is_a_clear_error(study, tmp_path, capsys, workers):
    assert main(["sweep", str(study("")), "-o", str(tmp_path / "out"), "--workers", workers]) == 2
    err = capsys.readouterr().err
    assert f"--workers {workers}: the number of worker processes must be an integer >= 1" in err
    assert not (tmp_path / "out").exists()


def test_more_workers_than_four_per_core_is_a_clear_error(study, tmp_path, capsys, monkeypatch):
    # 100000 made LocalCluster start processes until it hung, then a traceback at exit
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert main(["sweep", str(study("")), "-o", str(tmp_path / "out"), "--workers", "9"]) == 2
    err = capsys.readouterr().err
    assert "--workers 9: at most 8 worker processes (4 x the 2 cores" in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:8786", "tls://127.0.0.1:8786",
                                     "ws://127.0.0.1:8786"])
def test_other_protocols_are_a_clear_error(address):
    with pytest.raises(CosimError, match="protocol is not supported, only tcp://HOST:PORT"):
        connect(scheduler=address, timeout="1s")


def _listener(reply: bytes | None):
    """A TCP listener on loopback that accepts and sends `reply` (None: nothing) and then keeps
    the connection open; returns (address, stop)."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(5)
    held = []

    def serve():
        try:
            conn, _ = server.accept()
        except OSError:
            return
        held.append(conn)
        if reply is not None:
            conn.sendall(reply)

    t = threading.Thread(target=serve, daemon=True)
    t.start()

    def stop():
        for c in held:
            c.close()
        server.close()
        t.join(5)
    return f"tcp://127.0.0.1:{server.getsockname()[1]}", stop


@pytest.mark.parametrize("reply, why", [
    (None, "a listener accepted but sent no Dask handshake within 1 s"),
    (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", "the listener answered b'HTTP/1.1 400"),
])
@pytest.mark.slow
def test_a_listener_that_is_not_dask_is_a_clear_error_within_the_timeout(reply, why):
    address, stop = _listener(reply)
    try:
        t0 = time.perf_counter()
        with pytest.raises(CosimError) as e:
            connect(scheduler=address, timeout="1s")
        # the probe's own timeout (1 s) plus slack for a loaded machine
        assert time.perf_counter() - t0 < 3.0
    finally:
        stop()
    assert f"no Dask scheduler at {address} ({why}" in str(e.value)


@pytest.mark.slow
def test_a_listener_that_trickles_bytes_is_given_up_after_the_timeout():
    """Each byte within the per-recv timeout, never a whole frame: the probe read on for
    60000 x 0.2 s; the timeout now covers the whole handshake."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(5)
    done = threading.Event()

    def serve():
        try:
            conn, _ = server.accept()
        except OSError:
            return
        with conn:
            try:
                conn.sendall((60000).to_bytes(8, "little"))
                while not done.wait(0.2):
                    conn.sendall(b"x")
            except OSError:
                pass

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    try:
        t0 = time.perf_counter()
        with pytest.raises(CosimError) as e:
            connect(scheduler=address, timeout="1s")
        assert time.perf_counter() - t0 < 3.0  # the 1 s timeout plus slack for a loaded machine
    finally:
        done.set()
        server.close()
        t.join(5)
    assert f"no Dask scheduler at {address} (a listener sent" in str(e.value)
    assert "but no complete Dask handshake within 1 s" in str(e.value)


def test_the_example_sweep_is_evaluated_over_18_m():
    # examples/sweep.toml: x_start = 95 m, 0.4 s at 69.4-97.2 m/s; the shared window starts after
    # the fastest case's 0.1 s transient and ends where the slowest case ends (closed form;
    # 1e-5 m: the window is stored rounded to 1e-6 m)
    from pathlib import Path

    sweep = load_sweep(Path(__file__).parents[1] / "examples" / "sweep.toml")
    check_cases(sweep)
    x0, x1 = 95.0 + 0.1 * 97.2222222, 95.0 + 0.4 * 69.4444444
    assert sweep.evaluate == pytest.approx([x0, x1], abs=1e-5) and x1 - x0 > 18.0


def test_a_real_scheduler_passes_the_probe():
    from dask.distributed import LocalCluster

    from cosim.sweep import probe_scheduler

    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None,
                      silence_logs=40) as cluster:
        probe_scheduler(cluster.scheduler_address, 5.0)  # its handshake is recognized
        client, none = connect(scheduler=cluster.scheduler_address, timeout="5s")
        try:
            assert none is None and client.scheduler_info()["address"] == cluster.scheduler_address
        finally:
            client.close()


def test_a_listener_that_closes_at_once_is_a_clear_error():
    server = socket.create_server(("127.0.0.1", 0))
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    t = threading.Thread(target=lambda: server.accept()[0].close(), daemon=True)
    t.start()
    try:
        with pytest.raises(CosimError, match="closed the connection without a Dask handshake"):
            connect(scheduler=address, timeout="2s")
    finally:
        t.join(5)
        server.close()


def test_a_study_folder_that_fails_to_write_after_the_lock_is_a_clear_error(study, tmp_path,
                                                                             monkeypatch):
    # the disk turns read-only after the lock was taken: the write's refusal is simulated
    from pathlib import Path

    real = Path.mkdir

    def mkdir(self, *a, **k):
        if self.name == "cases":
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    out = tmp_path / "out"
    with pytest.raises(CosimError) as e:
        run_sweep(load_sweep(study("")), out, workers=1, progress=False)
    assert str(e.value) == (f"study folder {out}: cannot write {out / 'cases'} "
                            "(Read-only file system)")
    assert not (out / folder_lock.FILE).exists()  # the lock was released


def test_a_zip_sweep_with_a_value_that_is_no_list_is_a_clean_error(study):
    """Found by the sweep-file fuzz: the zip-length message took len() of the non-list value."""
    with pytest.raises(ScenarioError) as e:
        load_sweep(study('mode = "zip"\n[vary]\n"train.speed" = 80.0\n"simulation.dt" = [1e-4]\n'
                         '"simulation.distance" = [2.0, 3.0]\n'))
    assert e.value.problems == [
        "vary.train.speed = 80.0: must be a non-empty list of values",
        "vary: mode = zip needs lists of one length, got simulation.dt (1), simulation.distance (2)"]
