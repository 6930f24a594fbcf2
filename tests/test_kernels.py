"""Compiled kernels (C through ctypes) against the numpy path they replace, and their fallback.

Tolerances: the kernels do the same arithmetic in another order (reciprocal of the diagonal,
sums of four terms in another sequence, superposition over the rows where K_eff^-1 is above
1e-20 of its peak), so they agree with numpy to round-off: 1e-12 relative on one solve or
step (a few hundred operations per entry at 1.1e-16 each), 1e-9 after hundreds of coupled
steps (round-off carried along by the time integration, not amplified: the schemes are stable).
Each comparison is relative to the scale of the whole field it belongs to (all free
displacements, all compliances, all rail velocities, ...), never to one column's own maximum: a
column that is round-off itself (a compliance between distant wheels, ~1e-25 m/N where the
field is ~1e-9 m/N) has a last digit that depends on which BLAS kernel the CPU selects.
"""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import tti_ckernels
from tti_track import TrackModel, kernels, preset
from tti_track.solvers import BandedCholesky

needs_c = pytest.mark.skipif(kernels.LIB is None, reason="no C compiler: the numpy path runs")


def _spd_banded(n, kd, seed):
    rng = np.random.default_rng(seed)
    A = sp.diags([rng.uniform(-1, 1, n - d) for d in range(1, kd + 1)], list(range(1, kd + 1)),
                 shape=(n, n))
    A = A + A.T + sp.diags(np.full(n, 2.0 * kd + 1.0))  # diagonally dominant: SPD
    return A.tocsr()


@needs_c
def test_banded_solve_equals_lapack():
    A = _spd_banded(500, 11, 1)
    b = np.random.default_rng(2).normal(size=(500, 4))
    c_path, lapack = BandedCholesky(A), BandedCholesky(A, compiled=False)
    for rhs in (b[:, 0], b):  # one and several right-hand sides
        x, ref = c_path.solve(rhs), lapack.solve(rhs)
        assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.abs(A @ c_path.solve(b) - b).max() <= 1e-12 * np.abs(b).max()
    assert np.array_equal(b, np.random.default_rng(2).normal(size=(500, 4)))  # input untouched


@needs_c
def test_hermite_weights_equal_numpy_on_and_off_the_track():
    m_c, m_np = TrackModel(preset("slab", length=30.0)), TrackModel(preset("slab", length=30.0),
                                                                     compiled=False)
    x = np.concatenate([np.linspace(0.0, 30.0, 97), [-1.0, 31.0, np.nan, np.inf, 1e-13]])
    for checked, pts in ((False, x), (True, x[:97])):
        e, dofs, N = m_c._hermite(pts, checked)
        e0, dofs0, N0 = m_np._hermite(pts, checked)
        assert np.array_equal(e, e0) and np.array_equal(dofs, dofs0)
        assert np.abs(N - N0).max() <= 1e-14 * np.abs(N0).max()
    assert abs(m_c._hermite([7.3])[2][0, [0, 2]].sum() - 1.0) < 1e-12  # z weights sum to 1


def _drive(model, n_steps, x0=50.0, speed=97.2):
    """predict + step + rail response of a four-wheel car for n_steps (exact-scheme pattern)."""
    x = x0 - np.array([0.0, 2.5, 17.5, 20.0])
    F = np.full(4, 7e4)
    model.static_solve(x, F, speed)
    out = []
    for k in range(n_steps):
        x = x + speed * 1e-4
        z_free, C = model.predict(x, 1e-4)
        Fk = F * (1.0 + 0.2 * np.sin(k / 7.0))
        model.step(x, Fk, 1e-4)
        z, v = model.rail_response(x)
        assert np.abs(z_free + C @ Fk - z).max() <= 1e-12 * np.abs(z).max()  # exact prediction
        out.append([z_free, C.ravel(), z, v, model.u[::37]])
    return [np.array(field) for field in zip(*out)]  # per field: steps x columns


@needs_c
@pytest.mark.parametrize("track", [dict(name="slab", length=200.0),
                                   dict(name="ballast", length=120.0, elements_per_bay=4)])
def test_track_steps_equal_the_numpy_path(track):
    name = track.pop("name")
    a = _drive(TrackModel(preset(name, **track)), 300)
    b = _drive(TrackModel(preset(name, **track), compiled=False), 300)
    for name, fa, fb in zip(("z_free", "C", "z", "v", "u"), a, b):
        # 1e-9 of the field's peak (module docstring: round-off over 300 coupled steps)
        assert np.abs(fa - fb).max() <= 1e-9 * np.abs(fb).max(), name


