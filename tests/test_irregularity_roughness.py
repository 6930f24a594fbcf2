"""Short-wavelength roughness: band levels of the synthesised profiles against their targets,
continuity with the long-wave spectrum, the contact filter, the level file and the Δt/mesh rules."""
import numpy as np
import pytest

from cosim.errors import ParameterError
from cosim.irregularity import irregularity_from_spec
from cosim.irregularity.roughness import (
    ISO3095_LIMIT, R0, RailRoughness, RoughnessSpectrum, WheelRoughness, band_edges_omega,
    band_index, bending_wavelength, contact_filter, hertz_half_length, read_levels)
from cosim.irregularity.spectra import SPECTRA, band_variance


def band_levels(x_step: float, eta: np.ndarray, bands) -> dict[int, float]:
    """One-third-octave levels [dB re 1 µm] of a sampled profile, from its DFT (independent of
    the synthesis: Parseval, power of each bin counted in the band holding its wavenumber)."""
    n = eta.size
    X = np.fft.rfft(eta)
    power = 2 * np.abs(X) ** 2 / n ** 2  # mean square of each one-sided bin
    Om = 2 * np.pi * np.fft.rfftfreq(n, x_step)
    out = {}
    for k in bands:
        lo, hi = band_edges_omega(k)
        out[k] = 10 * np.log10(power[(Om >= lo) & (Om < hi)].sum() / R0 ** 2)
    return out


def test_rail_roughness_meets_the_iso3095_levels_in_every_band():
    spec = RoughnessSpectrum(ISO3095_LIMIT, 0.01, 0.4)
    r = RailRoughness(spec, seed=4, x_min=0.0, x_max=200.0)
    inner = range(band_index(0.0125), band_index(0.315) + 1)  # the end bands are half kept
    got = band_levels(r.dx, r.eta, inner)
    for k in inner:
        target = ISO3095_LIMIT[min(ISO3095_LIMIT, key=lambda lam: abs(band_index(lam) - k))]
        # 1 dB: the brief's tolerance; deterministic amplitudes leave only the leakage of a
        # non-periodic 200 m record between neighbouring bands (~0.1 dB here)
        assert got[k] == pytest.approx(target, abs=1.0), (10 ** (k / 10), got[k], target)


def test_measured_levels_from_a_csv_in_cm(tmp_path):
    f = tmp_path / "levels.csv"
    f.write_text("wavelength [cm], level [dB]\n10, 0.0\n5, -6.0\n2.5, -12.0\n")
    levels = read_levels(f, "cm")
    assert levels == {0.1: 0.0, 0.05: -6.0, 0.025: -12.0}
    spec = RoughnessSpectrum(levels, 0.02, 0.2)
    r = RailRoughness(spec, seed=1, x_min=0.0, x_max=100.0)
    got = band_levels(r.dx, r.eta, [band_index(0.1), band_index(0.04), band_index(0.025)])
    # 0.04 m lies between the 0.05 m (-6 dB) and 0.025 m (-12 dB) bands: interpolated in dB per
    # band, 1 of 3 bands along: -8 dB; tolerance as above
    assert got[band_index(0.1)] == pytest.approx(0.0, abs=1.0)
    assert got[band_index(0.04)] == pytest.approx(-8.0, abs=1.0)
    assert got[band_index(0.025)] == pytest.approx(-12.0, abs=1.0)


@pytest.mark.parametrize("text, rule", [("0.07, 1.0\n0.05, 2.0\n", "not a one-third-octave band centre"),
                                        ("0.1, 1.0\n0.1, 2.0\n", "given twice"),
                                        ("0.1, 1.0\n0.05, x\n", "needs two numbers")])
def test_bad_level_files_name_the_line_and_the_rule(tmp_path, text, rule):
    f = tmp_path / "bad.csv"
    f.write_text("wavelength, level\n" + text)
    with pytest.raises(ParameterError, match=rule):
        read_levels(f)


def test_join_meets_the_long_wave_spectrum_at_wavelength_max():
    german = SPECTRA["german-low"]
    spec = RoughnessSpectrum(ISO3095_LIMIT, 0.01, 1.0, join="german-low")
    lo, hi = 2 * np.pi / (1.0 * 10 ** 0.05), 2 * np.pi * 10 ** 0.05 / 1.0
    # the German spectrum's own band level at 1 m, integrated (independent of the code's
    # centre-value estimate): equal within 0.5 dB (its Ω^-4 slope over one band)
    own = 10 * np.log10(band_variance(german, 2 * np.pi / hi, 2 * np.pi / lo) / R0 ** 2)
    assert spec.band_levels()[1.0] == pytest.approx(own, abs=0.5)
    levels = list(spec.band_levels().values())
    assert np.all(np.diff(levels) > 0)  # rising monotonically from 1 cm to the join: no step


