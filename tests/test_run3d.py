"""The 3D run's plumbing: contract-v2 names (system3d), recorder, summary, plots, plan checks.

The plumbing tests use in-process fakes behind the contract names (tests/fakes3d.py); the last
ones run the vehicle3d and track3d FMUs (reduction to 2D, the 3d_random example, a flange climb).
"""
import json

import numpy as np
import pytest

from cosim.contact3d import WheelRailContact
from cosim.coupling3d import Interaction3D, make_scheme3d
from cosim.execution import Limits, run_loop
from cosim.execution3d import check_state3d, initialize3d
from cosim.master3d import Plan3D, force_law, irregularity3d
from cosim.scenario import check_scenario, load_scenario
from cosim.system3d import Car3D, Recorder3D, System3D, Track3D
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.profiles import arc_rail, conical_wheel
from fakes3d import (FakeSystem3D, FakeTrack3D, FakeTrackSlave, FakeVehicle3D,
                     FakeVehicleSlave)

V, DT = 50.0, 1e-4


@pytest.fixture(scope="module")
def law():
    pair = WheelRailPair(conical_wheel(0.025), arc_rail(0.3), r0=0.46, flange_back_spacing=1.36,
                         gauge=1.5, gauge_depth=None, cant=0.0)
    return WheelRailContact(contact_table(pair, y_max=0.006, step=1e-4), V, 0.3)


def irr(x, s):
    s = np.asarray(s)[:, None] * np.ones(2)
    eta = 0.5 * (1 - np.cos(2 * np.pi * s / 4.0)) * np.array([0.4e-3, 0.2e-3])
    return eta, 0.5e-3 * (1 - np.cos(2 * np.pi * s / 6.0))


def _run(system, law, n_steps, observers=()):
    io = Interaction3D(system, law, irr, V, np.zeros(4))
    now = initialize3d(io, static=True)
    Q = []

    class Keep:  # (run_loop observes the start itself: n_steps + 1 points)
        def observe(self, n, t, ex, iterations=1):
            Q.append(ex.forces.Q.copy())
    run_loop(io, make_scheme3d("exact"), now, DT, n_steps, [Keep(), *observers], Limits(),
             check=check_state3d)
    return np.asarray(Q)


def _system3d():
    car = Car3D("car1", FakeVehicleSlave(FakeVehicle3D(4, V=V), DT), np.arange(4))
    return System3D([car], Track3D(FakeTrackSlave(FakeTrack3D(4), DT), 4))


@pytest.mark.slow
def test_contract_names_carry_the_same_numbers_as_the_direct_fakes(law):
    direct = _run(FakeSystem3D(FakeVehicle3D(4, V=V), FakeTrack3D(4), DT), law, 150)
    named = _run(_system3d(), law, 150)
    # same arithmetic, only the FMU variable plumbing differs: equal to round-off
    assert np.abs(named - direct).max() < 1e-6
    assert np.ptp(direct) > 500  # the irregularity loads the wheels


@pytest.mark.slow
def test_recorder_summary_and_plots(law, tmp_path):
    from cosim.plots3d import PLOTS_3D, write_plots3d
    from cosim.summary3d import summarize3d

    system = _system3d()
    n = 600
    rec = Recorder3D(system, n + 1)
    _run(system, law, n, [rec])
    assert rec.count == n + 1
    # the plan's memory bound (limits.recorder_bytes with the 3D channels per wheel) covers the
    # rows the recorder holds; with 4 wheelsets and no monitors the bound's only slack is the
    # per-car allowance of 16 body channels (6 recorded): within 1.3x
    from cosim.limits import recorder_bytes
    from cosim.system3d import RECORD_CHANNELS_PER_WHEEL_3D
    bound = recorder_bytes(n + 1, 8, 1, 0, per_wheel=RECORD_CHANNELS_PER_WHEEL_3D)
    assert rec.rows.nbytes <= bound <= 1.3 * rec.rows.nbytes
    sc = check_scenario({"simulation": {"model": "3d"}})
    fmu = tmp_path / "fake.fmu"
    fmu.write_bytes(b"x")
    plan = Plan3D(sc, fmu, fmu, 4, 20.0, n, n * DT, law, irr, 0.46)
    static = {f"car1.wheel[{i}].{s}": 70e3 for i in range(1, 5) for s in ("left", "right")}
    scheme = make_scheme3d("exact")
    summary = summarize3d(plan, rec, scheme, static, 1.0, True, None)
    w = summary["wheels"]["car1.wheel[1].left"]
    for key in ("static_load_N", "max_force_N", "min_force_N", "max_load_reduction_rate",
                "percentiles_N", "max_lateral_force_N", "max_derailment_coefficient"):
        assert key in w
    Q = rec.channel("car1.wheel[1].left.Q")
    Y = rec.channel("car1.wheel[1].left.Y")
    mask = rec.channel("car1.wheelset[1].x") >= summary["evaluation"]["x0_m"] - 1e-9
    assert w["max_force_N"] == pytest.approx(Q[mask].max(), rel=1e-12)
    assert w["max_lateral_force_N"] == pytest.approx(np.abs(Y[mask]).max(), rel=1e-12)
    assert w["max_load_reduction_rate"] == pytest.approx((70e3 - Q[mask].min()) / 70e3, rel=1e-12)
    # Y/Q outward positive: the left wheel's outward is −y
    YQ = rec.channel("car1.wheel[1].left.YQ")
    assert YQ == pytest.approx(-Y / Q, rel=1e-12)
    assert set(summary["wheelsets"]) == {f"car1.wheelset[{i}]" for i in range(1, 5)}
    assert summary["max_derailment_coefficient"] == max(v["max_derailment_coefficient"]
                                                        for v in summary["wheels"].values())
    json.dumps(summary, default=str)
    files = write_plots3d(tmp_path, rec, summary)
    assert sorted(p.name for p in files) == sorted(PLOTS_3D)


