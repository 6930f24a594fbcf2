"""Every example scenario runs and gives plausible results (some shortened to keep the suite fast)."""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np

from cosim.master import prepare, run_scenario
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(name, tmp_path, **overrides):
    plan = prepare(EXAMPLES / name, overrides)
    out = run_scenario(plan, tmp_path / name, write=True)
    assert out.error is None
    return plan, out


def _has_3d_fmus() -> bool:
    from cosim.build import SOURCE_DIRS

    return "vehicle3d" in SOURCE_DIRS and "track3d" in SOURCE_DIRS


@pytest.mark.slow
def test_examples_are_valid():
    for path in EXAMPLES.glob("*.toml"):
        if path.name.startswith("3d_") and not _has_3d_fmus():  # until the 3D FMUs are merged
            continue
        if path.name != "sweep.toml":  # a sweep file, checked by test_sweep_example_is_valid
            prepare(path)  # raises with every problem listed if an example rots


@pytest.mark.slow
def test_wheel_flat(tmp_path):
    plan, out = run("wheel_flat.toml", tmp_path)
    r = out.recorder
    F, x = r.channel("car1.wheel[1].F"), r.channel("car1.wheel[1].x")
    P = out.summary["wheels"]["car1.wheel[1]"]["static_load_N"]
    # at 200 km/h a 50 mm flat lifts the wheel off the rail: loss of contact is a state
    assert F.min() == 0.0
    # ... and the impact after it is several times the static load (observed 4.3 x)
    assert F.max() > 2.5 * P
    # one impact per revolution: peaks above 2 x static, separated by the circumference
    hits = x[np.flatnonzero(F > 2 * P)]
    starts = hits[np.r_[True, np.diff(hits) > 0.5]]
    R = 0.46  # m, CRH3 wheel radius (fmus/vehicle/tti_vehicle_params.py)
    assert len(starts) == 4  # 12 m of running = 4.15 revolutions, the flat starts at phase pi
    # spacing 2 pi R to 1 %: the impact lands within a few time steps of the same flat position
    np.testing.assert_allclose(np.diff(starts), 2 * np.pi * R, rtol=0.01)
    # the undamaged trailing wheels stay near their static load (within the support-passing ripple)
    F4 = r.channel("car1.wheel[4].F")
    assert np.max(np.abs(F4 / P - 1)) < 0.05


@pytest.mark.slow
def test_ballast_dip(tmp_path):
    _, out = run("ballast_dip.toml", tmp_path, train={"x_start": 45.0},
                 simulation={"distance": 20.0})
    s = out.summary
    P = s["wheels"]["car1.wheel[1]"]["static_load_N"]
    # a 5 mm / 10 m dip at 100 km/h is gentle: a few per cent (observed +2.9 %, -3.6 %)
    assert 1.005 * P < s["max_force_N"] < 1.15 * P
    assert 0.85 * P < s["min_force_N"] < 0.995 * P
    # the sleeper monitor moves with the rail (ballasted track: sleeper displacement ~ rail/2..1)
    r = out.recorder
    assert np.max(r.channel("monitor[1].slab.z")) > 0.1 * np.max(r.channel("monitor[1].rail.z"))


@pytest.mark.slow
def test_three_car_train(tmp_path):
    _, out = run("three_car_train.toml", tmp_path, simulation={"distance": 10.0})
    s = out.summary
    assert len(s["wheels"]) == 12
    static = [w["static_load_N"] for w in s["wheels"].values()]
    # identical cars -> identical static loads (exact: same parameters, same arithmetic)
    assert max(static) == min(static)
    # German low-interference at 300 km/h: dynamic but far from impact loads (observed 1.6 x)
    assert 1.05 * static[0] < s["max_force_N"] < 2.0 * static[0]
    assert s["min_force_N"] > 0


