"""Hostile or mistaken scenarios (issue 12): every one a clean problem or warning naming the key.

Each case was a traceback, a hang or a silent run on nonsense before; the fragment is the
part of the message that names the key and the rule.
"""
from __future__ import annotations

import os

import pytest

from cosim.errors import ScenarioError
from cosim.master import prepare
from cosim.scenario import load_scenario

# (file text, fragment of a problem) -- checked by the schema alone, no FMU needed
SCHEMA_CASES = [
    ('[contact]\ntread = ["worn"]\n', None),  # [contact] is checked at plan time: see PLAN_CASES
    ('[train.map]\n"wheel[{i}].F" = "F_{j}"\n', 'train.map."wheel[{i}].F" = \'F_{j}\': may use only the placeholder {i}'),
    ('[train.map]\n"wheel[{i}].F" = "F_{"\n', "is not a valid name pattern"),
    ('[train.map]\n"wheel[{k}].F" = "F_{i}"\n', 'train.map."wheel[{k}].F": may use only the placeholder {i}'),
    ("[track]\nmonitors = [[1.0, 2.0]]\n", "track.monitors[0] = [1.0, 2.0]: must be a position x [m] or a table {x = ..., depth = ...}"),
    ("[simulation]\ndt = 5e-324\n", "simulation.dt = 5e-324: must be >= 1e-07 [s]"),
    ("[simulation]\ndt = 1e-12\n", "simulation.dt = 1e-12: must be >= 1e-07 [s]"),
    ("[simulation]\ndt = 1979-05-27\n", "simulation.dt = datetime.date(1979, 5, 27): must be a number"),
    ("[simulation]\nmax_iterations = 1000000000\n", "simulation.max_iterations = 1000000000: must be an integer <= 1000"),
    ("[simulation]\ntolerance = 5e-324\n", "simulation.tolerance = 5e-324: must be >= 1e-12"),
    ("[simulation]\nrelaxation = 5e-324\n", "simulation.relaxation = 5e-324: must be in [0.01, 1]"),
    ("[output]\nfilter_cutoff = 5e-324\n", "output.filter_cutoff = 5e-324: must be >= 0.1 [Hz]"),
    ('[output]\ndirectory = ""\n', "output.directory = '': must be a non-empty string"),
    ('[train]\nfmu = "a\\u0000b"\n', "train.fmu = 'a\\x00b': must not contain a NUL character"),
    ('[train.parameters]\n"carbody.mass" = nan\n', 'train.parameters."carbody.mass" = nan: must be finite'),
    ('[train.parameters]\n"carbody.mass" = [1.0]\n', "must be a number, a string or true/false"),
    ("[track.parameters]\nballast = {subgrade_stiffness = 1e11}\n", "track.parameters.ballast = {"),
    ("irregularity = 3\n", "irregularity = 3: must be a table"),
    ("[train]\ncars = 1000000\n", "train.cars = 1000000: at most limits.cars = 64"),
    ("[track]\nlength = 1e300\n", "track.length = 1e+300 m with elements_per_bay = 2: about 4e+300 rail elements"),
    ("[track]\nelements_per_bay = 100000000\n", "at most limits.track_elements"),
    ("[track]\nmonitors = [" + ", ".join(["100.0"] * 300) + "]\n", "track.monitors: 300 points, at most limits.monitors = 256"),
    ("[limits]\ncars = 0\n", "limits.cars = 0: must be an integer >= 1"),
    ("a = " + "[" * 2000 + "]" * 2000 + "\n", "not valid TOML: nested too deeply"),
]


@pytest.mark.parametrize("text, fragment", [c for c in SCHEMA_CASES if c[1]],
                         ids=[c[1][:40] for c in SCHEMA_CASES if c[1]])
def test_schema_problems_name_key_value_and_rule(tmp_path, text, fragment):
    assert_problem(load_scenario, tmp_path, text, fragment)


def assert_problem(check, folder, text, fragment):
    """`check(file with text)` raises a ScenarioError one of whose problems has `fragment`."""
    p = folder / "s.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as e:
        check(p)
    assert any(fragment in m for m in e.value.problems), e.value.problems


@pytest.mark.parametrize("data, fragment", [
    (os.urandom(64).replace(b"\xef", b"\x80") + b"\xff", "not UTF-8 text"),
    ("[simulation]\ndt = 1e-4\n".encode("utf-16"), "it looks like UTF-16: save it as UTF-8"),
    ("# caf\xe9\n".encode("latin-1"), "not UTF-8 text: byte 5 is 0xe9"),
])
def test_undecodable_files(tmp_path, data, fragment):
    p = tmp_path / "s.toml"
    p.write_bytes(data)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert fragment in str(e.value)