# --- the recorder reads the bodies and monitors along with the coupling's outputs --------------
MONITORS = [f"monitor[1].{side}.rail.{q}" for side in ("left", "right") for q in ("z", "y")]


class MonitoredTrackSlave(FakeTrackSlave):
    """FakeTrackSlave with one monitor point: the rails at contact slot 1."""

    def __init__(self, track, dt):
        super().__init__(track, dt)
        for name in MONITORS:
            s, q = (0 if ".left." in name else 1), name[-1]
            self.getters[name] = lambda s=s, q=q: getattr(self.tr.response(), q)[0, s]


@pytest.mark.parametrize("every", [1, 3])
def test_recorded_outputs_are_read_along_once_per_recorded_step(law, every):
    vehicle = FakeVehicleSlave(FakeVehicle3D(4, V=V), DT)
    track = MonitoredTrackSlave(FakeTrack3D(4), DT)
    system = System3D([Car3D("car1", vehicle, np.arange(4))], Track3D(track, 4, MONITORS))
    io = Interaction3D(system, law, irr, V, np.zeros(4))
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


def test_2d_irregularity_runs_in_3d_on_both_rails():
    sc = load_scenario(None, {"simulation": {"model": "3d"}})  # the default (2D) scenario
    problems, warnings = [], []
    f = irregularity3d(sc, 4, (10.0, 150.0), 0.46, warnings, problems)
    assert problems == []
    x = np.linspace(40, 60, 4)
    eta, lat = f(x, x - 40)
    assert np.array_equal(eta[:, 0], eta[:, 1]) and np.abs(eta).max() > 0
    assert not lat.any()


def test_profiles_that_do_not_cover_the_table_range_are_reported():
    sc = check_scenario({"simulation": {"model": "3d"},
                         "wheelrail": {"wheel": "cone", "conicity": 0.025, "rail": "arc",
                                       "crown_radius": 0.3, "table_range": 0.05, "cant": 0.0}})
    problems = []
    assert force_law(sc, 0.46, problems) is None
    assert len(problems) == 1 and "wheelrail" in problems[0] and "table_range" in problems[0]


def test_bad_3d_input_is_reported_at_once():
    from cosim.errors import ScenarioError

    with pytest.raises(ScenarioError) as err:
        check_scenario({"simulation": {"model": "3d", "scheme": "gauss-seidel"},
                        "wheelrail": {"mu": -0.1, "wheel": "cone"}})
    text = str(err.value)
    assert "wheelrail.mu = -0.1: must be > 0" in text
    assert "wheelrail.conicity: needed for wheel = 'cone'" in text
    assert "simulation.scheme = 'gauss-seidel'" in text


