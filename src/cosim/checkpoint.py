"""Checkpoint and resume: a run's whole state in `DIR/checkpoint.npz`, data only, atomic.

A checkpoint holds, after macro step n: the serialized state of every FMU instance
(fmi2SerializeFMUstate: data-only bytes, fmus/common/tti_state.py), the exchange at t_n, the
coupling scheme's state (its predictor's compliance and free-response history, the iteration
counts), the coupling-instability detector's state, the recorded time series so far and the wall
time spent. Signals are the run's (cosim.interrupt): after one, the final checkpoint is written
at the next step, then the run stops. The irregularity is a pure function of the scenario
(seeded synthesis): it is rebuilt by planning, and its values at the wheels at t_n are compared
bit for bit with the checkpoint's. Contact laws and the wheel positions at t = 0 come again from
initialization; the scheme and the detector are built again from the scenario and take the
checkpoint's state.

The file is an uncompressed `.npz` read with `allow_pickle=False`: numeric arrays and one JSON
document (`meta`), never objects, so opening it cannot run code. It carries a SHA-256 of all of
its content (a modified file is refused) and the run's identity (the resolved scenario without
its `output` table, the FMU files' hashes). Every field is checked before anything is restored:
dtype, shape, range, finite, the time column (exactly the run's communication times up to step
n), the step counts (recorder rows, iteration counts, the recorded track steps). Any problem is
a CosimError naming the field and the rule. The old `checkpoint.pkl` (a pickle) is refused
without being opened. See docs/design-notes.md for what a checkpoint can and cannot do.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tokenize
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CosimError, RunStopped

FILE = "checkpoint.npz"
OLD_FILE = "checkpoint.pkl"  # format 1, a pickle: refused unopened
FORMAT = 2
MAX_META = 64 << 20  # bytes of the JSON document
EXCHANGE = ("x", "z_w", "v_w", "z_r", "v_r", "eta", "F")
PEAK = {"max_nyquist_amplitude_N": float, "max_nyquist_relative": float,
        "nyquist_time_s": (float, None), "nyquist_wheel": (str, None),
        "max_contact_losses_per_10ms": int, "chatter_time_s": (float, None),
        "chatter_wheel": (str, None)}


def identity(plan) -> dict:
    """What must match for a resume: the resolved scenario (output settings aside), FMU hashes."""
    from .provenance import fmu_hashes, resolved_scenario

    scenario = {k: v for k, v in resolved_scenario(plan).items() if k != "output"}
    return {"scenario": scenario,
            "fmus": {role: h["sha256"] for role, h in fmu_hashes(plan).items()}}


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)


def content_hash(members: dict) -> str:
    """SHA-256 of every member but `sha256` (name, dtype, shape and bytes of each, in order)."""
    h = hashlib.sha256(b"tti-cosim checkpoint\0")
    for name in sorted(members):
        if name == "sha256":
            continue
        a = members[name]
        h.update(_canonical([name, a.dtype.str, list(a.shape)]).encode() + b"\0")
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@dataclass
class Checkpointer:
    """Observer: writes a checkpoint every `every` steps, and the final one when a stop signal
    was noted (it comes before the run's StopRequest, which then ends the run)."""

    path: Path | None            # None: nowhere to write (a run without an output folder)
    plan: object
    system: object
    scheme: object
    recorder: object
    ringing: object              # the coupling-instability detector (an observer with state)
    stop: object                 # the run's StopRequest (cosim.interrupt)
    every: int | None = None     # steps between checkpoints (None: only on a stop signal)
    wall_before: float = 0.0     # wall time of the sessions before a resume [s]
    started: float = 0.0         # perf_counter at this session's start
    written: list = field(default_factory=list)

    def observe(self, n: int, t: float, ex=None, iterations: int = 1) -> None:
        if n == 0 or ex is None:
            return
        if self.stop.signal is not None:
            where = self.save(n, ex)
            try:
                self.stop.observe(n, t, ex)
            except RunStopped as e:
                note = f"; checkpoint written: continue with --resume ({where})" if where else ""
                raise RunStopped(f"{e}{note}", reason=e.reason) from None
        if self.every and n % self.every == 0 and n < self.plan.n_steps:
            self.save(n, ex)

    def save(self, n: int, now) -> Path | None:
        """Write the checkpoint after step n (temp file + rename); RunStopped if it cannot be
        written (the previous checkpoint stays, the run's results so far are written)."""
        if self.path is None:
            return None
        import time

        members = self._members(n, now, self.wall_before + time.perf_counter() - self.started)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(tmp, "wb") as f:
                np.savez(f, **members)
                f.flush()
                os.fsync(f.fileno())
            tmp.replace(self.path)  # atomic: a crash while writing leaves the previous checkpoint
        except OSError as e:
            with contextlib.suppress(OSError):  # (the disk may refuse this too)
                tmp.unlink(missing_ok=True)
            kept = "the previous checkpoint is kept" if self.path.is_file() else "no checkpoint"
            raise RunStopped(f"could not write the checkpoint {self.path} after step {n} "
                             f"({e.strerror or e}): the run was stopped ({kept}; the results so "
                             "far are written)", reason="write-failed") from None
        self.written.append(n)
        return self.path

    def _members(self, n: int, now, wall: float) -> dict:
        from .coupling import _Predicted

        time_, rows = self.recorder.table()
        slaves = list(self.system.slaves())
        arrays = {f"now.{q}": np.asarray(getattr(now, q), dtype=np.float64) for q in EXCHANGE}
        arrays["recorder.time"] = np.array(time_, dtype=np.float64)
        arrays["recorder.rows"] = np.array(rows, dtype=np.float64)
        arrays["scheme.iterations"] = np.asarray(self.scheme.iterations, dtype=np.int64)
        predicted = isinstance(self.scheme, _Predicted)
        if predicted:
            arrays["scheme.Cr"] = np.array(self.scheme.pred.Cr, dtype=np.float64)
            arrays["scheme.free_hist"] = np.array(self.scheme.pred.free_hist, dtype=np.float64)
        ringing_arrays, ringing_counters = self.ringing.state()
        arrays.update({f"ringing.{k}": v for k, v in ringing_arrays.items()})
        for i, s in enumerate(slaves):
            blob = s.serialize()
            if not blob:
                raise CosimError(f"FMU instance {s.name!r} gave an empty serialized state: no "
                                 "checkpoint can be written")
            arrays[f"fmu.{i}"] = np.frombuffer(blob, dtype=np.uint8)
        meta = {"format": FORMAT, "identity": identity(self.plan), "step": n,
                "n_steps": self.plan.n_steps, "wall_time_s": wall, "static": bool(now.static),
                "scheme": {"name": self.scheme.name, "predicted": predicted},
                "ringing": ringing_counters,
                "fmus": [s.name for s in slaves]}
        arrays["meta"] = np.frombuffer(_canonical(meta).encode("utf-8"), dtype=np.uint8)
        arrays["sha256"] = np.frombuffer(content_hash(arrays).encode("ascii"), dtype=np.uint8)
        return arrays

    def finish(self) -> None:
        """The run completed: its checkpoint is of no more use."""
        if self.path is not None:
            self.path.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- reading
def load(out_dir, plan) -> dict:
    """The checkpoint in out_dir, checked whole against the plan; CosimError saying why not.

    Returns {"step", "meta", "arrays"} for `restore`."""
    if getattr(plan, "model", "2d") == "3d":  # refused before any file is looked at
        raise CosimError("--resume: checkpoints of 3D runs are not supported yet (docs/3d.md)")
    path = Path(out_dir) / FILE
    old = Path(out_dir) / OLD_FILE
    if path.exists() and not path.is_file():  # a folder, FIFO or device is not "no checkpoint"
        from .files import _kind

        raise CosimError(f"--resume: {path} is not a regular file ({_kind(path.stat().st_mode)}): "
                         "not a checkpoint")
    if not path.is_file():
        if old.exists():
            raise CosimError(f"--resume: {old} is a checkpoint of the old, unsafe format (a "
                             "Python pickle, which can run code when it is opened): it is not "
                             f"opened. Delete it and rerun without --resume (checkpoints are now "
                             f"{FILE}, data only)")
        raise CosimError(f"--resume: no checkpoint in {out_dir} ({FILE} is written every "
                         "output.checkpoint_every seconds and when a run is stopped by SIGINT or "
                         "SIGTERM; a run that finished removes it)")
    members = _read(path)
    bad = _Problems(path)
    stored = bytes(members["sha256"].astype(np.uint8)).decode("ascii", "replace")
    if stored != content_hash(members):
        raise CosimError(f"--resume: {path} was modified after it was written (its SHA-256 "
                         "content hash does not match): refused; rerun without --resume")
    meta = _meta(members, bad)
    _check_identity(meta, plan)
    _check_fields(meta, members, plan, bad)
    return {"step": meta["step"], "meta": meta, "arrays": members}


def _read(path: Path) -> dict:
    """Every member of the .npz as an array (no pickle); CosimError if it is not one."""
    try:
        with open(path, "rb") as f:  # else numpy takes any other bytes for a pickle, and says so
            if f.read(4) != b"PK\x03\x04":
                raise ValueError("not an .npz archive (a zip of .npy arrays, as this tool "
                                 "writes); it is not opened")
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            if "meta" not in names or "sha256" not in names:
                raise ValueError("no meta or sha256 member")
            # stored members only (as written): what is read is at most the file's size
            if any(i.compress_type != zipfile.ZIP_STORED for i in npz.zip.infolist()):
                raise ValueError("compressed members (this tool writes them stored)")
            if npz.zip.getinfo("meta.npy").file_size > MAX_META:
                raise ValueError(f"meta larger than {MAX_META} bytes")
            return {name: npz[name] for name in sorted(names)}
    # what zipfile and numpy's .npy reader raise for damaged bytes (found by fuzzing: a header
    # numpy tokenizes can end in TokenError or SyntaxError)
    except (OSError, ValueError, EOFError, KeyError, TypeError, SyntaxError, OverflowError,
            RuntimeError, NotImplementedError, tokenize.TokenError, zipfile.BadZipFile) as e:
        raise CosimError(f"--resume: {path} is not a readable checkpoint ({type(e).__name__}: "
                         f"{e})") from None


class _Problems:
    def __init__(self, path):
        self.path = path

    def __call__(self, name: str, value, rule: str):
        shown = f"<array {value.dtype} {value.shape}>" if isinstance(value, np.ndarray) \
            else repr(value)
        return CosimError(f"--resume: {self.path}: {name} = {shown}: {rule} (a checkpoint "
                          "this tool did not write? rerun without --resume)")


def _meta(members: dict, bad) -> dict:
    raw = members["meta"]
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise bad("meta", raw, "must be the UTF-8 bytes of a JSON object")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise bad("meta", raw, f"must be the UTF-8 bytes of a JSON object ({e})") from None
    if not isinstance(meta, dict):
        raise bad("meta", type(meta).__name__, "must be a JSON object")
    if meta.get("format") != FORMAT:
        raise bad("meta.format", meta.get("format"),
                  f"this version reads checkpoint format {FORMAT}")
    keys = {"format", "identity", "step", "n_steps", "wall_time_s", "static", "scheme", "ringing",
            "fmus"}
    if set(meta) != keys:
        raise bad("meta", sorted(meta), f"must have exactly the fields {sorted(keys)}")
    return meta


def _check_identity(meta: dict, plan) -> None:
    mine = json.loads(_canonical(identity(plan)))
    theirs = meta["identity"]
    if not isinstance(theirs, dict) or set(theirs) != {"scenario", "fmus"} \
            or not isinstance(theirs["fmus"], dict):
        raise CosimError("--resume: the checkpoint's identity is malformed (fields scenario and "
                         "fmus expected): rerun without --resume")
    if theirs["fmus"] != mine["fmus"]:
        roles = [r for r in mine["fmus"] if theirs["fmus"].get(r) != mine["fmus"][r]] or ["?"]
        there = str(theirs["fmus"].get(roles[0], "?"))[:12]
        raise CosimError(f"--resume: the checkpoint was written with another build of the "
                         f"{' and '.join(roles)} FMU (SHA-256 {there} there, "
                         f"{mine['fmus'].get(roles[0], '?')[:12]} now): rerun without --resume")
    if _canonical(theirs["scenario"]) != _canonical(mine["scenario"]):
        diff = _differences(theirs["scenario"], mine["scenario"]) or ["(a difference of types)"]
        raise CosimError("--resume: the checkpoint is of another scenario: "
                         + "; ".join(diff[:5]) + (" ..." if len(diff) > 5 else "")
                         + " (only output settings may change for a resume)")


def _differences(a, b, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k), b.get(k), f"{path}.{k}" if path else k)
        return out
    return [] if a == b else [f"{path} = {a!r} in the checkpoint, {b!r} now"]