def test_a_limit_can_be_raised_in_the_scenario(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[train]\ncars = 70\n[limits]\ncars = 100\nwheels = 400\n")
    assert load_scenario(p)["train"]["cars"] == 70


PLAN_CASES = [  # need the FMUs (the vehicle's geometry, the wheel radius, the run's length)
    ('[contact]\ntread = ["worn"]\n', "contact.tread = ['worn']: must be one of conical, worn"),
    ("[contact]\nG = 5e-324\n", "contact.G = 5e-324: must be in [1e-10, 1e-5]"),
    ('[contact]\nlaw = "linear-hertz"\nP0 = 1e300\n', "contact.P0 = 1e+300: must be <= 1e+07 [N]"),
    ("[train]\ncars = 3\ncar_spacing = 0.1\n", "train.car_spacing = 0.1: must be > the wheelbase of one car (19.875 m"),
    ("[simulation]\nend_time = 1e300\n", "simulation: 1e+304 macro steps (end_time / dt), at most limits.steps"),
    ("[simulation]\nend_time = 1.0\ndt = 1e-7\n[limits]\nsteps = 100000000\n", "the recorded time series would need"),
    ("[train]\nspeed = 1e300\n", "simulation: the run has no step"),
    ("[simulation]\nrecord_every = 1000000\n", "simulation.record_every = 1000000: more than the"),
    ("[[irregularity.welded_joint]]\nposition = 100.0\ndepth = 1.2e8\n",
     "irregularity.welded_joint[0].depth = 120000000.0: must be within +-0.05"),
    ("[[irregularity.dip]]\nposition = 100.0\nlength = 5e-324\ndepth = 1e-3\n",
     "irregularity.dip[0].length = 5e-324: length = 4.941e-324 m is shorter than the train's travel in one step"),
    ("[[irregularity.dip]]\nposition = 100.0\nlength = 1e300\ndepth = 1e-3\n", "longer than the track (200 m)"),
    ("[[irregularity.joint]]\nposition = 100.0\nangle = 5e-324\ndepth = 1e-3\n", "irregularity.joint[0].angle = 5e-324"),
    ("[[irregularity.out_of_round]]\nwheel = 1\norder = 1000000000\namplitude = 1e-5\n",
     "irregularity.out_of_round[0].order = 1000000000: the wavelength 2 pi R / order"),
    ('[[irregularity.random]]\nspectrum = "german-low"\ndx = 1e-9\n', "at most limits.profile_samples"),
    ('[[irregularity.random]]\nspectrum = "german-low"\nscale = 1e6\n', "irregularity.random[0].scale = 1000000.0: must be within +-100"),
    ('[[irregularity.random]]\nspectrum = "german-low"\nx_range = [100.0, 100.0000001]\n', "no wave fits"),
    ('[[irregularity.measured]]\nfile = "mm.csv"\n', "irregularity.measured[0].scale = 1.0: gives a profile up to 3 m deep"),
    ('[[irregularity.measured]]\nfile = "mm.csv"\nscale = 1e-3\nx_offset = 1e6\n', "entirely off the track"),
    ('[[irregularity.measured]]\nfile = "bin.csv"\n', "irregularity.measured[0].file = "),
    # FMU parameters of the wrong FMI type (were raw Python errors or silently converted)
    ("[train.parameters]\nparameter_set = 3.0\n",
     "train.parameters.parameter_set = 3.0: must be a string (the FMU variable is of type String)"),
    ('[train.parameters]\n"carbody.mass" = true\n', 'train.parameters."carbody.mass" = True: must be a number'),
    ("[track.parameters]\nelements_per_bay = 2.5\n", "track.parameters.elements_per_bay = 2.5: must be an integer"),
    ("[track.parameters]\nlength = 1e300\n", "about 4e+300 rail elements"),  # the bound sees it too
]


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "mm.csv").write_text("x,z\n" + "".join(f"{50 + i * 0.5},{(i % 7) - 3}\n" for i in range(200)))
    (tmp_path / "bin.csv").write_bytes(bytes(range(128, 256)) * 8)
    return tmp_path


