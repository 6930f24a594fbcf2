"""`cosim check` on contract v2 (3D): slots and sides detected, every problem named, the
exact-coupling predictions allowed to depend on the load positions only; the 2D roles as before."""
from __future__ import annotations

import sys
from pathlib import Path

from fmpy import read_model_description

from cosim.check import check_fmu, check_model_description, detect_slots, fmu_name
from cosim.interface import TRACK, TRACK_3D, VEHICLE_3D, Var, bindings

sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
from interop_helpers import edit_model_description, variable  # noqa: E402
import pytest


def test_patterns_expand_over_slots_and_sides():
    assert Var("wheel[{i}].{s}.z_init", "input", "m").expand(2) == [
        "wheel[1].left.z_init", "wheel[1].right.z_init", "wheel[2].left.z_init", "wheel[2].right.z_init"]
    czz = Var("contact[{k}].{s}.czz[{j}]", "output", "m/N").expand(3)
    assert len(czz) == 3 * 2 * 3 and czz[1] == "contact[1].left.czz[2]" and czz[-1] == "contact[3].right.czz[3]"
    assert Var("speed", "parameter", "m/s").expand(4) == ["speed"]
    assert TRACK[0].expand(2) == ["contact[1].x", "contact[2].x"]   # the 2D tables unchanged
    assert bindings("x_start", 4) == [{}]
    assert fmu_name("wheel[{i}].{s}.z_init", {"i": 2, "s": "right"}, {"wheel[{i}].{s}.z_init": "z0_{s}_{i}"}) == "z0_right_2"
    assert fmu_name("wheelset[{i}].Fy", 3, None) == "wheelset[3].Fy"


def _md_xml(path: Path, variables: list[tuple[str, str, str]], deps: dict[str, list[str]]) -> Path:
    """A minimal FMI 2.0 co-simulation model description: (name, causality, unit) per Real
    variable, declared output dependencies by name."""
    units = sorted({u for _, _, u in variables})
    index = {n: j + 1 for j, (n, _, _) in enumerate(variables)}
    svs = []
    for j, (name, causality, unit) in enumerate(variables):
        variability = "fixed" if causality in ("parameter", "calculatedParameter") else "continuous"
        start = ' start="0"' if causality in ("parameter", "input") else ""
        initial = ' initial="calculated"' if causality == "calculatedParameter" else ""
        svs.append(f'<ScalarVariable name="{name}" valueReference="{j}" causality="{causality}" '
                   f'variability="{variability}"{initial}><Real unit="{unit}"{start}/></ScalarVariable>')
    outs = [f'<Unknown index="{index[n]}" dependencies="{" ".join(str(index[d]) for d in deps.get(n, []))}"/>'
            for n, c, _ in variables if c == "output"]
    unit_defs = "".join(f'<Unit name="{u}"/>' for u in units)
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="t" '
        'guid="{00000000-0000-0000-0000-000000000000}">'
        '<CoSimulation modelIdentifier="t" canGetAndSetFMUstate="true"/>'
        f'<UnitDefinitions>{unit_defs}</UnitDefinitions>'
        f'<ModelVariables>{"".join(svs)}</ModelVariables>'
        f'<ModelStructure><Outputs>{"".join(outs)}</Outputs></ModelStructure></fmiModelDescription>')
    return path


def test_track3d_slots_sides_and_problems(tmp_path):
    n = 3
    variables = [(name, v.causality, v.unit) for v in TRACK_3D for name in v.expand(n)]
    positions = [f"contact[{k}].{s}.{q}" for k in range(1, n + 1) for s in ("left", "right") for q in ("x", "e")]
    deps = {name: positions for v in TRACK_3D if v.feedthrough for name in v.expand(n)}
    md = read_model_description(str(_md_xml(tmp_path / "ok.xml", variables, deps)))
    assert detect_slots({v.name for v in md.modelVariables}, TRACK_3D, None) == n
    assert check_model_description(md, "track3d") == []
    # now break it: a missing side, a wrong unit, feedthrough of a force into a prediction,
    # a contract output with direct feedthrough
    broken = [v for v in variables if v[0] != "contact[2].right.Fy"]
    broken = [(nm, c, "m/s" if nm == "contact[3].left.roll" else u) for nm, c, u in broken]
    deps["contact[1].left.czy[2]"] = positions + ["contact[2].left.F"]
    deps["contact[2].left.y"] = ["contact[2].left.Fy"]
    md = read_model_description(str(_md_xml(tmp_path / "bad.xml", broken, deps)))
    problems = check_model_description(md, "track3d")
    assert len(problems) == 4, problems
    assert any(p.startswith("missing input contact[2].right.Fy [N]") for p in problems)
    assert "contact[3].left.roll has unit [m/s], the contract needs [rad]" in problems
    assert any(p.startswith("contact[1].left.czy[2] depends directly on input(s) contact[2].left.F; "
                            "the contract allows direct feedthrough from the load positions") for p in problems)
    assert any(p.startswith("contact[2].left.y depends directly on input(s) contact[2].left.Fy") for p in problems)


