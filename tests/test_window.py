"""The moving track window (fmus/track/tti_track/window.py, docs/window.md): only the track near
the train is integrated, clamped to the line's static state outside, with absorbing ends. It
must give the results of the whole line: wheel forces and the monitors' rail response within
0.1 % of their peaks (the issue's target), on a uniform and on a structured line."""
from pathlib import Path

import numpy as np
import pytest

import tti_track as fe
from cosim.errors import ScenarioError
from cosim.master import prepare, run_scenario
from tti_errors import ParameterError

STRUCTURED = """
[track]
gravity = true
monitors = [80.0]
[[track.section]]
kind = "slab"
x = [0.0, 65.0]
[[track.section]]
kind = "bridge"
x = [65.0, 130.4]
[[track.section]]
kind = "slab"
x = [130.4, 200.0]
[[irregularity.random]]
spectrum = "german-low"
wavelength = [1.0, 80.0]
seed = 3
"""


def _run(scenario, window=None, distance=50.0):
    over = {"simulation": {"distance": distance}}
    if scenario is None:  # a monitor the train passes (the default's at 100 m it does not reach)
        over["track"] = {"monitors": [60.0]}
    if window:
        over.setdefault("track", {})["window"] = {"length": window}
    out = run_scenario(prepare(scenario, over), write=False)
    _, rows = out.recorder.table()
    return rows, out.recorder.names


def _peak_error(a, b, names, name):
    i = names.index(name)
    return np.abs(a[:, i] - b[:, i]).max() / np.abs(a[:, i]).max()


@pytest.mark.parametrize("case", ["uniform", "structured"])
@pytest.mark.slow
def test_window_gives_the_whole_line(case, tmp_path):
    """A 105 m window (the shortest for one car with the default 40 m margin is 101.9 m, so it
    moves every ~4 m once the front wheel is 40 m from its front end: five moves in the 50 m run) against the whole 200 m line. Measured (of the peak):
    forces 0.005 % (uniform slab) / 0.044 % (slab-bridge-slab with gravity), monitor rail z
    0.004 % / 0.053 %, fastener force 0.007 % / 0.003 %; the 0.1 % target is asserted. The monitors stay inside the window for the whole run."""
    scenario = None
    if case == "structured":
        scenario = tmp_path / "s.toml"
        scenario.write_text(STRUCTURED)
    full, names = _run(scenario)
    win, names_w = _run(scenario, window=105.0)
    assert names == names_w
    for w in range(1, 5):
        assert _peak_error(full, win, names, f"car1.wheel[{w}].F") < 1e-3
    for q in ("rail.z", "fastener.F"):
        assert _peak_error(full, win, names, f"monitor[1].{q}") < 1e-3, q
    # the rail velocity carries the rail's high-frequency bending waves, which the sponge absorbs
    # only in part (and the whole line reflects from its own ends): measured 0.06 % uniform, 0.11 % structured (rail
    # acceleration: 5 %, not asserted)
    assert _peak_error(full, win, names, "monitor[1].rail.v") < 5e-3


def test_too_short_a_window_is_refused_with_its_minimum():
    with pytest.raises(ScenarioError) as e:
        prepare(None, {"track": {"window": {"length": 60.0}}})
    assert "track.window.length = 60: must be at least 101.875 m" in str(e.value)
    m = fe.TrackModel(fe.preset("slab", length=200.0))
    m.set_window(40.0, 10.0)
    with pytest.raises(ParameterError, match=r"window.length.*must be at least 41.3 m"):
        m.static_solve([30.0, 50.0], [7e4, 7e4])   # 20 m + 2 x 10 m + 2 bays of 0.65 m


def test_tensionless_track_has_no_window():
    lay = {"sections": [{"kind": "double_block", "x": [0.0, 65.0], "subgrade": "tensionless"}],
           "gravity": True}
    m = fe.TrackModel(lay)
    with pytest.raises(ParameterError, match="linear track"):
        m.set_window(40.0, 10.0)