@pytest.mark.parametrize("text, fragment", PLAN_CASES, ids=[c[1][:40] for c in PLAN_CASES])
@pytest.mark.slow
def test_plan_problems_name_key_value_and_rule(folder, text, fragment):
    assert_problem(prepare, folder, text, fragment)


def test_plausibility_warnings_name_the_key(folder):
    p = folder / "s.toml"
    p.write_text("[[irregularity.dip]]\nposition = 100.0\nlength = 1.0\ndepth = 0.02\n"
                 '[[irregularity.measured]]\nfile = "mm.csv"\nscale = 1e-3\n')
    w = "\n".join(prepare(p).warnings)
    assert "irregularity.dip[0].depth = 0.02: is more than 10 mm: unusual" in w
    assert "irregularity.measured[0]: the profile covers [50, 149.5] m, the wheels run over" in w


def test_the_vehicle_fmu_as_track_is_refused(folder, vehicle_fmu):
    p = folder / "s.toml"
    p.write_text(f'[track]\nfmu = "{vehicle_fmu}"\n')
    with pytest.raises(ScenarioError) as e:
        prepare(p)
    assert "track.fmu: missing input contact[1].x [m]" in "\n".join(e.value.problems)


def test_devices_and_fifos_are_refused_not_read_forever(tmp_path, folder):
    """/dev/zero as a scenario or profile read without end (memory), a FIFO blocked."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in ("/dev/zero", fifo):
        with pytest.raises(ScenarioError, match="not a regular file"):
            load_scenario(path)
    assert_problem(prepare, folder, '[[irregularity.measured]]\nfile = "/dev/zero"\n',
                   "irregularity.measured[0].file = '/dev/zero': is not a regular file")


def test_a_third_party_vehicle_is_run_by_validate(folder, vehicle_fmu):
    """The built-in vehicle with wheel[1].x and wheel[1].z swapped in its XML: consistent on
    paper, so only running it (as `cosim check` does) shows wheel 1 is not at x_start."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
    from interop_helpers import edit_model_description, swap_value_references

    swapped = edit_model_description(vehicle_fmu, folder / "swapped.fmu",
                                     swap_value_references("wheel[1].x", "wheel[1].z"))
    assert_problem(prepare, folder, f'[train]\nfmu = "{swapped}"\n',
                   "train.fmu: wheel[1].x = 0 m at t = 0, the contract needs x_start = 50 m")


# --- issue 23, part 3: the hostile probe's findings, one test each ---------------------------
SECTIONS = '[simulation]\nend_time = 0.01\n[track]\ngravity = true\n[[track.section]]\nkind = "slab"\nx = [0.0, 200.0]\n'


def returns_fast(fn, *args, timeout=60.0):
    """fn(*args) in a thread: its result or exception, failing the test if it has not ended within
    `timeout` s (a hang: a FIFO blocks its reader for ever, /dev/zero never ends)."""
    import threading

    out = {}

    def target():
        try:
            out["value"] = fn(*args)
        except BaseException as e:  # noqa: BLE001 - handed to the caller
            out["error"] = e

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"{fn.__name__} still running after {timeout} s: a hang"
    if "error" in out:
        raise out["error"]
    return out.get("value")


@pytest.mark.parametrize("target, kind", [("fifo", "a FIFO (named pipe)"),
                                          ("/dev/zero", "a character device"), ("dir", "a directory")])
def test_every_file_a_scenario_names_is_refused_unread_unless_regular(tmp_path, target, kind):
    """Settlement CSV, measured CSV (the 2D and 3D reader), FMU, scenario: one reader, no hang."""
    import time

    from cosim.errors import CosimError
    from cosim.fmufile import inspect_fmu
    from cosim.irregularity.measured import read_rows
    from cosim.layout import read_settlement_csv
    from cosim.scenario import check_scenario

    path = {"fifo": tmp_path / "f.csv", "dir": tmp_path / "d", "/dev/zero": "/dev/zero"}[target]
    if target == "fifo":
        os.mkfifo(path)
    elif target == "dir":
        path.mkdir()
    rule = f"is not a regular file ({kind})"
    t0 = time.monotonic()
    problems: list[str] = []
    assert returns_fast(read_settlement_csv, path, problems) == []
    assert problems == [f"track.settlement.file = {str(path)!r}: {rule}"]
    with pytest.raises(CosimError) as e:
        returns_fast(read_rows, path)
    assert str(e.value) == f"file = {str(path)!r}: {rule}"
    with pytest.raises(CosimError) as e:
        returns_fast(inspect_fmu, path)
    assert str(e.value) == f"{path}: {rule}"
    with pytest.raises(ScenarioError) as e:
        returns_fast(load_scenario, path)
    assert e.value.problems == [f"cannot read the scenario file: {rule}"]
    problems = []
    returns_fast(check_scenario, {"train": {"fmu": str(path)}}, "<s>", None, problems)
    assert problems == [f"train.fmu = {str(path)!r}: {rule} (looked for {path})"]
    assert time.monotonic() - t0 < 5.0  # refused unread: milliseconds (5 s: a loaded machine)