def test_wheel_roughness_is_periodic_and_meets_its_levels():
    R = 0.43
    spec = RoughnessSpectrum(ISO3095_LIMIT, 0.01, 0.4)
    w = WheelRoughness(spec, R, seed=2, stream=3)
    C = 2 * np.pi * R
    s = np.linspace(0, C, 2 ** 14, endpoint=False)
    np.testing.assert_allclose(w.wheel(s + 5 * C), w.wheel(s), atol=1e-15)
    inner = range(band_index(0.0125), band_index(0.1) + 1)  # >= 8 harmonics per band
    got = band_levels(s[1] - s[0], w.wheel(s), inner)
    for k in inner:
        lam = 10 ** (k / 10)
        target = spec.band_levels()[min(spec.band_levels(), key=lambda m: abs(m - lam))]
        # one revolution is exactly periodic: only the band-edge harmonics' share differs (1 dB)
        assert got[k] == pytest.approx(target, abs=1.0)
    other = WheelRoughness(spec, R, seed=2, stream=4)
    assert not np.allclose(other.eta, w.eta)  # each wheel its own phases


def test_contact_filter_closed_forms_and_its_effect_on_the_band_levels():
    assert contact_filter(0.0, 0.005) == pytest.approx(1.0)
    assert contact_filter(3.8317 / 0.005, 0.005) == pytest.approx(0.0, abs=1e-8)  # J1's 1st zero
    # Hertz: a = (3 F R_e / 4E*)^(1/3), 70 kN, R = 0.43 m on a 0.3 m crown, steel
    E_star = 2.1e11 / (2 * (1 - 0.09))
    a = (3 * 7e4 * np.sqrt(0.43 * 0.3) / (4 * E_star)) ** (1 / 3)
    assert hertz_half_length(7e4, 0.43) == pytest.approx(a, rel=1e-12)
    assert 4e-3 < a < 7e-3  # a 8-14 mm long patch: the textbook size for a wheel on a rail
    plain = RoughnessSpectrum(ISO3095_LIMIT, 0.01, 0.4)
    filtered = RoughnessSpectrum(ISO3095_LIMIT, 0.01, 0.4, half_length=a)
    r0 = RailRoughness(plain, seed=5, x_min=0.0, x_max=100.0)
    r1 = RailRoughness(filtered, seed=5, x_min=0.0, x_max=100.0)
    k = band_index(0.02)
    lo, hi = band_edges_omega(k)
    Om = np.linspace(lo, hi, 2001)
    expected_drop = 10 * np.log10(np.mean(contact_filter(Om, a)))  # flat PSD within the band
    drop = band_levels(r1.dx, r1.eta, [k])[k] - band_levels(r0.dx, r0.eta, [k])[k]
    assert drop == pytest.approx(expected_drop, abs=0.5)  # same phases: only |H|² differs
    assert drop < -3.0  # a 2 cm wave on an ~11 mm patch is clearly attenuated


def _plan_like(spec, speed, dt, mesh=None):
    problems, warnings = [], []
    irr = irregularity_from_spec(spec, problems, track_range=(0.0, 200.0), wheel_radius=0.43,
                                 n_wheels=4, warnings=warnings, step_travel=speed * dt, dt=dt,
                                 rail_mesh=mesh)
    return irr, problems, warnings


def test_dt_too_coarse_for_the_shortest_wavelength_is_refused_naming_the_limit():
    _, problems, _ = _plan_like({"roughness": {}}, 97.2, 1e-4)
    assert len(problems) == 1
    assert "irregularity.roughness.wavelength = [0.01, 1.0]" in problems[0]
    assert "at least 4" in problems[0] and "simulation.dt <= 2.57e-05 s" in problems[0]
    _, problems, warnings = _plan_like({"roughness": {}}, 83.3, 2e-5)  # 6 steps per 1 cm
    assert not problems and any("fewer than 10" in w for w in warnings)


def test_a_coarse_rail_mesh_is_warned_with_the_elements_per_bay_needed():
    mesh = {"element": 0.325, "spacing": 0.65, "EI": 2.1e11 * 3.217e-5, "mass": 60.64}
    irr, problems, warnings = _plan_like({"roughness": {}}, 83.3, 1e-5, mesh)
    lb = bending_wavelength(83.3 / 0.01, mesh["EI"], mesh["mass"])
    assert lb == pytest.approx(2 * np.pi * (mesh["EI"] / (60.64 * (2 * np.pi * 8330) ** 2)) ** 0.25)
    need = int(np.ceil(4 * 0.65 / lb))
    assert not problems and irr is not None
    assert any(f"track.elements_per_bay >= {need}" in w for w in warnings), warnings
    fine = dict(mesh, element=0.65 / need)
    _, _, warnings = _plan_like({"roughness": {}}, 83.3, 1e-5, fine)
    assert not any("elements_per_bay" in w for w in warnings)