def _array(members, name, dtype, shape, bad, finite=True) -> np.ndarray:
    if name not in members:
        raise bad(name, None, "missing from the checkpoint")
    a = members[name]
    if a.dtype != np.dtype(dtype) or a.shape != tuple(shape):
        raise bad(name, a, f"must be an array of {np.dtype(dtype)} with shape {tuple(shape)}")
    if finite and a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise bad(name, a, "must be finite")
    return a


def _int(value, name, lo, hi, bad) -> int:
    if type(value) is not int or not lo <= value <= hi:
        raise bad(name, value, f"must be an integer in {lo}..{hi}")
    return value


def _check_fields(meta: dict, members: dict, plan, bad) -> None:
    """Every field against the rules of this plan (before anything is restored)."""
    from .coupling import SCHEMES, _Predicted
    from .ringing import CHATTER_WINDOW, WINDOW

    sim = plan.scenario["simulation"]
    dt, every, n_w = sim["dt"], sim["record_every"], plan.n_wheels
    if meta["n_steps"] != plan.n_steps:
        raise bad("meta.n_steps", meta["n_steps"], f"must be this run's {plan.n_steps} steps")
    step = _int(meta["step"], "meta.step", 1, plan.n_steps, bad)
    wall = meta["wall_time_s"]
    if isinstance(wall, bool) or not isinstance(wall, (int, float)) or not math.isfinite(wall) \
            or wall < 0:
        raise bad("meta.wall_time_s", wall, "must be a finite time >= 0 [s]")
    if not isinstance(meta["static"], bool):
        raise bad("meta.static", meta["static"], "must be true or false")
    scheme = meta["scheme"]
    if not isinstance(scheme, dict) or scheme.get("name") != plan.scheme \
            or scheme.get("predicted") != issubclass(SCHEMES[plan.scheme], _Predicted) \
            or set(scheme) != {"name", "predicted"}:
        raise bad("meta.scheme", scheme, f"must be the state of this run's {plan.scheme!r} scheme")
    fmus = meta["fmus"]
    if not isinstance(fmus, list) or not all(isinstance(s, str) for s in fmus) \
            or len(set(fmus)) != len(fmus):
        raise bad("meta.fmus", fmus, "must be a list of distinct FMU instance names")
    expected = {"meta", "sha256", "recorder.time", "recorder.rows", "scheme.iterations",
                "ringing.sum", "ringing.abs", "ringing.losses", "ringing.over",
                "ringing.in_contact"} | {f"now.{q}" for q in EXCHANGE} \
        | {f"fmu.{i}" for i in range(len(fmus))} \
        | ({"scheme.Cr", "scheme.free_hist"} if scheme["predicted"] else set())
    if set(members) != expected:
        extra, missing = sorted(set(members) - expected), sorted(expected - set(members))
        raise bad("members", extra + missing, f"unknown {extra}, missing {missing}")
    for q in EXCHANGE:
        _array(members, f"now.{q}", np.float64, (n_w,), bad)
    # the time series: exactly the communication times of the steps 0, every, ... up to step
    count = step // every + 1
    time_ = members["recorder.time"]
    if time_.dtype != np.float64 or time_.shape != (count,):
        raise bad("recorder.time", time_, f"must be the {count} float64 communication times "
                  f"recorded up to meta.step = {step} (record_every = {every})")
    if count > 1 and not np.all(np.diff(time_) > 0):
        raise bad("recorder.time", time_, "must increase from point to point")
    expect = np.array([float(i * every) * dt for i in range(count)])
    if not np.array_equal(time_, expect):
        k = int(np.flatnonzero(time_ != expect)[0])
        raise bad(f"recorder.time[{k}]", float(time_[k]), f"must be the communication time "
                  f"{expect[k]!r} s (step {k * every}, dt = {dt:g} s, record_every = {every})")
    rows = members["recorder.rows"]
    if rows.dtype != np.float64 or rows.ndim != 2 or rows.shape[0] != count:
        raise bad("recorder.rows", rows, f"must be {count} rows of float64 (one per recorded "
                  f"point up to step {step})")
    if not np.all(np.isfinite(rows)):
        raise bad("recorder.rows", rows, "must be finite")
    its = _array(members, "scheme.iterations", np.int64, (step,), bad)
    cap = sim["max_iterations"] if plan.scheme == "iterative" else 1
    if its.size and (its.min() < 1 or its.max() > cap):
        raise bad("scheme.iterations", its, f"must be track steps per macro step in 1..{cap}")
    recorded = rows[1:, -1]
    if not np.array_equal(recorded, its[every - 1::every][: count - 1].astype(float)):
        raise bad("recorder.rows[:, coupling.track_steps]", rows, "must be the scheme's "
                  "iteration counts at the recorded steps")
    if scheme["predicted"]:
        _array(members, "scheme.Cr", np.float64, (n_w, n_w), bad)
        hist = members["scheme.free_hist"]
        if hist.dtype != np.float64 or hist.ndim != 2 or hist.shape[0] not in (1, 2) \
                or hist.shape[1] != n_w or not np.all(np.isfinite(hist)):
            raise bad("scheme.free_hist", hist, f"must be 1 or 2 finite rows of {n_w} rail "
                      "displacements")
    for q in ("sum", "abs"):
        _array(members, f"ringing.{q}", np.float64, (n_w,), bad)
    for q in ("losses", "over"):
        a = _array(members, f"ringing.{q}", np.int64, (n_w,), bad)
        if a.size and a.min() < 0:
            raise bad(f"ringing.{q}", a, "must be counts >= 0")
    _array(members, "ringing.in_contact", bool, (n_w,), bad)
    ring = meta["ringing"]
    if not isinstance(ring, dict) or set(ring) != {"k", "j", "peak"}:
        raise bad("meta.ringing", ring, "must have exactly k, j and peak")
    _int(ring["k"], "meta.ringing.k", 0, WINDOW - 1, bad)
    _int(ring["j"], "meta.ringing.j", 0, max(WINDOW, int(round(CHATTER_WINDOW / dt))) - 1, bad)
    peak = ring["peak"]
    if not isinstance(peak, dict) or set(peak) != set(PEAK):
        raise bad("meta.ringing.peak", peak, f"must have exactly {sorted(PEAK)}")
    for k, kinds in PEAK.items():
        v, kinds = peak[k], kinds if isinstance(kinds, tuple) else (kinds,)
        ok = (v is None and None in kinds) or (isinstance(v, str) and str in kinds) \
            or (float in kinds and isinstance(v, (int, float)) and not isinstance(v, bool)
                and math.isfinite(v) and v >= 0) \
            or (int in kinds and type(v) is int and v >= 0)
        if not ok:
            raise bad(f"meta.ringing.peak.{k}", v, "must be " + " or ".join(
                {float: "a finite number >= 0", int: "a count >= 0", str: "a wheel name",
                 None: "null"}[t] for t in kinds))
    from cosim_fmu_sources.common import tti_state  # the FMUs' own format (they check it again)

    checker = tti_state.Codec.checker()
    for i in range(len(fmus)):
        blob = members[f"fmu.{i}"]
        if blob.dtype != np.uint8 or blob.ndim != 1 or blob.size == 0:
            raise bad(f"fmu.{i}", blob, f"must be the serialized state of FMU instance "
                      f"{fmus[i]!r} (bytes)")
        if blob[:8].tobytes() == tti_state.MAGIC:  # (a third-party FMU has a format of its own)
            try:
                checker.from_bytes(blob.tobytes())
            except tti_state.StateError as e:
                raise bad(f"fmu.{i}", blob, f"must be a serialized state of FMU instance "
                          f"{fmus[i]!r} ({e})") from None