def test_a_file_over_its_bound_is_refused_unread(tmp_path, monkeypatch):
    """The bound is one constant (files.MAX_INPUT_BYTES); lowered here to keep the file small."""
    from cosim import files
    from cosim.layout import read_settlement_csv

    monkeypatch.setattr(files, "MAX_INPUT_BYTES", 100)
    monkeypatch.setattr(files.read_text, "__defaults__", (100, ""))
    p = tmp_path / "big.csv"
    p.write_text("x,s\n" + "".join(f"{i}.0,0.001\n" for i in range(50)))
    problems: list[str] = []
    read_settlement_csv(p, problems)
    assert problems == [f"track.settlement.file = {str(p)!r}: has {p.stat().st_size} bytes, at most 100"]


def test_a_settlement_fifo_in_a_scenario_is_a_problem_named_by_key(folder):
    os.mkfifo(folder / "s.csv")
    text = SECTIONS + '[track.settlement]\nfile = "s.csv"\n'
    (folder / "s.toml").write_text(text)
    with pytest.raises(ScenarioError) as e:
        returns_fast(prepare, folder / "s.toml", timeout=300)
    assert e.value.problems == [f"track.settlement.file = {str(folder / 's.csv')!r}: is not a "
                                "regular file (a FIFO (named pipe))"]  # once: not again as points


def test_a_continuum_element_of_ten_microns_is_refused_before_anything_is_built(tmp_path):
    """element_length = 1e-5 m on 29.9 m of the default 12-row stack: 3.6e7 elements (the count
    missed it: no `layers` given) and below the 1 cm minimum; refused from the scenario alone."""
    text = ('[[track.section]]\nkind = "slab"\nx = [0.0, 59.8]\n[[track.section]]\n'
            'kind = "continuum"\nx = [59.8, 89.7]\nelement_length = 1e-5\n'
            '[[track.section]]\nkind = "slab"\nx = [89.7, 200.2]\n')
    p = tmp_path / "s.toml"
    p.write_text(text)
    problems: list[str] = []
    sc = returns_fast(load_scenario, p, None, problems, timeout=10)
    assert sc.too_big  # nothing may be built for it
    assert "track.section[1].element_length = 1e-05: gives continuum elements of 1e-05 m, at least 0.01 m" in problems[1]
    # 29.9 m / 1e-5 m + 1 grid lines x 12 rows + 46 bays x 2 rail elements = 3.588e7
    assert "track.section[1]: about 3.59e+07 rail and continuum elements" in problems[0]


