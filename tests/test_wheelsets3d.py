"""The 3D run takes its wheelsets per car from `train.wheels` (issue 9: a third-party 3D vehicle
drops in through the same map mechanism).

A small pythonfmu vehicle with 2 wheelsets per car (tests/fixtures/mini_vehicle3d) is built
once per session, checked against contract v2 (`cosim check --role vehicle3d`) and run as a
two-car train: recording, summary and plots follow the count; a count the FMU does not have
is refused before the run, naming the missing variables.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.master import prepare, run_scenario

HERE = Path(__file__).resolve().parent
P = 60e3          # N: the fixture's static wheel load (its parameter P)
SPACING = 8.0     # m: the fixture's wheelset spacing
_BUILD = """
import json, sys
from pythonfmu.builder import FmuBuilder
a = json.loads(sys.argv[1])
FmuBuilder.build_FMU(a["script"], dest=a["dest"], newargs=a["newargs"])
"""


@pytest.fixture(scope="session")
def two_wheelset_fmu(tmp_path_factory) -> Path:
    """The fixture vehicle with 2 wheelsets, post-processed and contract-checked (the
    post-processor runs `cosim check --role vehicle3d` and raises on any problem)."""
    from cosim.modeldescription import postprocess

    dest = tmp_path_factory.mktemp("mini_vehicle3d")
    args = {"script": str(HERE / "fixtures" / "mini_vehicle3d" / "tti_mini_vehicle3d_fmu.py"),
            "dest": str(dest), "newargs": {"n_wheelsets": 2}}
    # in a subprocess: pythonfmu imports the script by module name, which must not leak here
    subprocess.run([sys.executable, "-c", _BUILD, json.dumps(args)], check=True, cwd=dest,
                   capture_output=True, text=True)
    fmu = dest / "MiniVehicle3D.fmu"
    postprocess(fmu, "vehicle3d")
    return fmu


def _scenario(tmp_path, fmu, wheels, extra="") -> Path:
    path = tmp_path / f"wheels{wheels}.toml"
    train = f'fmu = "{fmu}"\n' if fmu else ""
    path.write_text(f"""
[simulation]
model = "3d"
distance = 4.0
[train]
{train}wheels = {wheels}
cars = 2
speed = 50.0
car_spacing = 25.0
[track]
length = 120.0
monitors = [70.0]
[output]
hdf5 = false
{extra}
""")
    return path


@pytest.mark.slow
def test_a_two_wheelset_car_runs_in_3d(two_wheelset_fmu, tmp_path):
    plan = prepare(_scenario(tmp_path, two_wheelset_fmu, 2))
    assert plan.n_wheelsets == 4  # 2 cars x train.wheels
    out = run_scenario(plan, tmp_path / "out", write=True)
    assert out.error is None and out.summary["completed"]
    rec, s = out.recorder, out.summary
    cars = [(c, i) for c in ("car1", "car2") for i in (1, 2)]
    assert [n for n in rec.names if n.endswith("].x")] == [f"{c}.wheelset[{i}].x" for c, i in cars]
    assert not any("wheelset[3]" in n or "wheel[3]" in n for n in rec.names)
    assert set(s["wheels"]) == {f"{c}.wheel[{i}].{side}" for c, i in cars for side in ("left", "right")}
    assert set(s["wheelsets"]) == {f"{c}.wheelset[{i}]" for c, i in cars}
    # the positions are the FMU's: car c's wheelset i at x_start - (c-1) car_spacing - (i-1) spacing
    x0 = [rec.channel(f"{c}.wheelset[{i}].x")[0] for c, i in cars]
    np.testing.assert_allclose(np.subtract(x0[0], x0), [0.0, SPACING, 25.0, 25.0 + SPACING],
                               atol=1e-12)
    for key, w in s["wheels"].items():
        assert w["static_load_from"] == "F_static" and w["static_load_N"] == P
        # no irregularity, static start: each wheel carries its static load. The slab's support
        # passing (50/0.65 = 77 Hz) ripples Q by ~3 % peak to peak; over the ~6 periods of the
        # run it averages out to 1.5e-4 (measured): 1e-3 leaves room, a wrong count or load
        # share (another wheelset's slot, a missing wrench) is off by tens of %
        Q = rec.channel(key + ".Q")
        assert Q.mean() == pytest.approx(P, rel=1e-3), key
    assert sorted(p.name for p in (tmp_path / "out" / "plots").glob("*.png")) == \
        sorted(["rails_3d.png", "wheel_forces_3d.png", "wheelset_lateral.png"])


def test_a_wheelset_count_the_fmu_lacks_is_named_before_the_run(two_wheelset_fmu, tmp_path):
    with pytest.raises(ScenarioError) as err:
        prepare(_scenario(tmp_path, two_wheelset_fmu, 3))
    text = str(err.value)
    assert "train.wheels = 3" in text and "has 2 wheelsets" in text
    for name in ("wheelset[3].Fy", "wheelset[3].Mz", "wheelset[3].x", "wheelset[3].vpitch"):
        assert name in text
    assert "wheelset[2]." not in text  # only what is missing


def test_the_built_in_car_refuses_another_count(tmp_path):
    """The built-in vehicle3d car has 4 wheelsets: 2 would leave two of them without contact."""
    with pytest.raises(ScenarioError) as err:
        prepare(_scenario(tmp_path, None, 2))
    assert "train.wheels = 2: the built-in vehicle3d FMU has 4 wheelsets" in str(err.value)
    assert "set train.wheels = 4" in str(err.value)
