"""The compiled 3D force law (src/cosim/contact3d_kernel.py) against the numpy law, its analytic
derivatives against finite differences, the contact solve and the exchange reuse on both paths.

Tolerances: the kernel evaluates the numpy law's formulas in another order of operations, so
the two agree to round-off: 1e-9 relative (a few hundred operations at 1.1e-16 each leave
five orders of margin), with an absolute floor of 1e-9 of the field's largest entry for sums
that cancel (H, the wrench of a centred wheelset).
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from cosim import contact3d_kernel
from cosim.contact3d import (ContactRangeError, RailIrregularity, Rails, WheelRailContact,
                             Wheelsets)
from cosim.coupling3d import REUSE_POSITION, ContactSolver, Prediction
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.profiles import arc_rail, conical_wheel, s1002, uic60

V, MU = 97.0, 0.3
needs_c = pytest.mark.skipif(contact3d_kernel.library() is None,
                             reason="no C compiler: the numpy law runs alone")
FIELDS = ("shift", "penetration", "N", "force", "moment", "offset", "e_point", "Q", "Y",
          "wrench", "e", "derailment", "H")


@pytest.fixture(scope="module")
def tables():
    real = contact_table(WheelRailPair(s1002(), uic60()), y_max=0.008, step=1e-4)
    cone = contact_table(WheelRailPair(conical_wheel(0.025), arc_rail(0.3), r0=0.46,
                                       flange_back_spacing=1.36, gauge=1.5, gauge_depth=None,
                                       cant=0.0), y_max=0.006, step=1e-4)
    return {"S1002/UIC60": real, "cone": cone}


def _fading_shifts(table):
    """Shifts in the middle of the cells where a point is in one row only (GAP_FADE)."""
    ok = np.isfinite(table.gap)
    i, s, _ = np.nonzero(ok[:-1] != ok[1:])
    return table.y[i] + 0.5 * (table.y[1] - table.y[0]), s


def _case(law, rng, y_rel, dz, fraction=None):
    """Wheelsets at shifts y_rel (n,) on their rails, dz [m] below the rigid pose (n,), with
    random rates, rail responses and irregularity. `fraction` puts both wheels' shifts at that
    fraction of their table cells (away from the rows, for finite differences)."""
    table = law.table
    n = len(y_rel)
    rails = Rails(rng.uniform(-2e-5, 2e-5, (n, 2)), rng.uniform(-0.02, 0.02, (n, 2)),
                  rng.uniform(-1e-5, 1e-5, (n, 2)), rng.uniform(-0.02, 0.02, (n, 2)),
                  rng.uniform(-2e-4, 2e-4, (n, 2)), rng.uniform(-0.01, 0.01, (n, 2)),
                  rng.uniform(-0.01, 0.01, (n, 2)))
    irr = RailIrregularity(rng.uniform(-1e-4, 1e-4, (n, 2)), rng.uniform(-1e-4, 1e-4, (n, 2)),
                           rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(-0.05, 0.05, (n, 2)))
    if fraction is not None:  # both sides' shifts at the fraction of their cells
        step = table.y[1] - table.y[0]
        lat = rails.y + irr.lat
        y_rel = y_rel - (y_rel % step) + step * fraction
        lat[:, 1] = lat[:, 0] + step * np.round((lat[:, 1] - lat[:, 0]) / step)
        irr = RailIrregularity(irr.eta, lat - rails.y, irr.eta_rate, irr.lat_rate)
    y = y_rel + rails.y[:, 0] + irr.lat[:, 0]
    w = rails.z + irr.eta
    centre = len(table.y) // 2
    z_rig = np.interp(y_rel, table.y, table.z - table.z[centre])
    roll_rig = np.interp(y_rel, table.y, table.roll)
    phi_t = (w[:, 1] - w[:, 0]) / (2 * law.half_distance)
    ws = Wheelsets(y=y, z=z_rig + w.mean(1) + dz, roll=roll_rig + phi_t + rng.uniform(-2e-5, 2e-5, n),
                   yaw=rng.uniform(-2e-3, 2e-3, n), vy=rng.uniform(-0.1, 0.1, n),
                   vz=rng.uniform(-0.1, 0.1, n), vroll=rng.uniform(-0.1, 0.1, n),
                   vyaw=rng.uniform(-0.1, 0.1, n), vpitch=rng.uniform(-0.5, 0.5, n))
    return ws, rails, irr


def _cases(name, table, law, rng):
    """Random poses over the table, flange contact, fading points and separated wheels."""
    top = table.y[-1]
    yield "random", _case(law, rng, rng.uniform(-0.9 * top, 0.9 * top, 6),
                          rng.uniform(3e-5, 1.2e-4, 6))
    yield "flange", _case(law, rng, np.array([0.8, -0.8, 0.95, -0.95]) * top,
                          rng.uniform(3e-5, 8e-5, 4))
    yield "separated", _case(law, rng, rng.uniform(-0.5 * top, 0.5 * top, 3),
                             np.array([-5e-4, -2e-4, -1e-4]))
    y_fade, _ = _fading_shifts(table)
    if len(y_fade):
        yield "fading", _case(law, rng, y_fade, rng.uniform(3e-5, 1e-4, len(y_fade)))


def _assert_same(a, b):
    for name in FIELDS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        scale = np.nanmax(np.abs(y)) if np.isfinite(y).any() else 0.0
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9 * scale, equal_nan=True,
                                   err_msg=name)
    for x, y in (*zip(a.creep, b.creep), *zip(a.roll_lever, b.roll_lever)):
        finite = np.isfinite(y)
        scale = np.abs(y[finite]).max() if finite.any() else 0.0
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9 * scale)


@needs_c
@pytest.mark.parametrize("name", ["S1002/UIC60", "cone"])
@pytest.mark.slow
def test_compiled_law_equals_the_numpy_law(tables, name):
    table = tables[name]
    law = WheelRailContact(table, V, MU)
    assert law.kernel is not None
    rng = np.random.default_rng(7)
    cases = set()
    for case, (ws, rails, irr) in _cases(name, table, law, rng):
        compiled, reference = law.evaluate(ws, rails, irr), law.evaluate_numpy(ws, rails, irr)
        _assert_same(compiled, reference)
        cases.add(case)
        loaded = reference.N > 0
        if case == "separated":  # the cases do what they are named after
            assert not loaded.any() and (reference.Q == 0).all()
        else:
            assert loaded.any(-1).mean() > 0.5
        if case == "flange" and name == "S1002/UIC60":  # (the cones have no flange)
            assert (reference.derailment > 0.3).any()
    assert cases >= {"random", "flange", "separated"}
    assert ("fading" in cases) == (name == "S1002/UIC60")  # the cones' points never change


@needs_c
def test_fading_point_in_a_cell_is_the_same_on_both_paths(tables):
    """A point present in one row of its cell only: its gap rises by GAP_FADE across the
    cell (contact3d._lookup), the same in C."""
    table = tables["S1002/UIC60"]
    law = WheelRailContact(table, V, MU)
    y_fade, sides = _fading_shifts(table)
    rng = np.random.default_rng(11)
    ws, rails, irr = _case(law, rng, y_fade, np.full(len(y_fade), 6e-5))
    a, b = law.evaluate(ws, rails, irr), law.evaluate_numpy(ws, rails, irr)
    _assert_same(a, b)
    assert np.isfinite(b.e_point).sum() > 0


@needs_c
@pytest.mark.parametrize("name", ["S1002/UIC60", "cone"])
def test_analytic_load_derivatives_equal_central_differences(tables, name):
    """D = d(F, Fy)/d(z, y, v, vy) from the kernel's forward mode against central differences.

    Steps: 1e-9 m and 1e-6 m/s. Truncation (h/δ)² ≤ 1e-8 for penetrations δ ≥ 1e-5 m and the
    creep velocities' saturation scale ~0.1 m/s; round-off 1e-16·|g|/h ≤ 1e-10 of the
    derivatives (g ~ 1e5 N, D ~ 1e9 N/m, 1e5 N.s/m). The shifts sit mid-cell (the table is
    piecewise linear in the shift: its derivative jumps at the rows). Tolerance 1e-5 of each
    column's largest entry."""
    table = tables[name]
    law = WheelRailContact(table, V, MU)
    rng = np.random.default_rng(5)
    top = table.y[-1]
    y = np.r_[rng.uniform(-0.9 * top, 0.9 * top, 4), 0.8 * top, -0.8 * top]
    ws, rails, irr = _case(law, rng, y, rng.uniform(2e-5, 1e-4, len(y)), fraction=0.5)
    n = len(y)
    flat = law.flat(ws, irr, rails.roll, rails.vroll, rails.e)
    base = rails.flat()
    flat(base)
    D = flat.D.copy()
    assert (D != 0).any()
    for col in range(8 * n):
        h = 1e-9 if col < 4 * n else 1e-6
        step = np.zeros(8 * n)
        step[col] = h
        fd = (flat(base + step, derivatives=False).copy()
              - flat(base - step, derivatives=False).copy()) / (2 * h)
        scale = max(np.abs(D[:, col]).max(), np.abs(fd).max())
        assert np.abs(D[:, col] - fd).max() <= 1e-5 * scale + 1e-6, col
    # block-diagonal per wheelset: a wheel's loads do not depend on another wheelset's rails
    i_rows = np.arange(4 * n) % n
    i_cols = np.arange(8 * n) % n
    assert (D[i_rows[:, None] != i_cols[None, :]] == 0).all()