def restore(state: dict, io, recorder, scheme, ringing) -> tuple[int, object, float]:
    """Put the FMUs, the recorder, the scheme and the ringing detector (both built again from
    the scenario) into the checkpoint's state; everything is checked before anything changes.

    Returns (step, exchange at that step, wall time before) for the loop.
    """
    from .coupling import Exchange, _LinearTrackPredictor

    meta, arrays, bad = state["meta"], state["arrays"], _Problems(FILE)
    names = [s.name for s in io.system.slaves()]
    if sorted(meta["fmus"]) != sorted(names):
        raise bad("meta.fmus", meta["fmus"], f"must be this run's FMU instances {names}")
    rows = arrays["recorder.rows"]
    if rows.shape[0] > recorder.n_points or rows.shape[1] != len(recorder.names):
        raise bad("recorder.rows", rows, f"must have this run's {len(recorder.names)} channels")
    if list(ringing.labels) and any(meta["ringing"]["peak"][k] not in (None, *ringing.labels)
                                    for k in ("nyquist_wheel", "chatter_wheel")):
        raise bad("meta.ringing.peak", meta["ringing"]["peak"], "wheels must be this run's")
    now = Exchange(*(arrays[f"now.{q}"].copy() for q in EXCHANGE), static=meta["static"])
    if not np.array_equal(io.eta(now.x), now.eta):
        raise CosimError("--resume: the irregularity at the wheels differs from the checkpoint's "
                         "(another profile synthesis?): rerun without --resume")
    blobs = {name: arrays[f"fmu.{i}"].tobytes() for i, name in enumerate(meta["fmus"])}
    for s in io.system.slaves():  # each FMU checks its state and refuses a malformed one
        s.deserialize(blobs[s.name])
    time_ = arrays["recorder.time"]
    recorder.time[: len(time_)] = time_
    recorder.rows[: len(time_)] = rows
    recorder.count = len(time_)
    scheme.iterations = arrays["scheme.iterations"].tolist()
    if meta["scheme"]["predicted"]:
        scheme.pred = _LinearTrackPredictor(arrays["scheme.Cr"].copy())
        scheme.pred.free_hist = [h.copy() for h in arrays["scheme.free_hist"]]
    ringing.set_state({k: arrays[f"ringing.{k}"] for k in ("sum", "abs", "losses", "over",
                                                           "in_contact")}, meta["ringing"])
    return meta["step"], now, float(meta["wall_time_s"])