HOSTILE_23 = [
    # settlement combinations that were silently reinterpreted
    (SECTIONS + '[track.settlement]\nshape = "cosine"\npoints = [[0.0, 0.0], [100.0, 0.01]]\n',
     'track.settlement.shape = \'cosine\': points needs shape = "points" (or no shape)'),
    (SECTIONS + '[track.settlement]\npoints = [[0.0, 0.0], [100.0, 0.01]]\nfile = "s.csv"\n',
     "track.settlement.file: give points or file, not both"),
    (SECTIONS + '[track.settlement]\nvalue = [0.0, 0.02]\n',
     "track.settlement.x: needed for shape = 'cosine': where the settlement changes"),
    (SECTIONS + '[track.settlement]\nx = [50.0, 60.0]\n',
     "track.settlement.value: needed for shape = 'cosine'"),
    (SECTIONS + '[track.settlement]\nshape = "points"\n', 'track.settlement.points: needed for shape = "points"'),
    (SECTIONS + '[track.settlement]\nfile = "s.csv"\nx = [50.0, 60.0]\n', "track.settlement.x: not used with file"),
    # a stiffness absurd for a section as for the preset (1e3 x either side of the typical value)
    (SECTIONS.replace('x = [0.0, 200.0]\n', 'x = [0.0, 200.0]\nfastener = {stiffness = 1e300}\n'),
     "track.section[0].fastener.stiffness = 1e+300: must be in [6e+04, 6e+10] N/m"),
    ('[track.parameters]\n"fastener.stiffness" = 1e30\n',
     'track.parameters."fastener.stiffness" = 1e+30: must be in [6e+04, 6e+10] N/m'),
    (SECTIONS.replace('kind = "slab"', 'kind = "ballast"') + '[track.settlement]\nx = [0.0, 1.0]\nvalue = [0.0, 0.0]\n',
     None),  # a plain ballast section with a settlement: accepted
    (SECTIONS.replace('x = [0.0, 200.0]\n', 'x = [0.0, 200.0]\nsubgrade_stiffness = 1e4\n'),
     "track.section[0].subgrade_stiffness = 10000.0: must be in [3.09e+05, 3.09e+11] N/m2"),
    ('[track.parameters]\n"fastener.spacing" = 0.01\n[track]\nelements_per_bay = 4\n',
     'track.parameters."fastener.spacing" = 0.01: gives rail elements (fastener.spacing / elements_per_bay) of 0.0025 m'),
    # 3D profiles: a missing or bad radius reported (it was lost to a TypeError)
    ('[simulation]\nmodel = "3d"\n[wheelrail]\nwheel = "cone"\n', "wheelrail.conicity: needed for wheel = 'cone'"),
    ('[simulation]\nmodel = "3d"\n[wheelrail]\nwheel = "cone"\nconicity = 0.5\n', "wheelrail.conicity = 0.5: must be < 0.5"),
    ('[simulation]\nmodel = "3d"\n[wheelrail]\nrail = "arc"\ncrown_radius = 0.01\n',
     "wheelrail.crown_radius = 0.01: must be > 0.036"),
]


@pytest.mark.parametrize("text, fragment", HOSTILE_23, ids=[(c[1] or "accepted")[:40] for c in HOSTILE_23])
def test_issue23_scenario_problems(tmp_path, text, fragment):
    (tmp_path / "s.csv").write_text("x,s\n0,0\n100,0.01\n")
    if fragment is None:
        p = tmp_path / "s.toml"
        p.write_text(text)
        load_scenario(p)
    else:
        assert_problem(load_scenario, tmp_path, text, fragment)


@pytest.mark.slow
def test_3d_cone_without_conicity_is_a_scenario_problem_through_the_plan(tmp_path):
    """Through the whole 3D plan (contact table, FMU probes): the schema's problem arrives, no
    TypeError from the profile (the stand-in conicity lets the plan run on)."""
    for text, fragment in HOSTILE_23[-3:]:
        assert_problem(prepare, tmp_path, '[simulation]\nend_time = 0.01\n' + text.replace(
            '[simulation]\nmodel = "3d"\n', '[simulation]\nmodel = "3d"\nscheme = "iterative"\n')
            .replace("[simulation]\nmodel", "model"), fragment)