def test_track3d_without_the_optional_coupling_is_fine(tmp_path):
    variables = [(name, v.causality, v.unit) for v in TRACK_3D if v.required for name in v.expand(16)]
    md = read_model_description(str(_md_xml(tmp_path / "min.xml", variables, {})))
    assert detect_slots({v.name for v in md.modelVariables}, TRACK_3D, None) == 16
    assert check_model_description(md, "track3d") == []


@pytest.mark.slow
def test_broken_vehicle3d_flags_each_item_by_name(vehicle3d_fmu, tmp_path):
    def break_it(root):
        variable(root, "wheelset[2].vz").set("name", "wheelset[2].vzz")          # missing output
        variable(root, "wheel[3].right.z_init").find("Real").set("unit", "m/s")  # wrong unit
        variable(root, "wheelset[1].Mx").set("causality", "local")               # wrong causality
        variable(root, "wheel_radius").set("name", "r0")                          # missing calc. parameter

    broken = edit_model_description(vehicle3d_fmu, tmp_path / "broken3d.fmu", break_it)
    problems = check_fmu(broken, "vehicle3d", run=False)
    assert any(p.startswith("missing output wheelset[2].vz [m/s]") for p in problems), problems
    assert any(p.startswith("wheel[3].right.z_init has unit [m/s], the contract needs [m]") for p in problems)
    assert any(p.startswith('wheelset[1].Mx has causality="local", the contract needs "input"') for p in problems)
    assert any(p.startswith("missing calculatedParameter wheel_radius [m]") for p in problems)
    # a third-party name map with sides and slots in its patterns
    names = {v.name for v in read_model_description(str(vehicle3d_fmu)).modelVariables}
    renamed = {n.replace("wheel[", "w").replace("].", "_") for n in names}
    assert detect_slots(renamed, VEHICLE_3D, {"wheel[{i}].{s}.z_init": "w{i}_{s}.z_init"}) == 4


def test_the_2d_vehicle_fmu_is_no_vehicle3d(vehicle_fmu):
    problems = check_fmu(vehicle_fmu, "vehicle3d", run=False)
    # nothing of the 3D contract: each required variable at the default 4 wheelsets named
    assert any(p.startswith("missing input wheelset[4].Mz [N.m]") for p in problems)
    assert not any("wheel[1].left" in p for p in problems)   # optional ones may be absent


def test_fixture_track3d_runs_and_its_broken_rollback_is_found(tmp_path):
    """A (deliberately) minimal two-rail track: slots and sides detected from the FMU, the
    model description clean, the run loads contact[1].left and sees that rail move down, and
    the state kept in Python lists (pythonfmu's default state misses them) is found."""
    from interop_helpers import build_fixture_fmu

    fmu = build_fixture_fmu(tmp_path, role="track3d", n_slots=3)
    names = {v.name for v in read_model_description(str(fmu)).modelVariables}
    assert detect_slots(names, TRACK_3D, None) == 3
    assert check_fmu(fmu, "track3d", run=False) == []
    verified = []
    problems = check_fmu(fmu, "track3d", verified=verified)
    assert any("stepped once: finite rail responses, loaded rail moves down" in v for v in verified), verified
    assert len(problems) == 1 and problems[0].startswith(
        "canGetAndSetFMUstate: the step after restoring a saved state failed"), problems


@pytest.mark.slow
def test_cli_check_role_vehicle3d(vehicle3d_fmu, capsys):
    from cosim.cli import main

    assert main(["check", str(vehicle3d_fmu), "--role", "vehicle3d"]) == 0
    assert "as a vehicle3d FMU: OK, honours the interface contract" in capsys.readouterr().out
    assert main(["check", str(vehicle3d_fmu), "--role", "track3d"]) == 1
    assert "missing input contact[1].left.x [m]" in capsys.readouterr().out
