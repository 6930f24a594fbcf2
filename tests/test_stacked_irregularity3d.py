"""The irregularity and its rates in one stacked call (Interaction3D.irregularity with the
3D plan's irregularity, master3d.irregularity3d): a speed-up of the same arithmetic, so the
tests compare bit for bit with three separate calls."""
import numpy as np
import pytest

from cosim.coupling3d import Interaction3D
from cosim.master3d import _faded_lateral, irregularity3d
from cosim.scenario import load_scenario

V, DT = 50.0, 1e-4
RANDOM = {"random": [{"spectrum": "chinese-ballastless", "seed": 1, "wavelength": [2.0, 100.0],
                      "components": ["vertical", "alignment", "cross_level", "gauge"]}]}
FLAT = {"wheel_flat": [{"wheel": 2, "length": 0.05, "shape": "fresh"}]}


def _set_of(sc, n):
    """The scenario's 3D irregularity callable (and its problems, none expected)."""
    problems, warnings = [], []
    f = irregularity3d(sc, n, (10.0, 180.0), 0.46, warnings, problems)
    assert problems == []
    return f


def _three_calls(irr, x0, V, h, x):
    """The irregularity and its central-difference rates from three separate calls per
    position set, with the set's own at_wheels per call (the computation before stacking)."""
    def call(x, s):
        r = irr.at_wheels(x, s)
        return np.column_stack([r.eta_left, r.eta_right]), np.column_stack([r.y_left, r.y_right])
    s = x - x0
    eta, lat = call(x, s)
    ep, lp = call(x + h, s + h)
    em, lm = call(x - h, s - h)
    return eta, lat, V / (2 * h) * (ep - em), V / (2 * h) * (lp - lm)


@pytest.mark.parametrize("irregularity", [{}, RANDOM, FLAT])
def test_stacked_irregularity_is_the_three_calls_bit_for_bit(irregularity):
    from cosim.irregularity import irregularity_from_spec

    sc = load_scenario(None, {"simulation": {"model": "3d"}, "irregularity": irregularity}
                       if irregularity else {"simulation": {"model": "3d"}})
    n = 8
    x0 = np.linspace(40.0, 20.0, n)
    problems = []
    irr = irregularity_from_spec(sc.irregularity_spec, problems, track_range=(0.0, 200.0),
                                 wheel_radius=0.46, n_wheels=n, base_dir=sc.base_dir,
                                 run_range=(10.0, 180.0), limits=sc.limits, warnings=[],
                                 step_travel=V * DT, model="3d")
    io = Interaction3D(None, None, _set_of(sc, n), V, x0)
    rng = np.random.default_rng(1)
    for travel in rng.uniform(0.0, 140.0, 200):
        got = io.irregularity(x0 + travel)
        want = _three_calls(irr, x0, V, io.h, x0 + travel)
        for name, w in zip(("eta", "lat", "eta_rate", "lat_rate"), want):
            assert np.array_equal(getattr(got, name), w), name  # same arithmetic: exact


def test_wheel_defects_stay_on_their_wheelset_in_the_stacked_call():
    """The flat on wheelset 2 adds to both its rails and to no other wheelset, in the value
    and in the rates (each of the three copies tells the wheelsets apart by i mod n)."""
    n = 4
    x0 = np.array([37.5, 35.0, 20.0, 17.5])
    base = Interaction3D(None, None, _set_of(load_scenario(None, {"simulation": {"model": "3d"}}), n),
                         V, x0)
    flat = Interaction3D(None, None, _set_of(load_scenario(None, {"simulation": {"model": "3d"},
                                                                  "irregularity": FLAT}), n), V, x0)
    hit = 0
    for travel in np.arange(0.0, 3.0, 2e-3):  # one revolution (2π·0.46 m) and a bit
        a, b = base.irregularity(x0 + travel), flat.irregularity(x0 + travel)
        d, d_rate = b.eta - a.eta, b.eta_rate - a.eta_rate
        assert not np.delete(d, 1, 0).any() and not np.delete(d_rate, 1, 0).any()
        assert d[1, 0] == d[1, 1] and d_rate[1, 0] == d_rate[1, 1]
        hit += d[1, 0] > 0
    assert hit > 0  # the chord (~0.68 mm deep, 50 mm long) was met


def test_faded_lateral_is_exact_once_faded_in():
    """Past the run-in the fade is skipped: the factor there is exactly 1 (no rounding)."""
    def irr(x, s):
        lat = np.column_stack([np.sin(x), np.cos(x)]) * 1e-3
        return lat * 0.0, lat
    f = _faded_lateral(irr, 5.0)
    s = np.array([0.0, 2.5, 5.0, 7.0])
    _, lat = f(s + 10.0, s)
    _, raw = irr(s + 10.0, s)
    assert np.array_equal(lat[2:], raw[2:]) and np.array_equal(lat[1], 0.5 * raw[1])
    assert not lat[0].any()
    _, late = f(s + 10.0, s + 5.0)  # every wheelset faded in
    assert np.array_equal(late, irr(s + 10.0, s + 5.0)[1])
