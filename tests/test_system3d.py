"""The 3D master's per-step glue: the stacked irregularity call and the recorder's reads.

Both are speed-ups of arithmetic that stays the same, so the tests compare bit for bit with
the straightforward computation (three irregularity calls; a fresh read of every recorded
output at the recorded step).
"""
import numpy as np
import pytest

from cosim.contact3d import RailIrregularity, WheelRailContact
from cosim.coupling3d import Interaction3D, make_scheme3d
from cosim.execution import Limits, run_loop
from cosim.execution3d import check_state3d, initialize3d
from cosim.master3d import _faded_lateral, irregularity3d
from cosim.scenario import load_scenario
from cosim.system3d import Car3D, Recorder3D, System3D, Track3D
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.profiles import arc_rail, conical_wheel
from fakes3d import FakeTrack3D, FakeTrackSlave, FakeVehicle3D, FakeVehicleSlave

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


# --- the recorder reads the bodies and monitors along with the coupling's outputs --------------
MONITORS = [f"monitor[1].{side}.rail.{q}" for side in ("left", "right") for q in ("z", "y")]


class MonitoredTrackSlave(FakeTrackSlave):
    """FakeTrackSlave with one monitor point: the rails at contact slot 1."""

    def __init__(self, track, dt):
        super().__init__(track, dt)
        for name in MONITORS:
            s, q = (0 if ".left." in name else 1), name[-1]
            self.getters[name] = lambda s=s, q=q: getattr(self.tr.response(), q)[0, s]


@pytest.fixture(scope="module")
def law():
    pair = WheelRailPair(conical_wheel(0.025), arc_rail(0.3), r0=0.46, flange_back_spacing=1.36,
                         gauge=1.5, gauge_depth=None, cant=0.0)
    return WheelRailContact(contact_table(pair, y_max=0.006, step=1e-4), V, 0.3)


def _irr(x, s):
    s = np.asarray(s)[:, None] * np.ones(2)
    eta = 0.5 * (1 - np.cos(2 * np.pi * s / 4.0)) * np.array([0.4e-3, 0.2e-3])
    return eta, 0.5e-3 * (1 - np.cos(2 * np.pi * s / 6.0))


@pytest.mark.parametrize("every", [1, 3])
def test_recorded_outputs_are_read_along_once_per_recorded_step(law, every):
    vehicle = FakeVehicleSlave(FakeVehicle3D(4, V=V), DT)
    track = MonitoredTrackSlave(FakeTrack3D(4), DT)
    system = System3D([Car3D("car1", vehicle, np.arange(4))], Track3D(track, 4, MONITORS))
    io = Interaction3D(system, law, _irr, V, np.zeros(4))
    now = initialize3d(io, static=True)
    n_steps = 30
    rec = Recorder3D(system, n_steps // every + 1, every)
    fresh = []

    class Fresh:  # after the recorder: what a separate read would give at this point
        def observe(self, n, t, ex, iterations=1):
            if n % every == 0:
                fresh.append(np.concatenate([[vehicle.getters[f"carbody.{b}"]() for b in ("a", "ay")],
                                             [track.getters[m]() for m in MONITORS]]))

    reads = []

    class Reads:  # the gets of each step (the observers read nothing themselves)
        def observe(self, n, t, ex, iterations=1):
            reads.append((n, vehicle.reads[:], track.reads[:]))
            vehicle.reads.clear()
            track.reads.clear()

    vehicle.reads.clear()
    track.reads.clear()
    run_loop(io, make_scheme3d("exact"), now, DT, n_steps, [rec, Fresh(), Reads()], Limits(),
             check=check_state3d)
    assert rec.count == n_steps // every + 1
    cols = [rec.names.index(f"car1.{b}") for b in rec.system.cars[0].body_names] + \
        [rec.names.index(m) for m in MONITORS]
    assert np.array_equal(rec.rows[:rec.count][:, cols], np.array(fresh))  # same values
    bodies, monitors = set(system.cars[0].bodies), set(MONITORS)
    for n, v, t in reads[1:]:
        body_reads = [r for r in v if bodies & set(r)]
        monitor_reads = [r for r in t if monitors & set(r)]
        if n % every == 0:  # one get per instance, along with the pose resp. the rail
            assert len(body_reads) == 1 and len(body_reads[0]) > len(bodies)
            assert len(monitor_reads) == 1 and len(monitor_reads[0]) > len(monitors)
        else:  # an unrecorded step reads no recorded-only output
            assert body_reads == [] and monitor_reads == []
