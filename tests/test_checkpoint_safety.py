"""Checkpoints and FMU states never run code and refuse what this tool did not write.

A payload is a pickle whose unpickling would create a marker file: it must never appear,
wherever the payload is placed (an old checkpoint.pkl, the whole checkpoint.npz, a member of a
valid checkpoint, an FMU state given to fmi2DeSerializeFMUstate, a 3D scenario), and each
placement gets a clean error (exit 2, no traceback). Tampered fields are refused naming the
field; a full disk while a checkpoint is written keeps the previous one; a resumed run of every
coupling scheme ends bit-identical to the uninterrupted run.
"""
from __future__ import annotations

import errno
import json
import os
import pickle
import re
import shutil

import numpy as np
import pytest
from test_checkpoint import meta, rewrite

from cosim import checkpoint
from cosim.checkpoint import FILE, OLD_FILE
from cosim.cli import main

SCENARIO = """
[simulation]
distance = 1.5
scheme = "{scheme}"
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
hdf5 = false
checkpoint_every = 0.005
"""


class Payload:
    """Unpickling this creates `marker` (what a planted payload would do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def payload(marker) -> bytes:
    return pickle.dumps(Payload(marker))


def _kept_checkpoint(tmp, scheme="exact", monkeypatch=None):
    """A finished run that keeps its last periodic checkpoint (as a stopped run would)."""
    path = tmp / f"{scheme}.toml"
    path.write_text(SCENARIO.format(scheme=scheme))
    out = tmp / f"out-{scheme}"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(checkpoint.Checkpointer, "finish", lambda self: None)
        assert main(["run", str(path), "-o", str(out), "-q"]) == 0
    assert (out / FILE).is_file()
    return path, out


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    """(scenario, folder) of a run with its checkpoint (module-wide: copy before changing it)."""
    return _kept_checkpoint(tmp_path_factory.mktemp("kept"))


@pytest.fixture
def case(kept, tmp_path):
    """A fresh copy of the kept run: (scenario, folder, checkpoint file)."""
    scenario, out = kept
    folder = tmp_path / "out"
    shutil.copytree(out, folder)
    return scenario, folder, folder / FILE


def _resume(scenario, folder, capsys) -> str:
    capsys.readouterr()
    code = main(["run", str(scenario), "-o", str(folder), "-q", "--resume"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    return err


# ------------------------------------------------------------------ payloads never run
def test_an_old_pickle_checkpoint_is_refused_unopened(case, tmp_path, capsys):
    scenario, folder, ckpt = case
    marker = tmp_path / "ran"
    ckpt.unlink()
    (folder / OLD_FILE).write_bytes(payload(marker))
    err = _resume(scenario, folder, capsys)
    assert "old, unsafe format" in err and "not opened" in err
    assert not marker.exists()


def test_a_pickle_as_the_whole_checkpoint_does_not_run(case, tmp_path, capsys):
    scenario, folder, ckpt = case
    marker = tmp_path / "ran"
    ckpt.write_bytes(payload(marker))
    err = _resume(scenario, folder, capsys)
    assert "not a readable checkpoint (ValueError: not an .npz archive" in err
    assert "allow_pickle" not in err  # numpy's hint to load it unsafely is not passed on
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["a directory", "a FIFO (named pipe)", "a character device"])
def test_a_checkpoint_that_is_no_regular_file_is_named_not_missing(case, capsys, kind):
    """A folder, FIFO or /dev/zero as checkpoint.npz said 'no checkpoint in DIR'."""
    scenario, folder, ckpt = case
    ckpt.unlink()
    if kind == "a directory":
        ckpt.mkdir()
    elif kind.startswith("a FIFO"):
        os.mkfifo(ckpt)
    else:
        ckpt.symlink_to("/dev/zero")
    assert f"--resume: {ckpt} is not a regular file ({kind}): not a checkpoint" in _resume(
        scenario, folder, capsys)


def test_a_pickled_object_member_in_a_valid_checkpoint_does_not_run(case, tmp_path, capsys):
    scenario, folder, ckpt = case
    marker = tmp_path / "ran"

    def plant(members):  # an object array: np.save pickles it, np.load(allow_pickle=False) refuses
        members["recorder.rows"] = np.array([Payload(marker)], dtype=object)

    rewrite(ckpt, arrays_edit=plant)
    assert not marker.exists()
    assert "not a readable checkpoint" in _resume(scenario, folder, capsys)
    assert not marker.exists()


def test_a_pickle_as_an_fmu_state_in_a_valid_checkpoint_does_not_run(case, tmp_path, capsys):
    scenario, folder, ckpt = case
    marker = tmp_path / "ran"

    def plant(members):
        for k in [k for k in members if k.startswith("fmu.")]:
            members[k] = np.frombuffer(payload(marker), dtype=np.uint8)

    rewrite(ckpt, arrays_edit=plant)  # with a matching content hash: the FMU itself must refuse
    err = _resume(scenario, folder, capsys)
    assert "fmi2DeSerializeFMUstate" in err and "not a serialized state of this FMU" in err, err
    assert not marker.exists()


@pytest.mark.parametrize("role", ["vehicle", "track", "contact", "vehicle3d", "track3d"])
@pytest.mark.slow
def test_every_fmu_refuses_a_pickle_given_to_its_deserialize(role, tmp_path):
    """fmi2DeSerializeFMUstate of any host: bad bytes are a clean FMI error, nothing runs."""
    from cosim.build import build_fmu
    from cosim.errors import FMUError
    from cosim.master import _open
    from cosim.slave import Slave

    marker = tmp_path / "ran"
    with Slave(_open(build_fmu(role)), "x") as s:
        s.setup(0.0)
        s.enter_initialization()
        s.exit_initialization()
        good = s.serialize()
        assert good[:8] == b"TTISTAT\x00"  # the data-only format, not a pickle
        for bad, why in ((payload(marker), "magic"), (good[:-3], "payload"),
                         (good[:20], "header length"), (b"", "shorter than")):
            with pytest.raises(FMUError, match=why):
                s.deserialize(bad)
            # fmi2SetFMUstate itself returns fmi2OK (pythonfmu): the next doStep refuses
            with pytest.raises(FMUError, match="the state was refused"):
                s.do_step(0.0, 1e-4)
        s.deserialize(good)  # and the instance takes a valid state again, and steps
        s.do_step(0.0, 1e-4)
    assert not marker.exists()


def _vehicle_codec():
    import tti_state
    from tti_vehicle_params import VehicleParams
    from tti_vehicle_zhai import CarModel, ZhaiIntegrator

    return tti_state.Codec(VehicleParams, CarModel, ZhaiIntegrator)


def _drop(key):
    def edit(state):
        del state[key]
    return edit


def _put(key, value):
    def edit(state):
        state[key] = value
    return edit


def _reshape(key):
    def edit(state):
        state[key] = state[key][:3].copy()
    return edit


FMU_TAMPERED = [  # (role, edit of the decoded state, what the FMU's error says)
    ("vehicle", _put("speed", "fast"), "state.speed = 'fast': must be a number"),
    ("vehicle", _reshape("_X0"), "state._X0: must be an array of float64 with shape (10,)"),
    ("vehicle", _drop("_t"), "missing ['_t']"),
    ("vehicle", _put("__class__", 1), "unknown ['__class__']"),
    ("track", _reshape("contact_x"), "state.contact_x: must be a float64 array of shape (32,)"),
    ("track", _put("monitor_out", {}), "state.monitor_out: must be a dict with the keys"),
    ("track", _drop("model"), "missing ['model']"),
]


@pytest.mark.parametrize("role, edit, message", FMU_TAMPERED,
                         ids=[f"{r}-{m[:20]}" for r, _, m in FMU_TAMPERED])
def test_an_fmu_refuses_a_well_formed_state_with_a_wrong_field(role, edit, message):
    """Bytes in the right format whose content is wrong are refused field by field (the
    integrator's arrays reach a compiled kernel through raw pointers: sizes matter)."""
    import tti_state

    from cosim.build import build_fmu
    from cosim.errors import FMUError
    from cosim.master import _open
    from cosim.slave import Slave

    codec = _vehicle_codec() if role == "vehicle" else tti_state.Codec()
    with Slave(_open(build_fmu(role)), "x") as s:
        s.setup(0.0)
        s.enter_initialization()
        s.exit_initialization()
        good = s.serialize()
        state = codec.from_bytes(good)
        edit(state)
        with pytest.raises(FMUError, match=re.escape(message)):
            s.deserialize(codec.to_bytes(state))
        s.deserialize(good)


@pytest.mark.slow
def test_a_3d_scenario_never_opens_a_checkpoint(tmp_path, capsys):
    """3D runs write no checkpoint (scenario warning); --resume is refused before any file is
    read, so a planted file of either name is never opened."""
    scenario = tmp_path / "s3d.toml"
    scenario.write_text("[simulation]\nmodel = \"3d\"\ndistance = 0.2\n[train]\nx_start = 40.0\n"
                        "speed = 60.0\n[track]\nlength = 70.0\n[output]\nplots = false\n")
    folder = tmp_path / "out"
    folder.mkdir()
    marker = tmp_path / "ran"
    (folder / OLD_FILE).write_bytes(payload(marker))
    (folder / FILE).write_bytes(payload(marker))
    err = _resume(scenario, folder, capsys)
    assert "checkpoints of 3D runs are not supported" in err
    assert not marker.exists()


# ------------------------------------------------------------------ tampered fields
def _set_meta(key, value):
    def edit(m):
        m[key] = value
    return edit


def _set_array(name, fn):
    def edit(members):
        members[name] = fn(members[name].copy())
    return edit


def _swap_times(t):
    t[[1, 2]] = t[[2, 1]]
    return t


def _nan(a):
    a = a.astype(float)
    a.flat[0] = np.nan
    return a


TAMPERED = [  # (meta edit, arrays edit, the field named in the error, the rule's words)
    (_set_meta("format", 1), None, "meta.format", "reads checkpoint format"),
    (_set_meta("step", 10 ** 9), None, "meta.step", "integer in 1.."),
    (_set_meta("step", "12"), None, "meta.step", "integer in 1.."),
    (_set_meta("step", 0), None, "meta.step", "integer in 1.."),
    (_set_meta("n_steps", 3), None, "meta.n_steps", "this run's"),
    (_set_meta("wall_time_s", -1.0), None, "meta.wall_time_s", "finite time >= 0"),
    (_set_meta("wall_time_s", float("nan")), None, "meta.wall_time_s", "finite time >= 0"),
    (_set_meta("static", "yes"), None, "meta.static", "true or false"),
    (_set_meta("scheme", {"name": "lagged", "predicted": False}), None, "meta.scheme", "scheme"),
    (_set_meta("fmus", "car1"), None, "meta.fmus", "distinct FMU instance names"),
    (_set_meta("fmus", ["car1", "bogus"]), None, "meta.fmus", "this run's FMU instances"),
    (_set_meta("ringing", {"k": 99, "j": 0, "peak": {}}), None, "meta.ringing.k", "integer"),
    (_set_meta("extra", 1), None, "meta", "exactly the fields"),
    (_set_meta("identity", [1]), None, "identity", "malformed"),
    (None, _set_array("recorder.time", _swap_times), "recorder.time", "must increase"),
    (None, _set_array("recorder.time", lambda t: t * 1.5), "recorder.time[1]", "communication time"),
    (None, _set_array("recorder.time", lambda t: t[:-1]), "recorder.time", "times recorded up to"),
    (None, _set_array("recorder.rows", _nan), "recorder.rows", "finite"),
    (None, _set_array("recorder.rows", lambda r: np.hstack([r, r[:, -1:]])), "recorder.rows",
     "channels"),
    (None, _set_array("recorder.rows", lambda r: r.astype(np.float32)), "recorder.rows", "float64"),
    (None, _set_array("scheme.iterations", lambda i: i + 1), "scheme.iterations", "1..1"),
    (None, _set_array("scheme.iterations", lambda i: i[:-1]), "scheme.iterations", "shape"),
    (None, _set_array("now.F", _nan), "now.F", "finite"),
    (None, _set_array("now.x", lambda x: x[:2]), "now.x", "shape"),
    (None, _set_array("now.eta", lambda e: e + 1e-3), None, "irregularity at the wheels differs"),
    (None, _set_array("ringing.losses", lambda a: a - 5), "ringing.losses", "counts >= 0"),
    (None, _set_array("ringing.in_contact", lambda a: a.astype(np.int8)), "ringing.in_contact", "bool"),
    (None, _set_array("fmu.0", lambda b: b[:0]), "fmu.0", "serialized state"),
    (None, _set_array("fmu.0", lambda b: b[:-1]), "fmu.0", "lie beyond the"),
    (None, _set_array("fmu.1", lambda b: b[:40]), "fmu.1", "header length"),
    (None, lambda m: m.pop("scheme.iterations"), "members", "missing ['scheme.iterations']"),
    (None, lambda m: m.update(extra=np.zeros(1)), "members", "unknown ['extra']"),
]


@pytest.mark.parametrize("meta_edit, arrays_edit, field, rule", TAMPERED,
                         ids=[f"{t[2]}-{i}" for i, t in enumerate(TAMPERED)])
@pytest.mark.slow
def test_each_tampered_field_is_refused_naming_it(case, capsys, meta_edit, arrays_edit, field,
                                                  rule):
    scenario, folder, ckpt = case
    rewrite(ckpt, meta_edit=meta_edit, arrays_edit=arrays_edit)  # content hash made to match
    err = _resume(scenario, folder, capsys)
    assert rule in err, err
    if field is not None:
        assert f"{field} = " in err or f"{field}:" in err or "identity" in err, err


def test_a_modified_file_is_refused_by_its_content_hash(case, capsys):
    scenario, folder, ckpt = case
    rewrite(ckpt, arrays_edit=_set_array("now.F", lambda F: F * (1 + 1e-15)), rehash=False)
    err = _resume(scenario, folder, capsys)
    assert "was modified after it was written" in err and "content hash" in err


def test_a_refused_resume_leaves_the_results_and_the_checkpoint(case, capsys):
    scenario, folder, ckpt = case
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    rewrite(ckpt, meta_edit=_set_meta("step", 0))
    changed = ckpt.read_bytes()
    _resume(scenario, folder, capsys)
    assert ckpt.read_bytes() == changed  # refused: nothing rewritten, nothing removed
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.name != FILE} == \
        {k: v for k, v in before.items() if k != FILE}


