"""Fuzz (issue 12 item 8): hostile scenario values, measured CSVs, FMU archives and --set items.

Every input must end in a clean result or a clean error (a CosimError, which the CLI prints
without a traceback): never another exception, never a crash. Hypothesis is derandomized
(the same cases every run) and keeps no database; the budget is a few hundred cases in well
under a minute. `FUZZ_EXAMPLES=5000 pytest tests/test_fuzz.py` searches harder.
"""
from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.contact import contact_from_spec
from cosim.errors import CosimError
from cosim.irregularity import irregularity_from_spec
from cosim.limits import SizeLimits
from cosim.scenario import SCHEMA, check_scenario, load_scenario

N = int(os.environ.get("FUZZ_EXAMPLES", "0"))


def budget(n: int):
    return settings(max_examples=N or n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


# --- values as TOML gives them: numbers at the edges, strings, bools, dates, arrays, tables ---
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1e-7, 1e-4, 0.5, 1.0, 2.0,
                                    97.2, 100.0, 200.0, 1e6, -1.0]))
ints = st.one_of(st.integers(-2**63, 2**63 - 1), st.sampled_from([0, 1, 2, 3, 4, 8, 64, 10**6]))
strings = st.one_of(st.text(max_size=12), st.sampled_from(
    ["", "all", "hertz", "linear-hertz", "worn", "lagged", "iterative", "static", "run-in",
     "german-low", "slab", "ballast", "CRH2", "{i}", "F_{j}", "{", "a\x00b", "x.csv", "."]))
scalars = st.one_of(floats, ints, strings, st.booleans(), st.dates(),
                    st.datetimes(timezones=st.none()), st.times())
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)


def keys_of(table) -> list[str]:
    return [k.name for k in getattr(table, "keys", [])]


SECTIONS = {k.name: k.type for k in SCHEMA.keys}


@st.composite
def scenario_tables(draw):
    """A scenario dict: known sections and keys with hostile values, some unknown ones."""
    raw = {}
    for name in draw(st.lists(st.sampled_from(list(SECTIONS) + ["bogus"]), max_size=4, unique=True)):
        table = SECTIONS.get(name)
        names = keys_of(table) or ["law", "G", "tread", "P0", "clip", "random", "dip", "wheel_flat"]
        raw[name] = draw(st.dictionaries(st.sampled_from(names + ["zz"]), values, max_size=4))
    if draw(st.booleans()):
        raw["irregularity"] = draw(irregularity_tables())
    return raw


KIND_KEYS = {
    "random": ["spectrum", "seed", "wavelength", "x_range", "dx", "method", "scale", "taper"],
    "harmonic": ["wavelength", "amplitude", "phase", "x_range"],
    "dip": ["position", "length", "depth"],
    "welded_joint": ["position", "depth", "length", "short_length", "short_depth"],
    "joint": ["position", "depth", "angle", "angle_after", "step"],
    "wheel_flat": ["wheel", "length", "depth", "shape", "phase"],
    "out_of_round": ["wheel", "order", "amplitude", "phase"],
}
GOOD = {  # a valid entry of each kind, so that a hostile value is not the only thing checked
    "random": {"spectrum": "german-low"},
    "harmonic": {"wavelength": 20.0, "amplitude": 1e-4},
    "dip": {"position": 100.0, "length": 1.0, "depth": 3e-4},
    "welded_joint": {"position": 100.0, "depth": 3e-4},
    "joint": {"position": 100.0, "depth": 1e-3, "angle": 0.005},
    "wheel_flat": {"wheel": 1, "length": 0.05},
    "out_of_round": {"wheel": "all", "order": 10, "amplitude": 1e-5},
}


@st.composite
def irregularity_tables(draw):
    """Mostly valid kinds with one or two hostile values (the rules past the first are reached)."""
    out = {}
    for kind in draw(st.lists(st.sampled_from(list(KIND_KEYS)), min_size=1, max_size=3, unique=True)):
        entries = []
        for _ in range(draw(st.integers(1, 2))):
            t = dict(GOOD[kind])
            for k in draw(st.lists(st.sampled_from(KIND_KEYS[kind]), max_size=2)):
                t[k] = draw(values)
            entries.append(t)
        out[kind] = entries if draw(st.booleans()) else entries[0]
    return out


def clean(fn, *a, **kw):
    """Call fn; a CosimError is a clean refusal. Anything else fails the test."""
    try:
        return fn(*a, **kw)
    except CosimError:
        return None