@pytest.mark.slow
def test_compare_schemes(capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["compare_schemes.py"])
    runpy.run_path(str(EXAMPLES / "compare_schemes.py"), run_name="__main__")
    out = capsys.readouterr().out
    lines = {line.split()[0]: line.split() for line in out.splitlines()[2:] if line.strip()}
    assert set(lines) == {"monolithic", "iterative", "gauss-seidel", "lagged"}
    # the iterative scheme reproduces the reference to its tolerance (observed 0.03 N)
    assert float(lines["iterative"][2]) < 1.0
    # the explicit schemes are visibly worse at dt = 1e-4 on this rough track
    assert float(lines["gauss-seidel"][2]) > 10 * float(lines["iterative"][2])


@pytest.mark.slow
def test_study_script(capsys, monkeypatch, tmp_path):
    """examples/study.py: three speeds through cosim.run; the dip's impact grows with speed."""
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(EXAMPLES / "study.py"), run_name="__main__")
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[1:4]]
    assert [r[0] for r in rows] == ["200", "300", "350"]
    peaks = [float(r[1]) for r in rows]
    # a welded-joint dip: the P2 force grows with speed (observed 100.8, 107.5, 114.9 kN)
    assert peaks[0] < peaks[1] < peaks[2]
    assert (tmp_path / "results" / "study_forces.png").stat().st_size > 10_000


def test_sweep_example_is_valid():
    """examples/sweep.toml: 3 speeds x 8 seeds, every case checked (running it takes ~40 s on
    2 cores: tests/test_sweep.py runs the same machinery on tiny cases)."""
    from cosim.sweep import check_cases, load_sweep

    sweep = load_sweep(EXAMPLES / "sweep.toml")
    assert len(sweep.cases) == 24 and sweep.keys == ["train.speed"]
    assert sorted({c.seed for c in sweep.cases}) == list(range(1, 9))
    check_cases(sweep)


def _zones(out, plan):
    """Wheel 3 of car 1 against its position, the static load, and the transition's range."""
    r = out.recorder
    x3, F3 = r.channel("car1.wheel[3].x"), r.channel("car1.wheel[3].F")
    P = out.summary["wheels"]["car1.wheel[3]"]["static_load_N"]
    tr = [s for s in plan.scenario["track"]["section"] if s["kind"] == "transition"][0]
    return x3, F3, P, tr["x"]


