"""The model-description post-processor makes pythonfmu FMUs pass `fmpy validate`."""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.errors import FMUError
from cosim.modeldescription import BASE_UNITS, DEFAULT_STEP_SIZE, postprocess, unit_of

sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
from interop_helpers import build_fixture_fmu, edit_model_description, variable  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def raw_fmu(tmp_path_factory) -> Path:
    """The fixture vehicle exactly as pythonfmu writes it (not post-processed)."""
    return build_fixture_fmu(tmp_path_factory.mktemp("raw"), postprocess=False, role="vehicle")


@pytest.fixture
def fmu(raw_fmu, tmp_path) -> Path:
    """A post-processed copy of the fixture vehicle."""
    copy = tmp_path / raw_fmu.name
    shutil.copy(raw_fmu, copy)
    postprocess(copy, "vehicle")
    return copy


def _xml(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml")


def test_pythonfmu_output_fails_validation_and_postprocessed_passes(raw_fmu, fmu):
    assert any("InitialUnknowns" in p for p in validate_fmu(str(raw_fmu)))
    assert validate_fmu(str(fmu)) == []


def test_every_real_has_the_unit_of_its_description(fmu):
    md = read_model_description(str(fmu))
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert reals
    for v in reals:
        assert v.unit == unit_of(v.description), v.name
    defined = {u.name: u for u in md.unitDefinitions}
    assert set(defined) == {v.unit for v in reals}  # exactly the units used
    newton = defined["N"].baseUnit
    assert (newton.kg, newton.m, newton.s) == (1, 1, -2)


def test_descriptions_are_kept(raw_fmu, fmu):
    before = {v.name: v.description for v in read_model_description(str(raw_fmu)).modelVariables}
    after = {v.name: v.description for v in read_model_description(str(fmu)).modelVariables}
    assert after == before


def test_model_structure(fmu):
    md = read_model_description(str(fmu))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
    expected = outputs + [v for v in md.modelVariables if v.causality == "calculatedParameter"]
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in expected}
    # initial values may depend on parameters (e.g. x on x_start): no dependencies claimed
    assert all(u.dependencies is None for u in md.initialUnknowns)


def test_default_experiment_and_capabilities(fmu):
    md = read_model_description(str(fmu))
    assert float(md.defaultExperiment.stepSize) == DEFAULT_STEP_SIZE
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    assert not cs.canInterpolateInputs
    assert cs.needsExecutionTool  # a Python interpreter runs the model
    assert not cs.canBeInstantiatedOnlyOncePerProcess


def test_postprocess_is_idempotent(fmu):
    first = _xml(fmu)
    postprocess(fmu)
    assert _xml(fmu) == first


def test_other_members_are_untouched(raw_fmu, fmu):
    with zipfile.ZipFile(raw_fmu) as a, zipfile.ZipFile(fmu) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            if name != "modelDescription.xml":
                assert a.read(name) == b.read(name), name


def test_real_without_unit_is_an_error_naming_it(raw_fmu, tmp_path):
    def strip_unit(root):
        variable(root, "wheel[2].z").set("description", "vertical displacement")
        variable(root, "speed").set("description", "running speed [km/h]")

    broken = edit_model_description(raw_fmu, tmp_path / "broken.fmu", strip_unit)
    with pytest.raises(FMUError) as err:
        postprocess(broken)
    message = str(err.value)
    assert "wheel[2].z: Real variable without a unit" in message
    assert "speed: unknown unit 'km/h'" in message  # both problems reported at once


def test_illegal_initial_and_variability_are_repaired(raw_fmu, tmp_path):
    def break_it(root):
        sv = variable(root, "wheel[1].F_static")
        sv.set("initial", "exact")  # illegal for a calculated parameter
        sv.find("Real").set("start", "9810")
        variable(root, "steps").attrib.pop("variability")  # Integer defaulting to continuous

    broken = edit_model_description(raw_fmu, tmp_path / "broken.fmu", break_it)
    assert validate_fmu(str(broken))  # really broken before
    postprocess(broken)
    assert validate_fmu(str(broken)) == []
    md = {v.name: v for v in read_model_description(str(broken)).modelVariables}
    assert md["wheel[1].F_static"].initial == "approx"
    assert md["steps"].variability == "discrete"