@budget(250)
@given(scenario_tables())
@pytest.mark.slow
def test_scenario_values_never_raise_anything_but_clean_errors(raw):
    sc = clean(check_scenario, raw)
    problems: list[str] = []
    check_scenario(raw, problems=problems)  # collecting mode: never raises at all
    assert all(isinstance(p, str) and p for p in problems)
    if sc is not None:
        assert sc["simulation"]["dt"] > 0


@budget(250)
@given(irregularity_tables(), st.sampled_from([None, 0.43]), st.sampled_from([None, 8]))
@pytest.mark.slow
def test_irregularity_and_contact_tables(spec, radius, n_wheels):
    problems: list[str] = []
    s = irregularity_from_spec(spec, problems, track_range=(0.0, 200.0), wheel_radius=radius,
                               n_wheels=n_wheels, limits=SizeLimits.from_table(),
                               step_travel=97.2 * 1e-4, run_range=(15.0, 185.0))
    assert (s is None) == bool(problems), problems
    if s is not None:  # built: finite everywhere on the track
        x = np.linspace(0.0, 200.0, 2001)
        with np.errstate(all="ignore"):
            eta = s.eta(x, x) if callable(getattr(s, "eta", None)) else None
        if eta is not None:
            assert np.all(np.isfinite(eta))
    for table in (spec, {k: v for k, v in (spec.get("random") or {}).items()} if isinstance(
            spec.get("random"), dict) else {}):
        contact_from_spec(table, 0.43, [])  # never raises either


# --- measured profile files -------------------------------------------------------------
cells = st.one_of(floats.map(repr), ints.map(str), st.sampled_from(["", "x", "nan", "1e999", "--1", "0x10"]))


@st.composite
def csv_texts(draw):
    sep = draw(st.sampled_from([",", ";", "\t", " ", ", "]))
    rows = draw(st.lists(st.lists(cells, min_size=0, max_size=4), max_size=40))
    head = draw(st.sampled_from(["", "x,z\n", "# comment\n", "\ufeffx;z\n"]))
    text = head + "\n".join(sep.join(r) for r in rows)
    if draw(st.booleans()):  # an ordinary profile, perhaps in mm, perhaps off the track
        off, k = draw(st.sampled_from([0.0, 50.0, 1e6, -1e6])), draw(st.sampled_from([1e-3, 1.0, 1e3]))
        text = "\n".join(f"{off + i * 0.25}{sep}{k * np.sin(i / 7.0):.6g}" for i in range(draw(st.integers(0, 900))))
    return text


@budget(200)
@given(csv_texts(), st.binary(max_size=64), st.sampled_from([1.0, 1e-3]), st.booleans())
@pytest.mark.slow
def test_measured_csv_files(tmp_path_factory, text, junk, scale, binary):
    d = tmp_path_factory.mktemp("csv")
    p = d / "m.csv"
    p.write_bytes(junk + text.encode("utf-8", "surrogatepass") if binary else text.encode("utf-8", "surrogatepass"))
    problems: list[str] = []
    s = irregularity_from_spec({"measured": [{"file": "m.csv", "scale": scale}]}, problems,
                               track_range=(0.0, 200.0), base_dir=d, limits=SizeLimits.from_table(),
                               run_range=(15.0, 185.0), warnings=[])
    assert (s is None) == bool(problems)
    if s is not None:
        eta = s.rail_terms[0].eta
        assert np.all(np.isfinite(eta)) and np.max(np.abs(eta)) <= 0.05


# --- scenario files and --set items ------------------------------------------------------
DEFAULT = (Path(__file__).resolve().parents[1] / "src" / "cosim" / "data" / "default.toml").read_bytes()


@budget(200)
@given(st.lists(st.tuples(st.integers(0, len(DEFAULT) - 1), st.integers(0, 255)), max_size=6),
       st.lists(st.text(max_size=30), max_size=3))
def test_mutated_scenario_files_and_set_items(tmp_path_factory, flips, items):
    data = bytearray(DEFAULT)
    for pos, byte in flips:
        data[pos] = byte
    p = tmp_path_factory.mktemp("toml") / "s.toml"
    p.write_bytes(bytes(data))
    clean(load_scenario, p)
    clean(load_scenario, p, items)