def test_scenario_rules_are_reported_together():
    _, problems, _ = _plan_like({"roughness": {"contact_filter": True, "wavelength_unit": "cm",
                                               "wavelength": [0.001, 1.0]},
                                 "wheel_roughness": {"wheel": 9, "patch_length": 0.01}}, 10.0, 1e-5)
    text = "\n".join(problems)
    for part in ("roughness.wavelength_unit: only used with `file`",
                 "roughness.wavelength = [0.001, 1.0]: must lie within [0.002, 5] m",
                 "roughness.wheel_load: needed for contact_filter = true",
                 "wheel_roughness.wheel = 9: must be a wheel of this train",
                 "wheel_roughness.patch_length: only used with contact_filter = true"):
        assert part in text, text


def test_built_from_the_scenario_rail_and_every_wheel():
    irr, problems, _ = _plan_like({"roughness": {"join": "german-low", "seed": 2},
                                   "wheel_roughness": {"wheel": "all", "seed": 1,
                                                       "contact_filter": True,
                                                       "wheel_load": 7e4}}, 10.0, 1e-5)
    assert not problems
    assert isinstance(irr.rail_terms[0], RailRoughness)
    wheels = [irr.wheel_terms[w][0] for w in range(1, 5)]
    assert all(isinstance(w, WheelRoughness) for w in wheels)
    assert len({id(w) for w in wheels}) == 4 and not np.allclose(wheels[0].eta, wheels[1].eta)


def test_a_run_sees_rail_roughness_at_each_wheel_and_wheel_roughness_rolling_with_it(tmp_path):
    """Whole run: the irregularity each wheel saw (recorded) is the rail roughness at its
    position plus its own roughness at its rolled distance (exact: the same objects)."""
    from cosim.master import prepare, run_scenario

    path = tmp_path / "s.toml"
    path.write_text("""
[simulation]
distance = 2.0
dt = 2e-5
[train]
x_start = 40.0
speed = 60.0
[track]
length = 70.0
[irregularity.roughness]
wavelength = [0.05, 1.0]
seed = 1
[irregularity.wheel_roughness]
wheel = [1, 3]
wavelength = [0.05, 0.4]
seed = 2
""")
    plan = prepare(path)
    out = run_scenario(plan, tmp_path / "run", write=False)
    assert out.error is None
    irr, rec = plan.irregularity, out.recorder
    assert not any("wavelength" in w for w in plan.warnings)  # 42 steps and 4 elements per wave
    for i in (1, 2, 3):
        x = rec.channel(f"car1.wheel[{i}].x")
        expected = irr.rail_profile(x) + irr.wheel_profile(i, x - x[0])
        np.testing.assert_allclose(rec.channel(f"car1.irregularity[{i}]"), expected, atol=1e-12)
    assert not irr.wheel_terms.get(2)  # wheel 2 has none: its eta is the rail's alone
    assert np.std(rec.channel("car1.irregularity[1]")) > 1e-6  # a micrometre-scale roughness


def test_a_measured_spectrum_named_in_the_scenario_relative_to_it(tmp_path):
    (tmp_path / "rail.csv").write_text("# one-third-octave roughness\nlambda [mm], L [dB]\n"
                                       "100, 5.0\n50, 0.0\n25, -5.0\n12.5, -10.0\n")
    problems, warnings = [], []
    irr = irregularity_from_spec({"roughness": {"file": "rail.csv", "wavelength_unit": "mm",
                                                "wavelength": [0.0125, 0.1]}}, problems,
                                 track_range=(0.0, 50.0), base_dir=tmp_path, warnings=warnings,
                                 step_travel=1e-4, dt=1e-5)
    assert not problems
    spec = irr.rail_terms[0].spectrum
    levels = spec.band_levels()
    # 0.1 m: 5 dB given; 0.063 m, 2 of 3 bands from 0.1 to 0.05 m: 5 - 5 x 2/3 dB (interpolated)
    assert levels[0.1] == pytest.approx(5.0) and levels[0.06309573444801933] == pytest.approx(5 - 10 / 3)
    problems = []
    irregularity_from_spec({"roughness": {"file": "nope.csv"}}, problems, track_range=(0.0, 50.0),
                           base_dir=tmp_path, step_travel=1e-4, dt=1e-5)
    assert len(problems) == 1 and "nope.csv" in problems[0] and "does not exist" in problems[0]