def test_a_window_margin_of_zero_is_warned(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[track]\nlength = 400.0\n[track.window]\nlength = 125.0\nmargin = 0.0\n")
    assert any(w.startswith("track.window.margin = 0.0: is below 20 m: the wheel forces differ")
               for w in load_scenario(p).warnings)
    p.write_text("[track]\nlength = 400.0\n[track.window]\nlength = 125.0\nmargin = 20.0\n")
    assert not load_scenario(p).warnings


def test_a_settlement_without_gravity_is_warned_by_key_not_by_a_shortened_table(tmp_path):
    """The warning printed the whole settlement table cut at 80 characters and closed with ']'."""
    from cosim.schema import show

    p = tmp_path / "s.toml"
    (tmp_path / "s.csv").write_text("x,s\n0,0\n100,0.01\n")
    p.write_text(SECTIONS.replace("gravity = true", "gravity = false")
                 + '[track.settlement]\nfile = "s.csv"\n')
    assert load_scenario(p).warnings == [
        ("track.settlement: without track.gravity: supports that lift off need the self-weight's "
         "preload (set gravity = true)")]
    long = {"k": "v" * 100}
    assert show(long).endswith(" ...}") and len(show(long)) == 80  # a dict is cut as a dict
    assert show(list(range(100))).endswith(" ...]") and show("x" * 100).endswith(" ...")


def test_a_none_override_in_the_python_api_is_a_problem():
    from cosim.api import plan

    with pytest.raises(ScenarioError) as e:
        plan(None, **{"train.speed": None, "track": {"margin": None}})
    assert "train.speed = None: not a value (leave the key out for its default)" in e.value.problems
    assert "track.margin = None: not a value (leave the key out for its default)" in e.value.problems


@pytest.mark.parametrize("mapping, fragment", [
    ("wheel[{i}].F=F_{q}", "map: 'wheel[{i}].F' = 'F_{q}': placeholder {q} is not in the contract name (allowed: {i})"),
    ("wheel[{i}].F=F_{", "map: 'wheel[{i}].F' = 'F_{': is not a valid name pattern"),
    ("wheel[{i}].F=F_{0}", "placeholder {0} is not in the contract name"),
    ("wheel[{i}].F=F_{i:02d}", "a placeholder takes no format spec or conversion"),
    ("wheel[{q}].F=F_{q}", "map: 'wheel[{q}].F': unknown placeholder {q}"),
    ("speed=v_{i}", "map: 'speed' = 'v_{i}': placeholder {i} is not in the contract name (allowed: none"),
])
def test_cosim_check_map_with_a_bad_placeholder(tmp_path, capsys, mapping, fragment):
    """Was a KeyError/ValueError/IndexError traceback from str.format; now a problem (exit 1)."""
    from cosim.cli import main

    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"not read: the map is checked first")
    assert main(["check", str(fmu), "--role", "vehicle", "--map", mapping]) == 1
    assert fragment in capsys.readouterr().out


def encrypted(src, dst, member: str):
    """A copy of the FMU with the zip encryption flag (bit 0) set on the members named like `member`."""
    import struct
    import zipfile

    b = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        for info in z.infolist():
            if member in info.filename:
                b[info.header_offset + 6] |= 1  # the local header's flags
    i = b.find(b"PK\x01\x02")
    while i >= 0:  # the central directory's entries
        n = struct.unpack("<H", b[i + 28:i + 30])[0]
        if member in b[i + 46:i + 46 + n].decode():
            b[i + 8] |= 1
        i = b.find(b"PK\x01\x02", i + 4)
    dst.write_bytes(bytes(b))
    return dst


@pytest.mark.parametrize("member", ["binaries/", "modelDescription.xml"])
def test_an_encrypted_fmu_is_refused_by_validate_and_check(folder, vehicle_fmu, member, capsys):
    """An encrypted binary was a RuntimeError traceback from zipfile in `cosim validate`."""
    from cosim.check import check_fmu
    from cosim.cli import main

    fmu = encrypted(vehicle_fmu, folder / "enc.fmu", member)
    (folder / "s.toml").write_text('[simulation]\nend_time = 0.01\n[train]\nfmu = "enc.fmu"\n')
    assert main(["validate", str(folder / "s.toml")]) == 2
    err = capsys.readouterr().err
    assert "refused, encrypted member(s)" in err and "Traceback" not in err
    assert any("an FMU must be a plain, unencrypted zip archive" in p
               for p in check_fmu(fmu, "vehicle", run=False))


@pytest.mark.parametrize("k", [6e4, 6e10])  # the bounds of fastener.stiffness (track_bounds.py)
def test_the_stiffness_bounds_keep_the_static_rail_exact(k):
    """At either bound the FE rail on discrete fasteners still matches the independent
    flexibility solution (tests/test_track_static.py: closed-form beam + spring reactions).
    Measured over a fastener: 2.5e-10 relative at 6e10 N/m, 2.3e-7 at 6e12, 1.6e-4 at 1e16
    (rounding grows with k s^3 / EI); the slab preset's matrix is singular at 1e30."""
    from test_track_static import F0, discrete_beam
    from tti_track import TrackModel, preset

    from cosim.track_bounds import FASTENER, STIFFNESS_FACTOR

    assert k in (FASTENER / STIFFNESS_FACTOR, FASTENER * STIFFNESS_FACTOR)
    p = preset("rigid", length=40.0, **{"fastener.stiffness": k})
    for x in (20.15, 20.15 + 0.5 * p.fastener.spacing):  # over fastener 31, mid-bay
        m = TrackModel(p)
        m.static_solve([x], [F0])
        z_ref, _ = discrete_beam(p, x, x)
        # Hermite elements are exact at nodes: only rounding (2.5e-10 measured) is left; 1e-8 margin
        assert m.rail_response([x])[0][0] == pytest.approx(z_ref, rel=1e-8)