# --- FMU archives ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fixture_fmu(tmp_path_factory) -> bytes:
    import sys

    sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
    from interop_helpers import build_fixture_fmu

    return build_fixture_fmu(tmp_path_factory.mktemp("fx"), role="vehicle").read_bytes()


members = st.tuples(st.sampled_from(["modelDescription.xml", "../x", "/abs", "a\\b", "resources/r",
                                     "binaries/linux64/x.so", "documentation/", "C:x"]),
                    st.binary(max_size=256), st.sampled_from([0, 0o120777 << 16, 0o100644 << 16]))


def rebuilt(original: bytes, drop: set, extra: list, md_edit) -> bytes:
    import warnings

    warnings.filterwarnings("ignore", "Duplicate name", UserWarning)  # duplicates are a case
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(original)) as zin, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and md_edit is not None:
                pos, new = md_edit
                data = data[:pos % max(len(data), 1)] + new + data[pos % max(len(data), 1) + len(new):]
            z.writestr(info, data)
        for name, data, attr in extra:
            zi = zipfile.ZipInfo(name)
            zi.external_attr = attr
            z.writestr(zi, data)
    return buf.getvalue()


@budget(120)
@given(st.data())
@pytest.mark.slow
def test_fmu_archives(fixture_fmu, tmp_path_factory, data):
    from cosim.check import check_fmu
    from cosim.fmufile import open_fmu

    with zipfile.ZipFile(io.BytesIO(fixture_fmu)) as z:
        names = z.namelist()
    if data.draw(st.booleans()):  # structural: drop, add or edit members
        blob = rebuilt(fixture_fmu, set(data.draw(st.lists(st.sampled_from(names), max_size=2))),
                       data.draw(st.lists(members, max_size=2)),
                       data.draw(st.none() | st.tuples(st.integers(0, 10**5), st.binary(min_size=1, max_size=16))))
    else:  # raw byte damage anywhere (central directory, headers, data)
        b = bytearray(fixture_fmu)
        for pos, val in data.draw(st.lists(st.tuples(st.integers(0, len(b) - 1), st.integers(0, 255)),
                                           min_size=1, max_size=8)):
            b[pos] = val
        blob = bytes(b)
    d = tmp_path_factory.mktemp("fmu")
    p = d / "f.fmu"
    p.write_bytes(blob)
    problems = check_fmu(p, "vehicle", run=False)  # never raises: a list of problems
    assert all(isinstance(x, str) for x in problems)
    fmu = clean(open_fmu, p, d / "cache")
    if fmu is not None:  # extracted: everything stayed inside the extraction directory
        root = fmu.unzipdir.resolve()
        assert all(root in q.resolve().parents for q in fmu.unzipdir.rglob("*"))


PLAN_KEYS = [(s, k.name) for s in ("simulation", "train", "track", "output")
             for k in SECTIONS[s].keys if k.name not in ("fmu", "directory")]


@budget(25)
@given(st.lists(st.tuples(st.sampled_from(PLAN_KEYS), values), min_size=1, max_size=2))
@pytest.mark.slow
def test_plans_with_hostile_values(changes):
    """Through the FMU stages (vehicle probe, track initialization, contract, sizes): a plan
    or a ScenarioError, nothing else (a short run keeps the probes cheap)."""
    from cosim.master import prepare

    over = {"simulation": {"end_time": 0.01}, "train": {"x_start": 97.0}}
    for (section, key), value in changes:
        over.setdefault(section, {})[key] = value
    clean(prepare, None, over)