@pytest.mark.slow
def test_bridge_subgrade_transition(tmp_path):
    """The study's case (CRH3 at 350 km/h, double-block track, subgrade -> 25 m transition ->
    bridge, 80 mm settlement difference), at dt = 2e-4 s to halve its cost (the vehicle's explicit
    limit is 1.4 ms; the track is unconditionally stable). Its four results:"""
    import json

    from cosim.indices import lowpass  # the summary's own 20 Hz filter

    plan, out = run("bridge_subgrade_transition.toml", tmp_path, simulation={"dt": 2e-4})
    res = tmp_path / "bridge_subgrade_transition.toml"  # run() writes into tmp_path / name
    for name in ("rail_shape_t0", "stress_t0", "stress_peak", "settlement_passage",
                 "monitor_stress", "wheel_forces_sections"):
        assert (res / "plots" / f"{name}.png").is_file(), name
    snap = json.loads((res / "snapshot_t0.json").read_text())

    # (1) the rail's deformed shape under settlement is neither a straight line nor the imposed
    # cosine: the stiff track bed spans the settling trough (the supports lift off) and the soil
    # spreads the base settlement (observed: 9 mm from the cosine, 4.5 mm from the chord)
    x, z = np.array(snap["rail"]["x"]), np.array(snap["rail"]["z"])
    s = np.array(snap["rail"]["settlement"])
    a, b = _zones(out, plan)[3]
    on = (x > a) & (x < b)
    assert np.max(np.abs(z - s)[on]) > 3e-3
    chord = np.interp(x[on], [a, b], np.interp([a, b], x, z))
    assert np.max(np.abs(z[on] - chord)) > 2e-3

    # (2) the largest stress of the infrastructure (the subgrade layers, not the concrete bed and
    # base) sits in the transition
    def largest(field):
        zones = np.array(field["zone"])
        soil = np.isin(zones, [i for i, n in enumerate(field["zones"])
                               if n not in ("track bed", "support layer")])
        return np.max(np.array(field["mises"])[soil])
    fields = snap["fields"]
    assert largest(fields["section[2].stress"]) > 3 * largest(fields["section[1].stress"])

    # (3) the 3rd wheelset's force departs from the static load over the transition (zones I-III:
    # the car pitches, then wheelset 3 runs over the slope and the abutment) and returns to it on
    # the bridge: the 20 Hz low-pass force averaged over the car body's bounce period (1.3 s,
    # ~125 m at 350 km/h) that ends the run lies within 1 % of the static load. The bounce itself
    # decays slowly (damping ratio ~0.2): +-2 % remain 2.5 s after the transition.
    x3, F3, P, (a, b) = _zones(out, plan)
    assert np.max(np.abs(F3[(x3 > a - 17.5) & (x3 < b)] / P - 1)) > 0.10
    Ff = lowpass(F3, plan.scenario["simulation"]["dt"], 20.0)
    tail = x3 > x3.max() - 125.0
    assert x3.max() - 125.0 > b + 60.0  # that window is on the bridge, well after the transition
    assert abs(Ff[tail].mean() / P - 1) < 0.01
    early = (x3 > b + 5.0) & (x3 < b + 65.0)
    assert np.max(np.abs(Ff[tail] / P - 1)) < 0.5 * np.max(np.abs(Ff[early] / P - 1))

    # (4) the vertical stress in the subgrade's bottom layer starts from a non-zero value
    # (self-weight and settlement) and the train's passage adds to it
    r = out.recorder
    szz = r.channel("monitor[1].stress.zz")
    assert szz[0] < -10e3  # compression (tension positive) of the layers above, >10 kPa
    assert np.ptp(szz) > 0.5e3  # the car passing over the monitor


@pytest.mark.slow
def test_bridge(tmp_path):
    _, out = run("bridge.toml", tmp_path, simulation={"distance": 60.0})
    r = out.recorder
    z = r.channel("monitor[1].bridge.z")
    # three cars (12 wheels of 76 kN per rail) on a 31.5 m span of EI 9.67e10 N.m2 per rail:
    # the static midspan deflection of two bogies near midspan is ~1.5-2.5 mm (observed 2.4 mm
    # dynamic); the girder starts level (as-built) and goes down under the train
    assert abs(z[0]) < 1e-4 and 1e-3 < z.max() < 5e-3
    s = out.summary
    assert s["completed"] and len(s["wheels"]) == 12


