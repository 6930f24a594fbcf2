"""Checkpoint and resume: a run stopped by SIGTERM and resumed ends bit-identical to an
uninterrupted run; a resume with another scenario, FMU build or no checkpoint is refused.
(tests/test_checkpoint_safety.py: payloads that must not run, tampered fields, a full disk.)"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from cosim.checkpoint import FILE, content_hash
from cosim.cli import main

SCENARIO = """
[simulation]
distance = 8.0
[train]
x_start = 40.0
speed = 60.0
[track]
length = 70.0
monitors = [42.0]
[[irregularity.random]]
spectrum = "german-low"
wavelength = [1.0, 30.0]
seed = 3
[output]
plots = false
checkpoint_every = 0.01
"""


def _summary(folder):
    s = json.loads((folder / "summary.json").read_text())
    return {k: v for k, v in s.items() if k not in ("wall_time_s", "real_time_factor")}


@pytest.mark.slow
def test_resume_after_sigterm_is_bit_identical(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    a, b = tmp_path / "A", tmp_path / "B"
    assert main(["run", str(path), "-o", str(a), "-q"]) == 0
    assert not (a / FILE).exists()  # a finished run leaves no checkpoint
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(path), "-o", str(b),
                             "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (b / FILE).exists():  # the first periodic checkpoint: mid-run
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    assert "stopped by SIGTERM" in err and "--resume" in err
    stopped = json.loads((b / "summary.json").read_text())
    total = json.loads((a / "summary.json").read_text())["steps"]
    assert stopped["completed"] is False and 0 < stopped["steps"] < total  # really mid-run
    assert main(["run", str(path), "-o", str(b), "-q", "--resume"]) == 0
    # bit-identical: the CSV byte for byte, every HDF5 channel, every summary index
    assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes()
    with h5py.File(a / "timeseries.h5") as fa, h5py.File(b / "timeseries.h5") as fb:
        for name in fa["channels"]:
            np.testing.assert_array_equal(fa["channels"][name][:], fb["channels"][name][:])
    assert _summary(a) == _summary(b)
    assert not (b / FILE).exists()


@pytest.mark.slow
def test_resume_is_refused_with_the_reason(tmp_path, capsys):
    path = tmp_path / "s.toml"
    # a 2 mm dip 5 m ahead drives the force past a 110 kN limit after a few checkpoints: the
    # run stops with an error and keeps its last checkpoint
    path.write_text(SCENARIO.replace("[simulation]", "[simulation]\nmax_force = 1.1e5")
                    + "[[irregularity.welded_joint]]\nposition = 45.0\ndepth = 2e-3\nlength = 1.0\n")
    out = tmp_path / "out"
    assert main(["run", str(path), "-o", str(out), "-q"]) == 3
    ckpt = out / FILE
    assert ckpt.is_file() and meta(ckpt)["step"] >= 300
    capsys.readouterr()

    def refused(*extra, folder=out):
        assert main(["run", str(path), "-o", str(folder), "-q", "--resume", *extra]) == 2
        return capsys.readouterr().err

    assert "no checkpoint in" in refused(folder=tmp_path / "empty")
    err = refused("--set", "train.speed=61.0")
    assert "another scenario" in err and "train.speed = 60.0 in the checkpoint, 61.0 now" in err
    # output settings may change: this resume runs (and meets the dip again)
    assert main(["run", str(path), "-o", str(out), "-q", "--resume", "--set",
                 "output.hdf5=false"]) == 3
    assert "resuming from step" in capsys.readouterr().err
    def other_build(m):
        m["identity"]["fmus"]["track"] = "0" * 64  # as if written by another track build

    rewrite(ckpt, meta_edit=other_build)
    assert "another build of the track FMU" in refused()
    ckpt.write_bytes(b"not a checkpoint")
    assert "not a readable checkpoint" in refused()


def meta(path) -> dict:
    """The JSON document of a checkpoint."""
    with np.load(path, allow_pickle=False) as f:
        return json.loads(f["meta"].tobytes().decode())


def rewrite(path, meta_edit=None, arrays_edit=None, rehash=True) -> None:
    """Change a checkpoint as a hostile editor would; `rehash`: with a matching content hash."""
    with np.load(path, allow_pickle=False) as f:
        members = {k: f[k] for k in f.files}
    m = json.loads(members["meta"].tobytes().decode())
    if meta_edit:
        meta_edit(m)
    members["meta"] = np.frombuffer(json.dumps(m).encode(), dtype=np.uint8)
    if arrays_edit:
        arrays_edit(members)
    if rehash:
        members["sha256"] = np.frombuffer(content_hash(members).encode(), dtype=np.uint8)
    with open(path, "wb") as f:
        np.savez(f, **members)


def test_no_checkpoint_is_written_without_an_output_folder(tmp_path):
    import cosim

    r = cosim.run(SCENARIO_DICT, progress=False)
    assert r.completed and not any(tmp_path.iterdir())


SCENARIO_DICT = {"simulation": {"distance": 0.3}, "train": {"x_start": 40.0, "speed": 60.0},
                 "track": {"length": 70.0}, "output": {"checkpoint_every": 1e-3}}


@pytest.fixture(autouse=True)
def _cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