# --- issue 23: sections, settlement, 3D keys (scenario-level surfaces only) -------------------
SECTION_KINDS = ["rigid", "slab", "ballast", "double_block", "bridge", "continuum", "transition"]
SECTION_VALUES = {  # plausible values per key, so that a hostile value is not the only thing checked
    "elements_per_bay": [1, 2, 4, 10**9],
    "element_length": [0.65, 0.325, 1e-5, 1e-2, 1e3],
    "fastener": [{"stiffness": 6e7}, {"stiffness": 1e300}, {"spacing": 0.65}, {"spacing": 1e-6},
                 {"stiffness": 6e7, "damping": 4.77e4, "spacing": 0.6}, {"bogus": 1.0}],
    "layers": [[{"thickness": 0.3, "E": 3e10, "nu": 0.2, "rho": 2500.0, "elements": 2}], [], [1.0]],
    "mortar_stiffness": [1.895e11, 1e300, 5e-324], "subgrade_stiffness": [3.2e8, 1e-300, 1e30],
    "ballast_stiffness": [1.8e8, 1e30], "interface_stiffness": [2.3e10, 0.0],
    "bearing": [{"stiffness": 1.25e9}, {"stiffness": 1e30}], "span": [31.5, 1e-9, 1e9],
    "abutment": ["left", "right", "middle"], "name": ["a", "", 3],
}
SETTLEMENT_VALUES = {
    "shape": ["linear", "cosine", "points", "sine"],
    "x": [[50.0, 60.0], [60.0, 50.0], [0.0, 1e300], [1.0]],
    "value": [[0.0, 0.02], [0.0, 1e3], [0.0]],
    "points": [[[0.0, 0.0], [100.0, 0.01]], [[0.0, 0.0]], [[1.0, 0.0], [0.0, 0.0]], [[0.0, "a"], [1.0, 2.0]]],
    "file": ["s.csv", "fifo.csv", "missing.csv", "bin.csv", "/dev/zero", "."],
    "at": ["base", "surface", "middle"],
}
GOOD_SETTLEMENTS = [{"x": [50.0, 60.0], "value": [0.0, 0.02]}, {"file": "s.csv"},
                    {"shape": "points", "points": [[0.0, 0.0], [100.0, 0.01]]}]
WHEELRAIL_VALUES = {
    "wheel": ["s1002", "cone", "worn"], "rail": ["uic60", "arc"], "conicity": [0.025, 0.5, -1.0, 1e-9],
    "crown_radius": [0.3, 0.01, 1e9], "mu": [0.3, 0.0, 2.0], "gauge": [1.435, 1.0, 10.0],
    "flange_back_spacing": [1.36, 2.0], "cant": [0.025, 0.2], "table_range": [0.012, 0.05, 1.0],
    "table_step": [1e-4, 1e-6], "young": [2.1e11, 1e300], "poisson": [0.3, 0.5],
}


def plausible_or_hostile(draw, table: dict, key: str):
    """Mostly (3 in 4) one of the key's listed values, else any value."""
    return draw(st.sampled_from(table[key]) if key in table and draw(st.integers(0, 3)) else values)


@st.composite
def sections(draw):
    """One to three sections end to end from x = 0 (sometimes with a gap or overlap), each with
    up to three keys of plausible or hostile values."""
    ends = sorted(draw(st.lists(st.sampled_from([20.0, 59.8, 89.7, 100.0, 114.7, 200.0, 200.2]),
                                min_size=1, max_size=3, unique=True)))
    out, x0 = [], 0.0
    for x1 in ends:
        t = {"kind": draw(st.sampled_from(SECTION_KINDS + ["bricks"])), "x": [x0, x1]}
        for k in draw(st.lists(st.sampled_from(list(SECTION_VALUES) + ["kind", "x"]), max_size=3)):
            t[k] = plausible_or_hostile(draw, SECTION_VALUES, k)
        out.append(t)
        x0 = x1 if draw(st.integers(0, 9)) else x1 + 1.0
    return out


def partial_table(draw, table: dict, max_size: int = 4) -> dict:
    """Some of the table's keys (rarely an unknown one, "zz")."""
    keys = list(table) + (["zz"] if not draw(st.integers(0, 7)) else [])
    return {k: plausible_or_hostile(draw, table, k)
            for k in draw(st.lists(st.sampled_from(keys), max_size=max_size, unique=True))}


@st.composite
def structure_scenarios(draw):
    """A scenario whose track is sections (with gravity, settlement, monitors) or whose model is
    3D (with a [wheelrail] table), the other sections left to their defaults."""
    raw: dict = {"simulation": {"end_time": 0.01}}
    if draw(st.booleans()):
        track = raw["track"] = {"section": draw(sections() if draw(st.integers(0, 4)) else values)}
        if draw(st.booleans()):
            track["gravity"] = draw(st.sampled_from([True, False]) | values)
        if draw(st.booleans()):  # a valid profile with some keys added or changed
            track["settlement"] = {**draw(st.sampled_from(GOOD_SETTLEMENTS)),
                                   **partial_table(draw, SETTLEMENT_VALUES, 2)}
        if draw(st.booleans()):
            track["monitors"] = draw(st.lists(st.sampled_from([75.0, {"x": 75.0, "depth": 1.2}, -1.0,
                                                                {"x": 1e300}]), max_size=2))
    else:
        raw["simulation"]["model"] = draw(st.sampled_from(["3d"] * 6 + ["2d", "4d"]))
        raw["wheelrail"] = partial_table(draw, WHEELRAIL_VALUES)
        if draw(st.booleans()):
            raw["simulation"]["scheme"] = draw(st.sampled_from(["exact", "iterative", "lagged"]))
        if draw(st.booleans()):
            raw.setdefault("track", {})["lateral"] = {"fastener.stiffness": draw(
                st.sampled_from([2.94e7, 1e300, -1.0, "stiff"]))}
    return raw