def test_role_check_refuses_an_fmu_that_breaks_the_contract(raw_fmu, tmp_path):
    copy = tmp_path / "v.fmu"
    shutil.copy(raw_fmu, copy)
    with pytest.raises(FMUError, match="does not honour the track contract"):
        postprocess(copy, "track")


def test_base_units_are_consistent():
    # Pa and N/m2 are the same quantity; N = kg.m/s2; N.m = N times m.
    assert BASE_UNITS["Pa"] == BASE_UNITS["N/m2"] == {"kg": 1, "m": -1, "s": -2}
    assert BASE_UNITS["N.m"] == {"kg": 1, "m": 2, "s": -2}
    assert unit_of("rail displacement under wheel[1] [m]") == "m"
    assert unit_of("no unit here") is None


def test_postprocessed_fmu_still_runs(fmu):
    """The fixture wheel is a free mass: m·z'' = m·g − F, Euler–Cromer with step h."""
    h, n, m, g, force = 1e-3, 20, 1000.0, 9.81, 4905.0
    signal = np.array([(0.0, force, force)], dtype=[("time", float), ("wheel[1].F", float),
                                                     ("wheel[2].F", float)])
    result = simulate_fmu(str(fmu), stop_time=n * h, step_size=h, output_interval=h,
                          input=signal, output=["wheel[1].z", "wheel[1].v"])
    a = g - force / m
    k = np.arange(len(result))
    # discrete closed form of v += a·h; z += v·h: z_k = a·h²·k(k+1)/2, exact up to rounding
    np.testing.assert_allclose(result["wheel[1].v"], a * h * k, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(result["wheel[1].z"], a * h * h * k * (k + 1) / 2, rtol=1e-12, atol=1e-15)


def _require_source(name: str) -> None:
    # The project's FMUs are written by other issues; until their facade exists there is
    # nothing to build (this is the only reason to skip).
    if not (ROOT / "fmus" / name / f"tti_{name}_fmu.py").is_file():
        pytest.skip(f"fmus/{name}/tti_{name}_fmu.py does not exist yet")


@pytest.mark.slow
def test_track_fmu_validates(request):
    _require_source("track")
    assert validate_fmu(str(request.getfixturevalue("track_fmu"))) == []


def test_vehicle_fmu_validates(request):
    _require_source("vehicle")
    assert validate_fmu(str(request.getfixturevalue("vehicle_fmu"))) == []


def _doc_example(marker: str) -> str:
    """The ```python block of docs/fmi-tools.md that uses `marker` (the FMU file name)."""
    text = (ROOT / "docs" / "fmi-tools.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    (block,) = [b for b in blocks if f'"{marker}"' in b]
    return block


@pytest.mark.parametrize("name, marker", [("track", "TtiTrack.fmu"), ("vehicle", "TtiVehicle.fmu")])
@pytest.mark.slow
def test_fmpy_examples_in_the_docs_run(request, name, marker):
    _require_source(name)
    fmu = request.getfixturevalue(f"{name}_fmu")
    code = _doc_example(marker).replace(f'"{marker}"', repr(str(fmu)))
    # own process: a pythonfmu FMU imports its modules into the interpreter that loads it
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    if proc.returncode == -signal.SIGABRT and "corrupted" in proc.stderr:
        # a native destructor's heap abort after the example's work is done (docs/fmi-tools.md,
        # "Process exit": ~1 run in 40 even with the pythonfmu work-around): run it once more
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=300)
    assert proc.returncode == 0, proc.stderr
    if name == "track":
        last = proc.stdout.strip().splitlines()[-1]  # fmpy prints warnings before it
        deflection_mm = float(last.split(":")[1].split()[0])
        # 80 kN on a 60 kg/m rail over 60 MN/m pads and a slab: order 0.5-1 mm downward
        assert 0.2 < deflection_mm < 2.0
    else:
        # static loads on a statically started car: nothing moves before the step
        assert "z = 0.00e+00 m" in proc.stdout