def _has_3d_fmus() -> bool:
    from cosim.build import SOURCE_DIRS

    return "vehicle3d" in SOURCE_DIRS and "track3d" in SOURCE_DIRS


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
@pytest.mark.slow
def test_example_3d_random_gives_the_3d_summary_and_plots(tmp_path):
    from pathlib import Path

    from cosim.master import prepare, run_scenario

    example = Path(__file__).resolve().parents[1] / "examples" / "3d_random.toml"
    plan = prepare(example, {"simulation": {"distance": 8.0}})  # shortened: 0.08 s
    out = run_scenario(plan, tmp_path, write=True)
    assert out.error is None
    s = json.loads((tmp_path / "summary.json").read_text())
    for i in range(1, 5):
        for side in ("left", "right"):
            w = s["wheels"][f"car1.wheel[{i}].{side}"]
            # a loaded wheel near its static load; lateral forces of a few kN on a random track
            assert 0.5 < w["max_force_N"] / w["static_load_N"] < 2.0
            assert 0 < w["max_lateral_force_N"] < 0.5 * w["static_load_N"]
            assert w["max_derailment_coefficient"] < 0.8
    assert (tmp_path / "plots" / "wheel_forces_3d.png").is_file()


def test_lateral_track_problems_are_named_as_scenario_keys():
    from cosim.master3d import _lateral_key

    assert _lateral_key("track.parameters: the track FMU refused them: FMU instance 'track-check': "
                        "[error] exit_initialization_mode: lateral.rail.I = -1.0: must be a "
                        "finite number > 0") == 'track.lateral."rail.I" = -1.0: must be a finite number > 0'
    assert _lateral_key("track.parameters.lateral.bogus: the FMU has no variable of that name") == \
        "track.lateral.bogus: the FMU has no variable of that name"
    assert _lateral_key("track.length = 3: x") == "track.length = 3: x"