@pytest.fixture(scope="module")
def structure_dir(tmp_path_factory):
    """The files a settlement may name: a CSV, a binary file, a FIFO."""
    d = tmp_path_factory.mktemp("structures")
    (d / "s.csv").write_text("x,s\n0.0,0.0\n100.0,0.01\n200.0,0.01\n")
    (d / "bin.csv").write_bytes(bytes(range(256)))
    os.mkfifo(d / "fifo.csv")
    return d


@budget(300)
@given(structure_scenarios())
@pytest.mark.slow
def test_sections_settlement_and_3d_keys_never_raise_anything_but_clean_errors(structure_dir, raw):
    """Schema stage and the master's layout text (it reads the settlement CSV: a FIFO or
    /dev/zero must be refused, not read): a Scenario or a clean error, nothing else."""
    from cosim.layout import layout_json

    problems: list[str] = []
    sc = check_scenario(raw, "<fuzz>", structure_dir, problems)  # collecting: never raises
    assert all(isinstance(p, str) and p for p in problems)
    clean(check_scenario, raw, "<fuzz>", structure_dir)
    if not problems and sc["track"]["section"]:
        found: list[str] = []
        text = layout_json(sc, found)
        assert isinstance(text, str) and all(isinstance(p, str) for p in found)


@budget(12)
@given(structure_scenarios())
@pytest.mark.slow
def test_plans_of_sections_and_3d_scenarios(structure_dir, raw):
    """Through the FMU stages (the track FMU's layout checks, the 3D contact table and probes):
    a plan or a ScenarioError. A few cases: each probe instantiates FMUs."""
    from cosim.master import plan_run

    problems: list[str] = []
    sc = check_scenario(raw, "<fuzz>", structure_dir, problems)
    clean(plan_run, sc, problems)


# --- issue 23 review: sweep files ------------------------------------------------------------
def toml_value(v) -> str:
    """A TOML literal for a drawn value (None: a bare word, itself invalid TOML: also a case)."""
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not np.isfinite(v):
        return "nan" if np.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_value(x)}" for k, x in v.items()) + "}"
    return str(v)


sweep_keys = st.sampled_from(["train.speed", "simulation.dt", "simulation.distance",
                              "irregularity.random[0].seed", "track.parameters.ballast.x",
                              "limits.sweep_cases", "nonsense", "train..speed", "a[", ""])
toml_scalars = st.one_of(floats, ints, strings, st.booleans())
toml_values = st.recursive(toml_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


@st.composite
def sweep_files(draw):
    lines = []
    for key in draw(st.lists(st.sampled_from(["scenario", "mode", "samples", "seed",
                                              "timeseries"]), max_size=4, unique=True)):
        value = draw(st.one_of(toml_values, st.sampled_from(
            ["grid", "zip", "missing.toml", "/dev/zero", ".", 10**7, 0, 3])))
        lines.append(f"{key} = {toml_value(value)}")
    for table in draw(st.lists(st.sampled_from(["vary", "set"]), max_size=2, unique=True)):
        lines.append(f"[{table}]")
        for key in draw(st.lists(sweep_keys, max_size=3, unique=True)):
            lines.append(f'"{key}" = {toml_value(draw(toml_values))}')
    return "\n".join(lines) + "\n"


@budget(200)
@given(sweep_files())
@pytest.mark.slow
def test_sweep_files_never_raise_anything_but_clean_errors(tmp_path_factory, text):
    """load_sweep reads, checks and counts (the bound before anything is planned): a hostile
    file is a ScenarioError, never another exception, never a hang (no case is planned here)."""
    from cosim.sweep import load_sweep

    p = tmp_path_factory.mktemp("sweep") / "s.toml"
    p.write_text(text)
    sweep = clean(load_sweep, p)
    if sweep is not None and "limits.sweep_cases" not in text:
        assert len(sweep.cases) <= 10000  # limits.sweep_cases' default