# ------------------------------------------------------------------ writing
def test_a_full_disk_while_writing_keeps_the_previous_checkpoint(tmp_path, monkeypatch, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(scheme="exact"))
    out = tmp_path / "out"
    real, calls = np.savez, []

    def savez(f, **members):
        calls.append(1)
        if len(calls) == 2:  # the second checkpoint: the disk is full half way
            f.write(b"PK\x03\x04 partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(f, **members)

    monkeypatch.setattr(checkpoint.np, "savez", savez)
    assert main(["run", str(path), "-o", str(out), "-q"]) == 3
    err = capsys.readouterr().err
    assert "No space left on device" in err and "previous checkpoint is kept" in err, err
    assert "Traceback" not in err
    step = meta(out / FILE)["step"]  # the first checkpoint survives whole
    assert step > 0
    assert not list(out.glob(".*.tmp"))  # the partial file is removed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["reason"] == "write-failed"
    assert summary["steps"] == 2 * step  # the results so far are kept
    # and the kept checkpoint resumes (the disk has room again)
    monkeypatch.setattr(checkpoint.np, "savez", real)
    assert main(["run", str(path), "-o", str(out), "-q", "--resume"]) == 0


# ------------------------------------------------------------------ resume is exact
@pytest.mark.parametrize("scheme", ["lagged", "gauss-seidel", "iterative", "exact"])
@pytest.mark.slow
def test_resume_is_bit_identical_for_every_scheme(scheme, tmp_path):
    """The kept checkpoint (the last periodic one, mid-run) resumed into the finished run's
    folder rewrites its results byte for byte: predictor, iteration counts and ringing state
    travel in the checkpoint."""
    scenario, out = _kept_checkpoint(tmp_path, scheme)
    first = (out / "timeseries.csv").read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < meta(out / FILE)["step"] < summary["steps"]
    assert main(["run", str(scenario), "-o", str(out), "-q", "--resume"]) == 0
    assert (out / "timeseries.csv").read_bytes() == first
    again = json.loads((out / "summary.json").read_text())
    drop = ("wall_time_s", "real_time_factor")
    assert {k: v for k, v in again.items() if k not in drop} == \
        {k: v for k, v in summary.items() if k not in drop}
    assert not (out / FILE).exists()


# ------------------------------------------------------------------ the FMU state format itself
def _sample_state():
    return {"u": np.linspace(-1.0, 1.0, 7), "open": np.array([True, False]),
            "idx": np.arange(4, dtype=np.int64), "big": np.arange(6, dtype=">i4").reshape(2, 3),
            "special": (np.nan, -0.0, np.inf, 1e-310, 2 ** 70), "none": None, "s": "ä",
            "scalars": [np.float64(0.1), np.bool_(True), np.int64(-3)], "set": {"a", "b"},
            "keys": {1: "one", (2, "x"): [], "": {}}, "empty": np.zeros((0, 3))}


def test_the_state_format_round_trips_exactly():
    """Every value comes back with its type, dtype, shape and bits (arrays as raw bytes, floats
    through JSON's repr, which is exact for float64, NaN, -0.0 and subnormals)."""
    import tti_state

    codec = tti_state.Codec()
    state = _sample_state()
    back = codec.from_bytes(codec.to_bytes(state))
    assert set(back) == set(state)
    for k in ("u", "open", "idx", "empty"):
        assert back[k].dtype == state[k].dtype and back[k].shape == state[k].shape
        assert back[k].tobytes() == state[k].tobytes()
    assert back["big"].dtype == np.dtype("<i4") and np.array_equal(back["big"], state["big"])
    sp = back["special"]
    assert type(sp) is tuple and np.isnan(sp[0]) and str(sp[1]) == "-0.0" and sp[2] == np.inf
    assert sp[3] == 1e-310 and sp[4] == 2 ** 70 and type(sp[4]) is int
    assert [type(x) for x in back["scalars"]] == [np.float64, np.bool_, np.int64]
    assert back["scalars"][0] == 0.1 and back["set"] == {"a", "b"} and back["s"] == "ä"
    assert back["keys"] == {1: "one", (2, "x"): [], "": {}} and back["none"] is None


def test_the_state_format_refuses_code_and_anything_malformed(tmp_path):
    """Never anything but StateError (pythonfmu must not see another exception): a pickle, an
    object array, an unknown class, 4000 single-byte corruptions, every truncation."""
    import random

    import tti_state

    codec = tti_state.Codec()
    marker = tmp_path / "ran"
    with pytest.raises(tti_state.StateError, match="magic"):
        codec.from_bytes(payload(marker))
    with pytest.raises(tti_state.StateError, match="dtype object"):
        codec.to_bytes({"x": np.array([Payload(marker)], dtype=object)})
    with pytest.raises(tti_state.StateError, match="cannot be serialized"):
        codec.to_bytes({"x": Payload(marker)})
    blob = _vehicle_codec().to_bytes({"p": __import__("tti_vehicle_params").PARAMETER_SETS["CRH3"]})
    with pytest.raises(tti_state.StateError, match="not a class of this FMU"):
        codec.from_bytes(blob)
    good = codec.to_bytes(_sample_state())
    rng = random.Random(23)
    for _ in range(4000):
        bad = bytearray(good)
        bad[rng.randrange(len(bad))] = rng.randrange(256)
        try:
            codec.from_bytes(bytes(bad))
        except tti_state.StateError:
            pass
    for n in range(len(good)):
        with pytest.raises(tti_state.StateError):
            codec.from_bytes(good[:n])
    assert not marker.exists()
