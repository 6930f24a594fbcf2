"""A plain C host (dlopen, no FMI library) loads, steps and frees pythonfmu FMUs.

What a non-Python host needs is documented in docs/fmi-tools.md; `python_host_env`
builds that environment (LD_PRELOAD of libpython, PYTHONHOME, PYTHONPATH).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.fmufile import open_fmu

sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
from interop_helpers import build_fixture_fmu, compile_c_host, python_host_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_c_host(tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="module")
def fixture_track(tmp_path_factory):
    """The tiny pythonfmu track (massless spring per contact slot: z = F/k), extracted."""
    d = tmp_path_factory.mktemp("fixture_track")
    return open_fmu(build_fixture_fmu(d, role="track", n_slots=2), d / "cache")


def _args(fmu, n_steps: int, dt: float, x0: float, speed: float, force: float) -> list[str]:
    """host.c's arguments; what a host reads from modelDescription.xml is passed in."""
    md = fmu.model_description
    vr = {v.name: v.valueReference for v in md.modelVariables}
    lib = fmu.unzipdir / "binaries" / "linux64" / f"{fmu.model_identifier}.so"
    return [str(lib), (fmu.unzipdir / "resources").as_uri(), md.guid, str(n_steps), repr(dt),
            *(str(vr[f"contact[1].{q}"]) for q in "xFzv"), repr(x0), repr(speed), repr(force)]


def _run(cmd: list[str], env: dict) -> subprocess.CompletedProcess:
    # cwd "/" on purpose: the host must not depend on where it is started from
    return subprocess.run(cmd, env=env, cwd="/", capture_output=True, text=True, timeout=300)


def _steps(stdout: str) -> list[tuple[float, float, float]]:
    return [tuple(map(float, line.split())) for line in stdout.splitlines() if line[0].isdigit()]


def test_without_libpython_the_fmu_cannot_load(host, fixture_track):
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    proc = _run([str(host), *_args(fixture_track, 3, 1e-4, 0.0, 0.0, 1e5)], env)
    assert proc.returncode == 2
    assert "undefined symbol" in proc.stderr and "Py" in proc.stderr  # the binary needs libpython


def test_host_steps_and_frees_the_fixture_track(host, fixture_track):
    k, force, dt = 1.0e8, 1.0e5, 1e-4  # fixture stiffness [N/m], load [N], step [s]
    proc = _run([str(host), *_args(fixture_track, 5, dt, 1.0, 50.0, force), "--cycles=2"],
                python_host_env({"PATH": "/usr/bin:/bin"}))
    assert proc.returncode == 0, proc.stderr
    steps = _steps(proc.stdout)
    assert len(steps) == 10  # 2 load/run/unload cycles of 5 steps
    for n, (t, z, v) in enumerate(steps[:5]):
        assert t == pytest.approx((n + 1) * dt, rel=1e-15)
        assert z == force / k  # massless spring: z = F/k exactly, every step
        assert v == (force / k / dt if n == 0 else 0.0)  # dz/dt jumps only on the first step
    assert steps[5:] == steps[:5]  # the second load starts afresh
    # glibc never unloads pythonfmu's library (GNU-unique C++ symbols make it NODELETE),
    # so dlclose is harmless and Python is finalised only at process exit
    assert proc.stdout.count("freed") == 2
    assert proc.stdout.count("unloaded no") == 2


def test_host_that_starts_python_itself(host, fixture_track):
    """A host may run Python itself; pythonfmu then uses that interpreter and never finalizes it."""
    proc = _run([str(host), *_args(fixture_track, 3, 1e-4, 0.0, 0.0, 1e5), "--host-python"],
                python_host_env({"PATH": "/usr/bin:/bin"}))
    assert proc.returncode == 0, proc.stderr
    assert [z for _, z, _ in _steps(proc.stdout)] == [1e5 / 1e8] * 3  # z = F/k, as above


@pytest.mark.slow
def test_host_steps_and_frees_the_track_fmu(host, request, tmp_path):
    if not (ROOT / "fmus" / "track" / "tti_track_fmu.py").is_file():
        pytest.skip("fmus/track/tti_track_fmu.py does not exist yet")  # only reason to skip
    track = open_fmu(request.getfixturevalue("track_fmu"), tmp_path / "cache")
    n, dt, x0, speed, force = 200, 1e-4, 20.0, 80.0, 8.0e4  # 0.02 s of a 80 kN wheel at 80 m/s
    args = _args(track, n, dt, x0, speed, force)
    proc = _run([str(host), *args, "--cycles=2"], python_host_env({"PATH": "/usr/bin:/bin"}))
    # no crash at dlclose nor at exit; without the host's early finalizePythonInterpreter call
    # pythonfmu 0.7 corrupts the heap at exit and a later free() may abort (docs/fmi-tools.md)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("freed") == 2 and proc.stdout.count("unloaded") == 2
    steps = _steps(proc.stdout)
    assert len(steps) == 2 * n
    assert steps[n:] == steps[:n]  # reloading starts a fresh instance
    # the same loop through fmpy, in its own process (pythonfmu modules are per interpreter)
    ref_args = [str(track.unzipdir), track.model_identifier, *args[2:]]
    ref = subprocess.run([sys.executable, str(FIXTURES / "c_host" / "fmpy_loop.py"), *ref_args],
                         capture_output=True, text=True, timeout=300, check=True)
    assert steps[:n] == _steps(ref.stdout)  # same FMU, same calls: bit-identical results
    assert steps[-1][1] > 0  # a downward load deflects the rail downward (z positive down)