def _prediction(rng, n, dt=1e-4):
    """A linear rail model like a track's: free response and per-rail compliance blocks."""
    free = Rails(rng.uniform(-1e-5, 1e-5, (n, 2)), rng.uniform(-0.01, 0.01, (n, 2)),
                 rng.uniform(-1e-6, 1e-6, (n, 2)), rng.uniform(-0.01, 0.01, (n, 2)))
    C = np.zeros((2, 2 * n, 2 * n))
    for s in range(2):
        A = rng.uniform(0, 1, (2 * n, 2 * n)) * 1e-10
        C[s] = np.diag(np.r_[np.full(n, 5e-10), np.full(n, 1e-9)]) + (A + A.T) / 2
    return Prediction(free, C, C * (0.5 / (0.25 * dt)))


@needs_c
def test_newton_solves_agree_on_both_paths_and_reuse_is_checked(tables):
    """The compiled Newton (analytic Jacobian at every iterate) converges from a cold start
    (every load 70 kN, 4 wheelsets on a coupled rail model) in a few iterations, where the
    numpy chord method (derivatives frozen at the start) needs a warm start: measured over 8
    random cases 5-7 iterations, the chord within 40 in 2 of them. From the compiled answer
    moved by 1 % both give the same loads within the tolerance; the exchange reuses the
    converged forces only where the reported response is the prediction at them."""
    table = tables["S1002/UIC60"]
    compiled = WheelRailContact(table, V, MU)
    numpy_law = WheelRailContact(table, V, MU, compiled=False)
    assert numpy_law.kernel is None
    for seed in range(3):
        rng = np.random.default_rng(seed)
        n = 4
        ws, _, irr = _case(compiled, rng, rng.uniform(-3e-3, 3e-3, n), np.full(n, 1e-4))
        pred = _prediction(rng, n)
        roll, vroll, e = rng.uniform(-1e-5, 1e-5, (n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        X0 = np.zeros((2, n, 2))
        X0[0] = 70e3
        a, b = ContactSolver(), ContactSolver()
        fa = a.solve(compiled, ws, irr, pred, X0, roll, vroll, e)
        assert a.iterations <= 10
        fb = b.solve(numpy_law, ws, irr, pred, 1.01 * np.stack(fa.rail_load), roll, vroll, e)
        # each answer within tol (1e-3 N) of the exact one, up to the law's gain on the
        # residual left (of the same order): together well within 5e-3 N
        assert np.abs(np.stack(fa.rail_load) - np.stack(fb.rail_load)).max() < 5e-3
        assert fa.Q.min() > 1e4
    X = np.stack(fa.rail_load)
    # the response the track would report to those loads: the prediction there
    rails = pred.rails(X[0], X[1], roll, vroll, e)
    assert a.reusable(rails) is fa
    assert a.reusable(rails) is None  # once per solve
    # re-evaluating there gives the same forces within the Newton tolerance
    again = compiled.evaluate(ws, rails, irr)
    assert np.abs(again.Q - fa.Q).max() < 1e-3 and np.abs(again.Y - fa.Y).max() < 1e-3
    # a response off the prediction, or a rail roll that moves a loaded point, is evaluated
    for moved in (dict(z=rails.z + 10 * REUSE_POSITION), dict(vy=rails.vy + 1e-8),
                  dict(roll=roll + 1e-8), dict(e=e + 1e-6)):
        a.solve(compiled, ws, irr, pred, X0, roll, vroll, e)
        assert a.reusable(Rails(**{**rails.__dict__, **moved})) is None, moved
        # the exchange's forces there: the law evaluated at the moved response
        moved_rails = Rails(**{**rails.__dict__, **moved})
        a.solve(compiled, ws, irr, pred, X0, roll, vroll, e)
        _assert_same(a.forces_at(ws, irr, moved_rails),
                     compiled.evaluate_numpy(ws, moved_rails, irr))
    solved = a.solve(compiled, ws, irr, pred, X0, roll, vroll, e)
    assert a.forces_at(ws, irr, rails) is solved  # reused at the prediction


@needs_c
def test_range_errors_are_the_same_on_both_paths(tables):
    table = tables["cone"]
    law = WheelRailContact(table, V, MU, labels=["car1.wheelset[1]", "car1.wheelset[2]"])
    ws = Wheelsets.at_rest(2, y=np.array([0.0, -0.0071]), z=np.array([8e-5, 8e-5]))
    messages = []
    for evaluate in (law.evaluate, law.evaluate_numpy):
        with pytest.raises(ContactRangeError) as err:
            evaluate(ws, Rails.rigid(2), RailIrregularity.none(2))
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "car1.wheelset[2], left wheel" in messages[0] and "-7.1 mm" in messages[0]
    # and from the solver's flat entry point (a NaN shift is outside the table too)
    flat = law.flat(ws, RailIrregularity.none(2), 0.0, 0.0, 0.0)
    resp = Rails.rigid(2).flat()
    resp[2:4] = np.nan  # the left rail's y: both wheelsets' shifts NaN on the left
    with pytest.raises(ContactRangeError, match=r"car1.wheelset\[1\], left wheel.*nan mm"):
        flat(resp)


def _fake_run(table, compiled: bool, reuse: bool = True, T=0.03, dt=1e-4):
    """Q, Y per step of the fakes' 2-wheelset exact run (tests/fakes3d.py), and per step
    whether the exchange reused the solve's forces."""
    from cosim import coupling3d
    from cosim.execution import Limits, run_loop
    from cosim.execution3d import check_state3d, initialize3d
    from fakes3d import FakeSystem3D, FakeTrack3D, FakeVehicle3D

    def irr(x, s):
        s = np.asarray(s)[:, None] * np.ones(2)
        eta = 0.5 * (1 - np.cos(2 * np.pi * s / 4.0)) * np.array([0.4e-3, 0.2e-3])
        return eta, 1e-3 * 0.5 * (1 - np.cos(2 * np.pi * s / 6.0))

    speed = 50.0
    system = FakeSystem3D(FakeVehicle3D(2, V=speed), FakeTrack3D(2), dt)
    law = WheelRailContact(table, speed, MU, compiled=compiled)
    io = coupling3d.Interaction3D(system, law, irr, speed, np.zeros(2))
    scheme = coupling3d.make_scheme3d("exact")
    reused = []
    original = scheme.solver.reusable

    def reusable(rails):
        f = original(rails) if reuse else None
        reused.append(f is not None)
        return f
    scheme.solver.reusable = reusable
    out = []

    class Keep:
        def observe(self, n, t, ex, iterations=1):
            out.append((ex.forces.Q.copy(), ex.forces.Y.copy()))
    now = initialize3d(io, static=True)
    run_loop(io, scheme, now, dt, int(round(T / dt)), [Keep()], Limits(2e6, 0.05),
             check=check_state3d)
    Q, Y = (np.array(v) for v in zip(*out))
    return Q, Y, reused


@needs_c
def test_whole_fake_run_is_the_same_compiled_and_numpy_with_and_without_reuse(tables):
    """Exact scheme on the fakes (cones, 1 mm alignment and vertical waves): the compiled path
    (Newton, analytic Jacobian, exchange reuse) against the numpy path (chord, finite
    differences, law at every exchange). Each step's loads are converged to 1e-3 N: the runs
    agree within 1e-2 N (measured 6e-5 N; with and without the reuse 1e-5 N)."""
    table = tables["cone"]
    Qc, Yc, reused = _fake_run(table, compiled=True)
    Qn, Yn, _ = _fake_run(table, compiled=False, reuse=False)
    assert np.abs(Qc - Qn).max() <= 1e-2 and np.abs(Yc - Yn).max() <= 1e-2
    assert len(reused) > 100 and all(reused)  # the fake's response is its prediction (roll 0)
    Qr, Yr, none = _fake_run(table, compiled=True, reuse=False)
    assert not any(none)
    assert np.abs(Qc - Qr).max() <= 1e-2 and np.abs(Yc - Yr).max() <= 1e-2
    assert np.abs(Qc).min() > 1e4


@needs_c
@pytest.mark.slow
def test_whole_3d_run_through_the_fmus_is_the_same_on_both_paths(tmp_path):
    """The default scenario in 3D (S1002/UIC60, 350 km/h) over 1.5 m: the master's compiled
    law against its numpy law (the FMUs the same): Q, Y within 1e-2 N (the Newton tolerance
    1e-3 N per step, not amplified by the damped run; measured 1.4e-4 N in Q, 2.9e-3 N in Y)."""
    from cosim.master import prepare, run_scenario

    runs = []
    for compiled in (True, False):
        plan = prepare(None, {"simulation": {"model": "3d", "distance": 1.5},
                              "output": {"plots": False, "hdf5": False}})
        if not compiled:
            plan.law.kernel = None
        rec = run_scenario(plan, tmp_path / str(compiled), write=False).recorder
        runs.append({f"{i}.{s}.{q}": rec.channel(f"car1.wheel[{i}].{s}.{q}")
                     for i in range(1, 5) for s in ("left", "right") for q in ("Q", "Y")})
    for key, value in runs[0].items():
        assert np.abs(value - runs[1][key]).max() <= 1e-2, key
        assert len(value) > 100


@pytest.mark.slow
def test_numpy_fallback_when_kernels_are_off(tables):
    """TTI_KERNELS=numpy: no kernel, the numpy law answers (compared with this process's law)."""
    code = ("import numpy as np, pickle, sys\n"
            "from cosim.contact3d import WheelRailContact, Rails, RailIrregularity, Wheelsets\n"
            "from cosim.wheelrail.geometry import WheelRailPair, contact_table\n"
            "from cosim.wheelrail.profiles import s1002, uic60\n"
            "t = contact_table(WheelRailPair(s1002(), uic60()), y_max=0.008, step=1e-4)\n"
            "law = WheelRailContact(t, 97.0, 0.3)\n"
            "assert law.kernel is None and law.flat(None, None, 0, 0, 0) is None\n"
            "dz = law.compression(np.full((1, 2), 76e3))[:, 0]\n"
            "f = law.evaluate(Wheelsets.at_rest(1, y=2e-3, z=dz), Rails.rigid(1), RailIrregularity.none(1))\n"
            "print(repr(f.Q.tolist()))\n")
    env = {**os.environ, "TTI_KERNELS": "numpy"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    Q = np.array(eval(out.stdout.strip()))
    law = WheelRailContact(tables["S1002/UIC60"], V, MU)
    dz = law.compression(np.full((1, 2), 76e3))[:, 0]
    ref = law.evaluate(Wheelsets.at_rest(1, y=2e-3, z=dz), Rails.rigid(1), RailIrregularity.none(1))
    assert Q == pytest.approx(ref.Q, rel=1e-9)


@needs_c
def test_a_compiled_law_pickles(tables):
    """A law travels to another process (a sweep's worker, a deep copy) with its kernel."""
    import pickle

    law = WheelRailContact(tables["cone"], V, MU)
    copy = pickle.loads(pickle.dumps(law))
    assert copy.kernel is not None and copy.kernel is not law.kernel
    rng = np.random.default_rng(2)
    ws, rails, irr = _case(law, rng, rng.uniform(-3e-3, 3e-3, 3), np.full(3, 6e-5))
    _assert_same(copy.evaluate(ws, rails, irr), law.evaluate(ws, rails, irr))