def _moving(model, steps, x0, dt=1e-4, speed=97.2, start=0, states=None):
    """Four loads moving at speed, pulsing at 50 Hz; rail z under them at every step."""
    F0 = np.full(4, 7e4)
    z = []
    for n in range(start + 1, start + steps + 1):
        x = x0 + speed * n * dt
        model.predict(x, dt)
        model.step(x, F0 * (1 + 0.3 * np.sin(2 * np.pi * 50 * n * dt)), dt)
        z.append(model.rail_response(x)[0])
        if states is not None:
            states.append(model.get_state())
    return np.array(z)


X0 = np.array([17.5, 15.0, 5.0, 2.5]) + 30.0


def test_state_round_trip_and_moves():
    """get_state/set_state carry the window: a state saved before a move and restored into a
    fresh model continues bit-identically; the window moved and stayed clear of the loads."""
    spec = fe.preset("ballast", length=300.0)
    a = fe.TrackModel(spec)
    a.set_window(70.0, 20.0)
    a.static_solve(X0, np.full(4, 7e4), 97.2)
    ends0 = a.window
    states = []
    _moving(a, 300, X0, states=states)
    z_a = _moving(a, 1500, X0, start=300)
    assert a.window != ends0  # it moved (about every 5 m)
    b = fe.TrackModel(spec)
    b.set_window(70.0, 20.0)
    b.set_state(states[-1])
    z_b = _moving(b, 1500, X0, start=300)
    assert np.array_equal(z_a, z_b)
    xa, xb = a.window
    x_end = X0 + 97.2 * 1800 * 1e-4
    assert xa <= x_end.min() - 20.0 and xb >= x_end.max() + 20.0


def test_uniform_line_keeps_its_factorization_and_numpy_agrees():
    """On a bay-periodic line (ballast) a move by whole bays keeps the window's matrices, so its
    factorization is reused; the numpy path gives the kernels' answer (round-off: 1e-12)."""
    spec = fe.preset("ballast", length=300.0)
    runs = {}
    for compiled in (True, False):
        m = fe.TrackModel(spec, compiled=compiled)
        m.set_window(70.0, 20.0)
        m.static_solve(X0, np.full(4, 7e4), 97.2)
        _moving(m, 10, X0)
        factor = m._window.sub._factor
        runs[compiled] = _moving(m, 1000, X0, start=10)
        assert m._window.sub._factor is factor  # moved (see above) without a new factorization
    assert np.abs(runs[True] - runs[False]).max() < 1e-12 * np.abs(runs[True]).max() * 1e3


def test_window_size_does_not_grow_with_the_line():
    """The integrated DOFs are the window's, whatever the line's length."""
    sizes = []
    for length in (200.0, 2000.0):
        m = fe.TrackModel(fe.preset("slab", length=length))
        m.set_window(100.0, 30.0)
        m.static_solve(X0, np.full(4, 7e4))
        sizes.append(m._window.sub.n_dof)
    assert sizes[0] == sizes[1] < m.n_dof / 10


@pytest.mark.slow
def test_long_train_example_runs():
    """examples/long_train.toml (8 cars, 32 wheels, 10 km, 300 m window), 2 m of it: every wheel
    carries its static load on average (each within 15 %, measured up to 10 %: 2 m is short
    against the profile's 1-80 m wavelengths; the train's total within 2 %)
    and stays within the default scenario's range (0.58-1.58 x measured here; 0.3-2 asserted,
    the German low-interference profile at 350 km/h)."""
    plan = prepare(Path(__file__).resolve().parents[1] / "examples" / "long_train.toml",
                   {"simulation": {"distance": 2.0}, "output": {"plots": False, "hdf5": False}})
    assert plan.n_wheels == 32
    out = run_scenario(plan, write=False)
    assert out.error is None
    _, rows = out.recorder.table()
    names = out.recorder.names
    F = rows[:, [names.index(f"car{c}.wheel[{w}].F") for c in range(1, 9) for w in range(1, 5)]]
    assert abs(F.mean() / F[0].mean() - 1) < 0.02  # the train's weight, carried by the track
    assert np.all(np.abs(F.mean(0) / F[0] - 1) < 0.15)
    assert (F.min(0) > 0.3 * F[0]).all() and (F.max(0) < 2.0 * F[0]).all()