# 1:40 cones on R300 arc rails canted 1:40: one contact point per wheel, on the head's
# centreline, at δ = atan(1/40) (the reduction to 2D)
CONE = {"wheel": "cone", "conicity": 0.025, "rail": "arc", "crown_radius": 0.3,
        "cant": 0.025, "gauge": 1.5, "table_range": 0.006}


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
@pytest.mark.slow
def test_3d_run_reduces_to_the_2d_run_with_the_same_vertical_irregularity_on_both_rails(tmp_path):
    """The issue's reduction test through the FMUs: the default scenario (random vertical
    profile + weld at 350 km/h), in 3D with 1:40 cones on R300 arc rails canted 1:40 (one
    contact point per wheel, on the head's centreline, at δ = atan(1/40)), in 2D with the
    Hertz constant of that point. Measured: 0.06 % (upright rails, the contact 7.5 mm on the
    gauge side: 0.65 %, the rail's roll under F·e; a 1:500 cone upright: 0.004 %)."""
    from cosim.master import prepare, run_scenario

    short = {"distance": 4.0}
    p3 = prepare(None, {"simulation": {**short, "model": "3d"}, "wheelrail": CONE,
                        "output": {"plots": False, "hdf5": False}})
    P = 76027.5  # N: CRH3's static wheel load (the same in 2D and 3D)
    G = p3.law.equivalent_G(P)
    p2 = prepare(None, {"simulation": short, "contact": {"G": G},
                        "output": {"plots": False, "hdf5": False}})
    r3 = run_scenario(p3, tmp_path / "3d", write=False).recorder
    r2 = run_scenario(p2, tmp_path / "2d", write=False).recorder
    for i in range(1, 5):
        F2 = r2.channel(f"car1.wheel[{i}].F")
        for side in ("left", "right"):
            Q = r3.channel(f"car1.wheel[{i}].{side}.Q")
            # within 0.5 %: the creep forces' vertical parts, the rails' spreading and roll
            # under N sin δ are the 3D model's own (measured 0.06 %)
            assert np.abs(Q / F2 - 1).max() < 5e-3
        for q in ("y", "roll", "yaw"):
            assert np.abs(r3.channel(f"car1.wheelset[{i}].{q}")).max() < 1e-9


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
@pytest.mark.slow
def test_flange_climb_stops_the_run_and_keeps_the_results(tmp_path):
    from cosim.master import prepare, run_scenario

    plan = prepare(None, {"simulation": {"model": "3d", "distance": 10.0},
                          "wheelrail": {"table_range": 0.008},
                          "irregularity": {"harmonic": [{"component": "alignment", "wavelength": 5.0,
                                                         "amplitude": 0.03}]},
                          "output": {"plots": False}})
    out = run_scenario(plan, tmp_path, write=True)
    assert out.error is not None
    text = str(out.error)
    # time, wheelset and side, the quantity and the table's range are named
    assert "t = " in text and "wheelset[" in text and " wheel: lateral shift on the rail" in text
    assert "outside the contact table [-8, 8] mm" in text
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["completed"] is False and s["error"] == text
    rows = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(rows) > 10  # what ran up to the stop is written


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
def test_a_lateral_parameter_given_twice_is_checked_as_it_is_run():
    """track.lateral."rail.I" wins over track.parameters."lateral.rail.I" in the plan's probe as
    in the run (the probe used to check the other one): the bad value is not used, so not
    refused, and the warning names both keys and the value used."""
    from cosim.master import prepare

    plan = prepare(None, {"simulation": {"model": "3d", "distance": 1.0},
                          "track": {"parameters": {"lateral.rail.I": -1.0},
                                    "lateral": {"rail.I": 5e-6}}})
    assert [w for w in plan.warnings if "both given" in w] == [
        'track.parameters."lateral.rail.I" and track.lateral."rail.I" both given: '
        "track.lateral's 5e-06 is used"]


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
@pytest.mark.slow
def test_2d_study_with_crh2_and_contact_G_gives_the_2d_wheel_forces_in_3d(tmp_path):
    """Issue 17, item 2: a 2D study (the CRH2 car, its primary stiffness under the 2D name,
    [contact] G, the default random profile + weld) run with simulation.model = "3d" and the
    single-point pair CONE gives the 2D wheel forces on both sides. Measured: 0.075 %. (With the
    default S1002/UIC60 pair the centred wheel has a second point 8.5 µm off, and both carry:
    4.4 %, docs/3d.md.)"""
    from contextlib import ExitStack

    from cosim.master import prepare, run_scenario
    from cosim.master3d import instantiate3d

    study = {"train": {"vehicle": "CRH2", "parameters": {"primary.stiffness": 1.0e6}},
             "contact": {"G": 5.0e-8}, "simulation": {"distance": 4.0},
             "output": {"plots": False, "hdf5": False}}
    p2 = prepare(None, study)
    p3 = prepare(None, {**study, "simulation": {**study["simulation"], "model": "3d"},
                        "wheelrail": CONE})
    assert p3.law.G == 5.0e-8 and p3.wheel_radius == 0.43  # CRH2's wheel: the table's r0
    with ExitStack() as stack:  # the 2D name reached the 3D car as its vertical value
        car = instantiate3d(p3, stack).cars[0]
        assert car.slave.get_real(["primary.stiffness_z", "primary.stiffness_y"]) == \
            pytest.approx([1.0e6, 7.40e6], rel=0)
    out3 = run_scenario(p3, tmp_path / "3d", write=False)
    r2 = run_scenario(p2, tmp_path / "2d", write=False).recorder
    r3 = out3.recorder
    assert out3.error is None
    for i in range(1, 5):
        F2 = r2.channel(f"car1.wheel[{i}].F")
        assert np.ptp(F2) > 0.5 * F2.mean()  # the weld and the profile load the wheels
        for side in ("left", "right"):
            Q = r3.channel(f"car1.wheel[{i}].{side}.Q")
            # within 0.5 %: what stays the 3D model's own is the contact angle (N cos δ, the
            # normal δ_n = cos δ Δz: G_2D = G cos^{-5/3} δ, 5.2e-4), the creep forces' vertical
            # parts and the rails' spreading and roll (measured 0.075 %)
            assert np.abs(Q / F2 - 1).max() < 5e-3
        assert np.abs(r3.channel(f"car1.wheelset[{i}].y")).max() < 1e-9  # symmetric: centred
    notes = out3.summary["notes"]
    assert len(notes) == 1 and notes[0].startswith("contact.G: G = 5e-08 m/N^(2/3) is the "
                                                   "normal contact stiffness of every")
    assert out3.summary["resolved_scenario"]["derived"]["contact_G"] == 5.0e-8


@pytest.mark.skipif(not _has_3d_fmus(), reason="the vehicle3d and track3d FMUs are not merged yet")
def test_a_vertical_value_given_under_both_names_differently_is_refused_naming_both():
    from cosim.errors import ScenarioError
    from cosim.master import prepare

    with pytest.raises(ScenarioError) as err:
        prepare(None, {"simulation": {"model": "3d", "distance": 1.0},
                       "train": {"parameters": {"secondary.stiffness": 3e5,
                                                "secondary.stiffness_z": 4e5}}})
    assert "train.parameters.secondary.stiffness = 300000.0 and train.parameters." \
        "secondary.stiffness_z = 400000.0: the same value given twice, differently" in str(err.value)