@pytest.mark.slow
def test_ride_comfort(capsys):
    """examples/ride_comfort.toml in full (51 500 steps, ~30 s CPU alone; the cost of this file's
    transition case): the only example long enough for every comfort index of the summary."""
    from cosim.cli import _print_studies_summary

    out = run_scenario(prepare(EXAMPLES / "ride_comfort.toml"), None, write=False, progress=False)
    assert out.error is None
    points = out.summary["carbody"]["car1"]
    for name, c in points.items():
        assert c["duration_s"] >= 10.0, name  # Sperling's minimum (indices.SPERLING_MIN_DURATION)
        for key in ("sperling_Wz", "Wb_rms_m_s2", "Wk_rms_m_s2", "Cz_max_m_s2"):
            assert c[key] is not None and c[key] > 0, (name, key)
        assert c["N_MV_z"] is None  # needs 5 min: a warning says so
        # the weightings pass at most 1.056 of any component (the peak gain of W_b and of W_k,
        # 1.055 at 6.1 Hz, of their ISO 2631 transfer functions; the causal digital filters
        # follow them to 1 % below 100 Hz, test_indices), so neither weighted RMS exceeds
        # 1.06 x the unweighted RMS
        assert c["Wb_rms_m_s2"] <= 1.06 * c["rms_m_s2"] and c["Wk_rms_m_s2"] <= 1.06 * c["rms_m_s2"]
        # the largest 5 s block is at least the RMS over both blocks (10.2 s: 0.2 s beside them)
        assert c["Cz_max_m_s2"] >= 0.95 * c["Wb_rms_m_s2"]
    assert any("N_MV needs 60" in w for w in out.summary["warnings"])
    # a CRH3 at 250 km/h on German low-interference track rides well: Sperling Wz below 2.5
    # ("good", GB 5599) at the centre, observed 1.73; the car's ends pitch on top of its bounce
    # (observed 2.28 front, 2.37 rear)
    assert 1.0 < points["centre"]["sperling_Wz"] < 2.5
    assert points["front"]["sperling_Wz"] > points["centre"]["sperling_Wz"]
    assert points["rear"]["sperling_Wz"] > points["centre"]["sperling_Wz"]
    _print_studies_summary(out.summary)
    printed = capsys.readouterr().out
    assert "Sperling Wz 1." in printed and "(ISO 2631-4, EN 12299 C_Cz max" in printed
    assert "(ISO 2631-1)" in printed


@pytest.mark.slow
def test_field_comparison(tmp_path):
    """examples/field_comparison.toml shortened to the first bogie passing monitors moved to
    x = 45 m (the full run, 84 000 steps of 1e-5 s, is quoted in docs/validation.md): the
    roughness makes the rail acceleration broadband, and every layer's channels get their band
    statistics and one-third-octave levels."""
    monitors = [45.0, {"x": 45.0, "layer": "base"}, {"x": 45.0, "layer": "subgrade"}]
    _, out = run("field_comparison.toml", tmp_path, simulation={"distance": 14.0},
                 track={"monitors": monitors})
    m = out.summary["monitors"]
    rail = {tuple(b["band_Hz"]): b for b in m["monitor[1]"]["rail.a"]["bands"]}
    # short-wave roughness excites the rail above 200 Hz far more than the long waves below it
    # (full run: 401 vs 62.7 m/s2 band maxima); a margin of 2x for the short record
    assert rail[(200.0, 2000.0)]["max_abs"] > 2 * rail[(0.5, 200.0)]["max_abs"]
    for point, channel in (("monitor[1]", "slab.a"), ("monitor[2]", "base.a"),
                           ("monitor[3]", "subgrade.F")):
        assert m[point][channel]["bands"] and m[point][channel]["third_octave"]["level_dB"], channel
    # the slab is stiffly bonded to the base: the base moves no more than the slab
    assert m["monitor[2]"]["base.a"]["max_abs"] <= 1.01 * m["monitor[1]"]["slab.a"]["max_abs"]
    assert (tmp_path / "field_comparison.toml" / "third_octave.csv").is_file()


@pytest.mark.slow
def test_3d_harmonic(tmp_path):
    """examples/3d_harmonic.toml, the first 3 m of the run (its full run is in docs/3d.md): the 3D
    summary gives every wheel its Q, Y and Y/Q, and the static wheel load is CRH3's."""
    _, out = run("3d_harmonic.toml", tmp_path, simulation={"distance": 3.0})
    wheels = out.summary["wheels"]
    assert len(wheels) == 8  # 4 wheelsets x (left, right)
    for name, w in wheels.items():
        assert w["max_lateral_force_N"] is not None and w["max_derailment_coefficient"] is not None
    # the first 3 m lie before the waves (they start at 60 m): after the static start, Q stays
    # within 10 % of CRH3's 76 kN static wheel load (the waves then give 55-110 kN, docs/3d.md)
    assert 0.9 * 76.0e3 < out.summary["min_force_N"] < out.summary["max_force_N"] < 1.1 * 76.0e3
