"""A third-party vehicle FMU (C, not pythonfmu, its own names, per wheelset) through the map."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.master import prepare, run_scenario
from fixtures.interop_helpers import C_VEHICLE_FORCE_SCALE, C_VEHICLE_NAME_MAP, build_c_vehicle


@pytest.fixture(scope="module")
def c_vehicle(tmp_path_factory):
    return build_c_vehicle(tmp_path_factory.mktemp("c_vehicle"))


def scenario_text(fmu, extra=""):
    mapping = "\n".join(f'"{k}" = "{v}"' for k, v in C_VEHICLE_NAME_MAP.items())
    return f"""
[simulation]
distance = 20.0
run_in = 10.0
scheme = "iterative"
[train]
fmu = "{fmu}"
force_scale = {C_VEHICLE_FORCE_SCALE}
speed = 50.0
x_start = 40.0
car_spacing = 20.0
[train.map]
{mapping}
[track]
length = 100.0
{extra}
"""


@pytest.mark.slow
def test_c_vehicle_runs_through_the_map(c_vehicle, tmp_path):
    path = tmp_path / "third_party.toml"
    path.write_text(scenario_text(c_vehicle))
    plan = prepare(path)
    out = run_scenario(plan, tmp_path / "out", write=True)
    assert out.error is None
    assert out.summary["start"] == "run-in"  # the C vehicle has no z_init
    r = out.recorder
    # per-wheel static load = the FMU's wheelset load / force_scale: (11000 + 1900) * 9.81 / 2
    P = (11000 + 1900) * 9.81 / 2
    assert out.summary["wheels"]["car1.wheel[1]"]["static_load_N"] == pytest.approx(P, rel=1e-12)
    x = r.channel("car1.wheel[1].x")
    after = x - x[0] >= 10.0  # after the run-in the drop transient has decayed
    for i in range(1, 5):
        F = r.channel(f"car1.wheel[{i}].F")[after]
        # mean force = static wheel load to 0.5 %: the map and the scale are right (a wrong scale
        # would be off by 100 %); the ripple is support passing at 50/0.65 = 77 Hz
        assert F.mean() == pytest.approx(P, rel=5e-3)
    # wheel positions come from the FMU: wheelset offsets 0, 2.5, 17.5, 20 m
    x0 = [r.channel(f"car1.wheel[{i}].x")[0] for i in range(1, 5)]
    np.testing.assert_allclose(x0, [40.0, 37.5, 22.5, 20.0], atol=1e-12)
    # the run-in transient is excluded from the summary: its peak is moderate
    assert out.summary["max_force_N"] < 1.2 * P


def test_c_vehicle_needs_its_map(c_vehicle, tmp_path):
    from cosim.errors import CosimError

    path = tmp_path / "no_map.toml"
    text = scenario_text(c_vehicle).split("[train.map]")[0] + "[track]\nlength = 100.0\n"
    path.write_text(text)
    with pytest.raises(CosimError) as e:
        plan = prepare(path)
        run_scenario(plan, tmp_path / "out", write=False)
    # every missing contract variable is named, with the hint where to map it
    assert "missing input wheel[1].F" in str(e.value) and "missing parameter speed" in str(e.value)
    assert "[train.map]" in str(e.value)


def test_cosim_check_cli(c_vehicle, capsys):
    from cosim.cli import main

    assert main(["check", str(c_vehicle), "--role", "vehicle"]) == 1
    out = capsys.readouterr().out
    assert "missing input wheel[3].F" in out and "missing parameter x_start" in out
    args = ["check", str(c_vehicle), "--role", "vehicle"]
    for k, v in C_VEHICLE_NAME_MAP.items():
        args += ["--map", f"{k}={v}"]
    assert main(args) == 0
    assert "honours the interface contract" in capsys.readouterr().out
