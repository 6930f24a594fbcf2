"""Track sections through the scenario, the track FMU and the master: every layout problem
named by its scenario key before a run, a run over sections with self-weight and a settlement
read from a CSV, snapshots, and the co-simulation against the monolithic reference."""
import json

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.master import prepare, run_scenario

BASE = """
[simulation]
distance = {distance}
tolerance = 1e-9
[train]
speed = 83.0
[track]
gravity = true
monitors = [50.0, 62.0]
[[track.section]]
kind = "slab"
x = [0.0, 58.5]
name = "slab on subgrade"
[[track.section]]
kind = "ballast"
x = [58.5, 120.0]
elements_per_bay = 2
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_layout_problems_are_named_by_scenario_key_before_a_run(tmp_path):
    text = BASE.format(distance=5.0).replace('kind = "ballast"', 'kind = "ballast"\nsleeper_mass = -1.0') \
        + '[[track.section]]\nkind = "bricks"\nx = [120.0, 130.0]\n' \
        + '[track.settlement]\nshape = "cosine"\nx = [50.0, 140.0]\nvalue = [0.0, 0.02]\n'
    with pytest.raises(ScenarioError) as info:
        prepare(write(tmp_path, text))
    problems = info.value.problems
    assert "track.section[1].sleeper_mass = -1.0: must be a finite number > 0" in problems
    assert any(p.startswith("track.section[2].kind = 'bricks': must be one of") for p in problems)
    assert any(p.startswith("track.settlement.x = [50.0, 140.0]: the profile must lie on the track")
               for p in problems)


def test_monitor_depth_needs_a_continuum_and_structures_need_sections(tmp_path):
    text = BASE.format(distance=5.0).replace("monitors = [50.0, 62.0]",
                                             "monitors = [50.0, {x = 62.0, depth = 1.0}]")
    with pytest.raises(ScenarioError, match=r"track\.monitors\[1\]\.depth = 1\.0: at x = 62 m the "
                       r"track is section\[1\] \(ballast\); stresses at a depth need a continuum"):
        prepare(write(tmp_path, text))
    preset = "[track]\npreset = \"ballast\"\ngravity = true\nmonitors = [{x = 50.0, depth = 1.0}]\n" \
             "[track.settlement]\nshape = \"cosine\"\nx = [50.0, 60.0]\nvalue = [0.0, 0.05]\n"
    with pytest.raises(ScenarioError) as info:
        prepare(write(tmp_path, preset, "p.toml"))
    problems = info.value.problems
    assert any(p.startswith("track.gravity: needs [[track.section]]") for p in problems)
    assert any(p.startswith("track.settlement: needs [[track.section]]") for p in problems)
    assert any(p.startswith("track.monitors[0].depth = 1.0: a depth is for continuum sections")
               for p in problems)


def test_layout_problem_keys_follow_the_scenario(tmp_path):
    """FMU-side problems come back under scenario keys: a track parameter of the single-preset
    description as track.parameters."...", a monitor slot (1-based in the FMU) 0-based."""
    text = BASE.format(distance=5.0).replace("[[track.section]]",
                                             '[track.parameters]\n"fastener.stiffness" = 7e7\n'
                                             "[[track.section]]", 1)
    with pytest.raises(ScenarioError) as info:
        prepare(write(tmp_path, text))
    assert any(p.startswith('track.parameters."fastener.stiffness" = 70000000.0: belongs to a '
                            "single-preset track") for p in info.value.problems), info.value.problems


def test_single_preset_keys_with_sections_are_refused(tmp_path):
    text = BASE.format(distance=5.0).replace("gravity = true", 'gravity = true\npreset = "slab"\nlength = 100.0')
    with pytest.raises(ScenarioError) as info:
        prepare(write(tmp_path, text))
    text = str(info.value)
    assert "track.preset: not used with [[track.section]]" in text
    assert "track.length = 100.0: must equal the end of the last section (120 m)" in text


@pytest.mark.slow
def test_run_over_sections_with_settlement_from_a_csv(tmp_path):
    """Slab then ballast, self-weight, a 10 mm settlement ramp from a CSV under the ballast:
    the train starts on the deformed rail (static start), the t = 0 snapshot shows the rail
    following the settled ground, and the iterative coupling equals the monolithic reference."""
    csv = tmp_path / "settle.csv"
    csv.write_text("x,s\n0,0\n60,0\n80,0.01\n120,0.01\n")
    text = BASE.format(distance=8.0) + '[track.settlement]\nfile = "settle.csv"\n'
    plan = prepare(write(tmp_path, text))
    out = run_scenario(plan, tmp_path / "out")
    assert out.error is None and out.summary["completed"]
    snap = json.loads((tmp_path / "out" / "snapshot_t0.json").read_text())
    x, z = np.array(snap["rail"]["x"]), np.array(snap["rail"]["z"])
    far = (x > 90.0) & (x < 115.0)  # the pinned rail end sits on the settled ground exactly
    # on the settled ballast far from the wheels the rail lies 10 mm below its as-built position
    # (the track is laid on the structure deformed by its own weight: no self-weight in z)
    assert np.all(np.abs(z[far] - 0.010) < 1e-6)
    assert (tmp_path / "out" / "snapshot_peak.json").is_file()
    assert (tmp_path / "out" / "plots" / "rail_shape_t0.png").is_file()
    names = out.recorder.names
    assert "monitor[2].slab.z" in names and not any(".stress." in n for n in names)

    from cosim.reference import Monolithic

    ref = Monolithic.from_plan(plan)
    ref.initialize()
    F_ref = []
    ref.run(plan.n_steps, record=lambda m: F_ref.append(m.F.copy()))
    _, rows = out.recorder.table()
    F = rows[1:, [names.index(f"car1.wheel[{i}].F") for i in range(1, 5)]]
    # tolerance 1e-9 of the static load in the coupling: far below 1 N
    assert np.max(np.abs(F - np.array(F_ref))) < 1.0


def test_track_fmu_with_a_layout_rolls_back_exactly(track_fmu):
    """fmi2GetFMUstate/SetFMUstate with a layout (and the peak snapshot) restores everything."""
    from cosim.master import _open
    from cosim.slave import Slave

    layout = {"sections": [{"kind": "slab", "x": [0.0, 26.0]}, {"kind": "ballast", "x": [26.0, 50.0]}],
              "gravity": True}
    with Slave(_open(track_fmu), "t") as s:
        s.set_values({"layout": json.dumps(layout), "contact[1].x": 20.0, "contact[1].F": 7e4})
        s.setup(0.0)
        s.enter_initialization()
        s.exit_initialization()
        port = s.port(["contact[1].x", "contact[1].F"])
        out = s.port(["contact[1].z", "snapshot.peak_force"])
        s.set(port, [20.1, 8e4])
        s.do_step(0.0, 1e-4)
        s.save_state()
        s.set(port, [20.2, 9e4])
        s.do_step(1e-4, 1e-4)
        first = s.get(out).copy()
        s.restore_state()
        assert s.get(out)[1] == 8e4  # the peak rolled back with the state
        s.set(port, [20.2, 9e4])
        s.do_step(1e-4, 1e-4)
        assert np.array_equal(s.get(out), first)


def test_track_fmu_refuses_preset_parameters_with_a_layout(track_fmu):
    """A host that sets a layout and single-preset parameters gets one clear error naming them."""
    from cosim.errors import FMUError
    from cosim.master import _open
    from cosim.slave import Slave

    with Slave(_open(track_fmu), "t") as s:
        s.set_values({"layout": json.dumps({"sections": [{"kind": "rigid", "x": [0.0, 20.0]}]}),
                      "preset": "ballast", "slab.E": 3e10})
        s.setup(0.0)
        s.enter_initialization()
        with pytest.raises(FMUError, match=r"preset = 'ballast': belongs to a single-preset track.*slab\.E"):
            s.exit_initialization()


def test_a_section_without_x_and_monitors_is_a_clean_error(tmp_path):
    text = BASE.format(distance=5.0).replace("x = [58.5, 120.0]\n", "")
    with pytest.raises(ScenarioError, match=r"track\.section\[1\]\.x: missing \(required\)"):
        prepare(write(tmp_path, text))


def test_resolved_scenario_of_a_structured_run_plans_again(tmp_path):
    """summary.json's resolved scenario has every section with the kind's defaults (from the
    track FMU) and no single-preset keys: it plans again as it is."""
    from cosim.api import plan as plan_dict
    from cosim.provenance import resolved_scenario

    plan = prepare(write(tmp_path, BASE.format(distance=5.0)))
    resolved = resolved_scenario(plan)
    sections = resolved["track"]["section"]
    assert sections[1]["sleeper_mass"] == 125.5 and sections[0]["fastener"]["spacing"] == 0.65
    assert "preset" not in resolved["track"]
    again = plan_dict({k: v for k, v in resolved.items() if k != "derived"})
    assert again.n_steps == plan.n_steps