def test_a_compiler_that_fails_gives_one_warning_and_the_numpy_path(tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # exists, always fails
    monkeypatch.delitem(tti_ckernels._LOADED, "tti_test_kernel", raising=False)
    lib = tti_ckernels.load("tti_test_kernel", "void f(void) {}", {"f": []})
    err = capfd.readouterr().err
    assert lib is None
    assert err.count("\n") == 1 and "compiled kernels 'tti_test_kernel' unavailable" in err
    assert "using numpy" in err
    monkeypatch.delenv("CC")
    monkeypatch.delitem(tti_ckernels._LOADED, "tti_test_kernel")
    assert tti_ckernels.load("tti_test_kernel", "void f(void) { syntax error }", {"f": []}) is None
    assert "unavailable" in capfd.readouterr().err


def test_kernels_off_by_environment_runs_numpy_without_a_warning(tmp_path):
    """TTI_KERNELS=numpy in a fresh interpreter: no library, no warning, same model answers."""
    code = ("import sys; sys.path[:0] = ['fmus/common', 'fmus/track']\n"
            "from tti_track import kernels, TrackModel, preset\n"
            "m = TrackModel(preset('slab', length=30.0)); m.static_solve([10.0], [7e4])\n"
            "print(kernels.LIB is None, repr(float(m.rail_response([10.0])[0][0])))\n")
    root = str(__import__("pathlib").Path(__file__).resolve().parents[1])
    env = {"TTI_KERNELS": "numpy", "COSIM_CACHE": str(tmp_path), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                          text=True)
    assert proc.returncode == 0 and proc.stderr == ""
    off, z = proc.stdout.split()
    m = TrackModel(preset("slab", length=30.0))
    m.static_solve([10.0], [7e4])
    assert off == "True" and abs(float(z) - m.rail_response([10.0])[0][0]) <= 1e-12 * float(z)


@pytest.mark.slow
def test_co_simulation_with_and_without_kernels_agrees_to_round_off(tmp_path):
    """The default scenario (exact scheme, 3 m) through the FMUs: compiled kernels in this
    process, TTI_KERNELS=numpy in another; wheel forces to 1e-6 N of ~80 kN (round-off, 1e-8 N
    measured), every channel to 1e-9 of its range."""
    code = ("import sys, numpy as np\n"
            "from cosim.master import prepare, run_scenario\n"
            "o = run_scenario(prepare(None, {'simulation': {'distance': 3.0}}), write=False)\n"
            "np.save(sys.argv[1], o.recorder.table()[1])\n")
    import os

    path = tmp_path / "numpy.npy"
    env = {**os.environ, "TTI_KERNELS": "numpy"}
    proc = subprocess.run([sys.executable, "-c", code, str(path)], env=env, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    from cosim.master import prepare, run_scenario

    out = run_scenario(prepare(None, {"simulation": {"distance": 3.0}}), write=False)
    rows, ref = out.recorder.table()[1], np.load(path)
    assert rows.shape == ref.shape
    forces = [i for i, n in enumerate(out.recorder.names) if n.endswith("].F") and "wheel" in n]
    assert np.abs(rows[:, forces] - ref[:, forces]).max() <= 1e-6
    # per field (the channel name without its indices: every wheel's z, every monitor's slab.z)
    fields: dict[str, list[int]] = {}
    for i, n in enumerate(out.recorder.names):
        fields.setdefault(re.sub(r"\[\d+\]", "[]", n), []).append(i)
    for name, cols in fields.items():
        scale = np.nanmax(np.abs(ref[:, cols]))
        err = np.nanmax(np.abs(rows[:, cols] - ref[:, cols]))
        assert err <= 1e-9 * (scale if scale > 0 else 1.0), (name, err, scale)


def test_zhai_step_equals_the_numpy_path_and_survives_copies():
    """The compiled Zhai step against numpy over 3000 steps of a car with varying wheel forces
    (round-off: the mat-vec sums in another order), a deep copy and a rollback included; and
    the 3D car's generalised-force step."""
    import copy

    import tti_vehicle_kernels
    from tti_vehicle_params import DEFAULT_SET, PARAMETER_SETS
    from tti_vehicle_zhai import CarModel, ZhaiIntegrator, conservative_contact_stiffness

    if tti_vehicle_kernels.LIB is None:
        pytest.skip("no C compiler: the numpy path runs")
    car = CarModel(PARAMETER_SETS[DEFAULT_SET])
    X0 = car.static_state(np.array([1e-3, 1.1e-3, 0.9e-3, 1e-3]))
    F = car.static_wheel_loads() * np.array([1.0, 1.1, 0.9, 1.05])
    runs = []
    for compiled in (True, False):
        integ = ZhaiIntegrator(car, 1e-4, X0=X0, contact_stiffness=conservative_contact_stiffness(car),
                               compiled=compiled)
        out = []
        for n in range(3000):
            integ.step(F * (1 + 0.3 * np.sin(integ.n / 50)))  # by its own step count
            if n == 1000:
                saved, twin = integ.get_state(), copy.deepcopy(integ)
            if n == 1500:
                integ.set_state(saved)
            out.append(np.concatenate([integ.X, integ.V]))
        twin.step(F)  # the copy steps on its own (its kernel bound again)
        assert np.all(np.isfinite(twin.X))
        runs.append(np.array(out))
    a, b = runs
    for part in (slice(0, 10), slice(10, 20)):  # displacements, velocities: relative to their range
        assert np.abs(a[:, part] - b[:, part]).max() <= 1e-13 * np.abs(b[:, part]).max()
    assert np.array_equal(a[1001], a[1501])  # the rollback repeats the step exactly

