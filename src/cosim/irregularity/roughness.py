"""Short-wavelength (acoustic) roughness of rail and wheel, 1 cm–1 m, from one-third-octave levels.

Roughness is quoted as one-third-octave band levels of wavelength (EN 15610, ISO 3095)

    L_k = 10 log10(r_k² / r_0²)  [dB re r_0 = 1 µm],  r_k = RMS of the roughness in band k,

over the base-10 bands λ_k = 10^(k/10) m (nominal centres 1 m, 0.8 m, 0.63 m, … 1 cm; IEC
61260-1 band edges λ_k·10^(±1/20)). Here a level table becomes a one-sided PSD that is constant
in each band, S(Ω) = r_0² 10^(L_k/10) / ΔΩ_k [m²/(rad/m)], Ω = 2π/λ, so the band RMS is
exact; the profile is synthesised from it with random phases (cosim.irregularity.synthesis,
seeded), like the long-wave PSD profiles.

Sources:
- ISO3095_LIMIT: the reference-track rail roughness limit of EN ISO 3095:2013 (Figure 2,
  6.2.5), 0.4 m–3.15 mm, as transcribed in the MIT-licensed `phonometry` library
  (J. M. Requena Plens, `REFERENCE_TRACK_ROUGHNESS_LIMIT_DB`), which notes that the values equal
  the 2007 TSI Noise limit listed in EN 15610:2009 Annex B. (The standard itself was not
  available to us; check against your copy.)
- Contact filter: a wheel does not follow roughness shorter than its contact patch. For
  roughness correlated across the patch width the patch averages it with the Hertz pressure
  p(x) ∝ sqrt(1 − x²/a²) along the rolling direction, whose transform is
  |H(Ωa)| = |2 J1(Ωa)/(Ωa)| (a: patch half-length) — the simplest of the contact filters of
  P. J. Remington, "Wheel/rail rolling noise, I", J. Acoust. Soc. Am. 81 (1987) 1805–1823, and
  D. J. Thompson, Railway Noise and Vibration (Elsevier 2009) §5.4. EN 15610 measures roughness
  without one (its 2019 edition excludes "the effect of wheel-rail interaction, such as a
  contact filter" from its scope, 1.3 b); tabulated filters for given wheel diameters and
  loads are those of the CNOSSOS-EU rolling-noise method (Directive (EU) 2015/996, not
  checked here). It is applied to the PSD as |H|².
- Hertz patch: a = (3 F R_e / (4 E*))^(1/3), R_e = sqrt(R_wheel · R_rail), E* = E/(2(1 − ν²))
  (a circular-contact approximation of the wheel/rail ellipse; Johnson, Contact Mechanics, §4.2).

Continuity with the long-wave spectrum: with `join` (a name from SPECTRA) the level of the band
at wavelength_max is the long-wave spectrum's own band level there, and the bands between the
longest tabulated band and it are interpolated in dB; the total PSD is then continuous at
wavelength_max to within the long-wave spectrum's slope over half a band (< 0.5 dB for the
German spectra near 1 m). Without `join`, bands beyond the table are extrapolated at the
slope of its two outermost bands.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.special import j1

from .base import RailIrregularity, WheelDefect, bad, finite, positive
from .measured import read_rows
from .spectra import SPECTRA, SPECTRUM_NAMES_TEXT
from .synthesis import ifft_series

R0 = 1e-6  # m: reference roughness of the levels (EN 15610, ISO 3095)
HALF_BAND = 10 ** 0.05  # one-third-octave band edges are centre x 10^(+-1/20) (IEC 61260-1, base 10)
ISO3095_LIMIT = {0.4: 17.1, 0.315: 15.0, 0.25: 13.0, 0.2: 11.0, 0.16: 9.0, 0.125: 7.0,
                 0.1: 4.9, 0.08: 2.9, 0.063: 0.9, 0.05: -1.1, 0.04: -3.2, 0.0315: -5.0,
                 0.025: -5.6, 0.02: -6.2, 0.016: -6.8, 0.0125: -7.4, 0.01: -8.0, 0.008: -8.6,
                 0.0063: -9.2, 0.005: -9.8, 0.004: -10.4, 0.00315: -11.0}
"""EN ISO 3095:2013 rail roughness limit: nominal band-centre wavelength [m] -> dB re 1 µm."""
SPECTRA_NAMES = ("iso3095",)
WAVELENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
RAIL_CROWN_RADIUS = 0.3  # m: 60E1 (UIC60) rail head crown radius, for the Hertz patch
STEEL_E, STEEL_NU = 2.1e11, 0.3  # Pa, 1: wheel and rail steel
GRID_POINTS_PER_WAVELENGTH = 16
"""Grid: 16 points per shortest wavelength; linear interpolation of a sine that fine errs by at
most (2π/16)²/8 = 1.9 % of its amplitude (0.17 dB), well within the 1 dB of a band level."""
STEPS_PER_WAVELENGTH = 4
"""Fewer steps of the train's travel per shortest wavelength are refused: at 4 steps per period
(ωΔt = π/2) the Newmark/Zhai period error is already ~20 %, and below 2 the wave aliases."""
STEPS_PER_WAVELENGTH_GOOD = 10
"""Fewer than 10 steps per shortest wavelength is a warning: the period error (ωΔt)²/12 of the
average-acceleration rule is 3.3 % at 10 steps and grows as their inverse square."""
ELEMENTS_PER_BENDING_WAVE = 4
"""The rail mesh must have at least 4 cubic (Hermite) elements per bending wavelength of the
rail at the highest excitation frequency V/λ_min, or the modelled rail is too stiff there."""


def band_index(wavelength: float) -> int:
    """The base-10 band k of a (nominal) band-centre wavelength [m]: λ_k = 10^(k/10)."""
    return int(round(10.0 * np.log10(wavelength)))


def band_edges_omega(k) -> tuple[np.ndarray, np.ndarray]:
    """(Ω_low, Ω_high) [rad/m] of band k: wavelengths λ_k·10^(+1/20) and λ_k·10^(-1/20)."""
    lam = 10.0 ** (np.asarray(k, dtype=float) / 10.0)
    return 2 * np.pi / (lam * HALF_BAND), 2 * np.pi * HALF_BAND / lam


def hertz_half_length(wheel_load: float, wheel_radius: float) -> float:
    """Half-length a [m] of the Hertz contact patch under `wheel_load` [N] (module docstring)."""
    E_star = STEEL_E / (2 * (1 - STEEL_NU ** 2))
    R_e = np.sqrt(wheel_radius * RAIL_CROWN_RADIUS)
    return float((3 * wheel_load * R_e / (4 * E_star)) ** (1 / 3))


def contact_filter(Omega, half_length: float) -> np.ndarray:
    """|H|² of the contact patch at wavenumbers Ω [rad/m]: (2 J1(Ωa)/(Ωa))², 1 at Ω = 0."""
    u = np.asarray(Omega, dtype=float) * half_length
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(u > 1e-8, 2 * j1(u) / np.where(u > 1e-8, u, 1.0), 1.0)
    return h * h


def read_levels(path, wavelength_unit: str = "m") -> dict[float, float]:
    """A measured one-third-octave roughness: CSV rows (band-centre wavelength, level dB re 1 µm).

    wavelength_unit: unit of the first column ('m', 'cm' or 'mm'). One header row and '#'
    comments are skipped. Returns {wavelength [m]: level [dB]}. Raises ParameterError naming
    the file, the line and the rule (not a band centre, a band twice, not a number).
    """
    if wavelength_unit not in WAVELENGTH_UNITS:
        raise bad("wavelength_unit", wavelength_unit, f"is not one of {', '.join(WAVELENGTH_UNITS)}")
    path = Path(path)
    out: dict[float, float] = {}
    seen: dict[int, int] = {}
    for j, (lineno, line, cells) in enumerate(read_rows(path)):
        try:
            lam, level = float(cells[0]) * WAVELENGTH_UNITS[wavelength_unit], float(cells[1])
        except (ValueError, IndexError):
            if j == 0:
                continue
            raise bad(f"{path}: line {lineno}", line, "needs two numbers: band-centre wavelength "
                      f"[{wavelength_unit}] and level [dB re 1 µm]") from None
        if not (np.isfinite(lam) and lam > 0 and np.isfinite(level)):
            raise bad(f"{path}: line {lineno}", line, "the wavelength must be > 0 and the level finite")
        k = 10 * np.log10(lam)
        if abs(k - round(k)) > 0.25:
            raise bad(f"{path}: line {lineno}", line, f"{lam:g} m is not a one-third-octave band "
                      f"centre (nearest: {10 ** (round(k) / 10):.4g} m; wavelength_unit = "
                      f"{wavelength_unit!r})")
        if round(k) in seen:
            raise bad(f"{path}: line {lineno}", line, f"band {lam:g} m given twice (line {seen[round(k)]})")
        seen[round(k)] = lineno
        out[lam] = level
    if len(out) < 2:
        raise bad("file", str(path), "needs at least 2 bands (wavelength, level)")
    return out


class RoughnessSpectrum:
    """One-sided PSD S(Ω) [m²/(rad/m)] constant in each one-third-octave band of a level table.

    levels: {band-centre wavelength [m]: level [dB re 1 µm]} (at least 2 bands).
    wavelength_min, wavelength_max: the kept band [m]; bands of the range missing from the
        table are interpolated (in dB per band) or extrapolated (module docstring).
    offset: added to every level [dB] (e.g. a rougher or smoother surface).
    join: a long-wave spectrum (name in SPECTRA or an object with S(Ω)) the band at
        wavelength_max is set to, for a continuous total spectrum.
    half_length: contact patch half-length a [m]: S is multiplied by the contact filter |H|².
    """

    def __init__(self, levels: dict, wavelength_min: float, wavelength_max: float,
                 offset: float = 0.0, join=None, half_length: float | None = None):
        if len(levels) < 2:
            raise bad("levels", levels, "need at least 2 bands")
        lmin, lmax = positive("wavelength_min", wavelength_min), positive("wavelength_max", wavelength_max)
        if lmax <= lmin:
            raise bad("wavelength_max", wavelength_max, f"must be > wavelength_min = {lmin:g} [m]")
        if isinstance(join, str):
            if join not in SPECTRA:
                raise bad("join", join, f"is not one of {SPECTRUM_NAMES_TEXT}")
            join = SPECTRA[join]
        self.name = "roughness"
        self.wavelength_min, self.wavelength_max = lmin, lmax
        self.default_wavelengths = (lmin, lmax)
        self.valid_wavelengths = None
        self.half_length = None if half_length is None else positive("half_length", half_length)
        given = {band_index(lam): finite("level", L) + finite("offset", offset)
                 for lam, L in levels.items()}
        k_lo, k_hi = band_index(lmin), band_index(lmax)
        ks = sorted(given)
        if join is not None:
            # the join spectrum's own level in the band at wavelength_max (its centre value x width)
            lo, hi = band_edges_omega(k_hi)
            Om = 2 * np.pi / 10 ** (k_hi / 10)
            self.join_level = float(10 * np.log10(join.S(Om) * (hi - lo) / R0 ** 2))
            given = {k: v for k, v in given.items() if k < k_hi}
            given[k_hi] = self.join_level
            ks = sorted(given)
        else:
            self.join_level = None
        self.bands = np.arange(k_lo, k_hi + 1)
        self.levels = np.interp(self.bands, ks, [given[k] for k in ks])
        for end, (a, b) in ((ks[0], ks[:2]), (ks[-1], ks[-2:])):  # extrapolate at the end slopes
            slope = (given[b] - given[a]) / (b - a)
            out = (self.bands < ks[0]) if end == ks[0] else (self.bands > ks[-1])
            self.levels[out] = given[end] + slope * (self.bands[out] - end)
        lo, hi = band_edges_omega(self.bands)
        self._lo, self._hi = lo, hi
        self._density = R0 ** 2 * 10 ** (self.levels / 10) / (hi - lo)

    def S(self, Omega):
        """S(Ω) [m²/(rad/m)]: the band's density, 0 outside the bands, times the contact filter."""
        Om = np.asarray(Omega, dtype=float)
        # the bands run in increasing k (decreasing Ω): search on the reversed arrays
        lo, hi, d = self._lo[::-1], self._hi[::-1], self._density[::-1]
        i = np.clip(np.searchsorted(hi, Om), 0, len(hi) - 1)
        out = np.where((Om >= lo[i]) & (Om <= hi[i]), d[i], 0.0)
        if self.half_length is not None:
            out = out * contact_filter(Om, self.half_length)
        return out

    def band_levels(self) -> dict[float, float]:
        """{nominal band-centre wavelength [m]: target level [dB re 1 µm]} before the contact filter."""
        return {float(10 ** (k / 10)): float(L) for k, L in zip(self.bands, self.levels)}

    @property
    def Omega_range(self) -> tuple[float, float]:
        """Kept wavenumbers [rad/m]: 2π/wavelength_max to 2π/wavelength_min (a band centre there
        is half kept: the long-wave spectrum from the same wavelength on fills the other half)."""
        return 2 * np.pi / self.wavelength_max, 2 * np.pi / self.wavelength_min


def spectrum_from_spec(v: dict, ctx: dict, csv_path=None) -> RoughnessSpectrum:
    """The RoughnessSpectrum of a checked [[irregularity.roughness]] table `v`."""
    levels = ISO3095_LIMIT if csv_path is None else read_levels(csv_path, v["wavelength_unit"])
    a = None
    if v["contact_filter"]:
        a = 0.5 * v["patch_length"] if v["patch_length"] is not None else \
            hertz_half_length(v["wheel_load"], ctx["wheel_radius"])
    lmin, lmax = v["wavelength"]
    return RoughnessSpectrum(levels, lmin, lmax, v["offset"], v.get("join"), a)


class RailRoughness(RailIrregularity):
    """Rail roughness η(x) [m] from a RoughnessSpectrum, synthesised once on a grid.

    x_min, x_max: track range [m] (η = 0 outside); seed, stream as PSDProfile's;
    dx: grid [m], default wavelength_min/16.
    """

    def __init__(self, spectrum: RoughnessSpectrum, seed: int, x_min: float, x_max: float,
                 dx: float | None = None, stream: int = 0, max_samples: int | None = None):
        self.spectrum = spectrum
        x0, x1 = finite("x_min", x_min), finite("x_max", x_max)
        if x1 <= x0:
            raise bad("x_max", x_max, f"must be > x_min = {x0} [m]")
        self.dx = positive("dx", spectrum.wavelength_min / GRID_POINTS_PER_WAVELENGTH
                           if dx is None else dx)
        if self.dx > spectrum.wavelength_min / 8:
            raise bad("dx", self.dx, f"must be <= wavelength min / 8 = {spectrum.wavelength_min / 8:g} m")
        n = int(np.ceil((x1 - x0) / self.dx)) + 1
        if max_samples is not None and n > max_samples:
            raise bad("dx", self.dx, f"gives {n} grid points over {x1 - x0:g} m, at most "
                      f"limits.profile_samples = {max_samples}")
        self.seed, self.stream, self.x_min, self.x_max = int(seed), int(stream), x0, x1
        self.x = x0 + self.dx * np.arange(n)
        rng = np.random.default_rng(self.seed if self.stream == 0 else [self.seed, self.stream])
        self.eta = ifft_series(spectrum, n, self.dx, *spectrum.Omega_range, rng)

    def rail(self, x):
        return np.interp(x, self.x, self.eta, left=0.0, right=0.0)

    def __repr__(self):
        s = self.spectrum
        return (f"RailRoughness(wavelengths=[{s.wavelength_min:g}, {s.wavelength_max:g}] m, "
                f"seed={self.seed}, x=[{self.x_min:g}, {self.x_max:g}] m, dx={self.dx:g} m)")


class WheelRoughness(WheelDefect):
    """Wheel roughness η(s) [m], periodic in the rolled distance s over the circumference 2πR.

    The harmonics n of the circumference (Ω_n = n/R) within the kept band carry amplitude
    sqrt(2 S(Ω_n)/R) and a random phase: η(s) = Σ a_n cos(n s/R + φ_n). A band holding no
    harmonic (only wavelengths near 2πR) is empty. Tabulated on 16 points per shortest
    wavelength around the wheel and interpolated periodically.
    """

    def __init__(self, spectrum: RoughnessSpectrum, wheel_radius: float, seed: int, stream: int = 0):
        self.spectrum = spectrum
        self.wheel_radius = positive("wheel_radius", wheel_radius)
        self.seed, self.stream = int(seed), int(stream)
        R = self.wheel_radius
        Om_lo, Om_hi = spectrum.Omega_range
        n_max = int(np.floor(Om_hi * R))
        M = 1 << int(np.ceil(np.log2(max(GRID_POINTS_PER_WAVELENGTH * (n_max + 1), 16))))
        n = np.arange(M // 2 + 1)
        Om = n / R
        keep = (Om >= Om_lo) & (Om <= Om_hi) & (n > 0) & (n < M // 2)
        amp = np.zeros(n.size)
        amp[keep] = np.sqrt(2.0 * spectrum.S(Om[keep]) / R)
        rng = np.random.default_rng(self.seed if self.stream == 0 else [self.seed, self.stream])
        phase = rng.uniform(0.0, 2.0 * np.pi, n.size)
        self.eta = np.fft.irfft(0.5 * M * amp * np.exp(1j * phase), n=M)
        self.s = self.circumference * np.arange(M + 1) / M
        self.eta = np.append(self.eta, self.eta[0])  # closed: periodic interpolation

    def wheel(self, s):
        u = np.mod(np.asarray(s, dtype=float), self.circumference)
        return np.interp(u, self.s, self.eta)

    def __repr__(self):
        s = self.spectrum
        return (f"WheelRoughness(wavelengths=[{s.wavelength_min:g}, {s.wavelength_max:g}] m, "
                f"R={self.wheel_radius:g} m, seed={self.seed})")


def bending_wavelength(frequency: float, EI: float, mass: float) -> float:
    """Free bending wavelength [m] of the rail at `frequency` [Hz]: 2π (EI/(m ω²))^(1/4)."""
    omega = 2 * np.pi * frequency
    return float(2 * np.pi * (EI / (mass * omega ** 2)) ** 0.25)


def resolution_rules(c, lmin: float) -> None:
    """Δt and mesh against the shortest wavelength `lmin` [m] (c: the schema's check context).

    Time: the train travels V·Δt per step; V·Δt ≤ λ_min/4 is required and ≤ λ_min/10 advised
    (STEPS_PER_WAVELENGTH*). Mesh: the wheel excites the rail at f = V/λ_min, where the rail's
    bending wavelength is λ_b = 2π (EI/(m ω²))^(1/4); the rail element ℓ = fastener spacing /
    elements_per_bay must be ≤ λ_b/4, i.e. elements_per_bay ≥ 4·spacing/λ_b (a warning: the
    run is valid, its rail is too stiff above that frequency).
    """
    ctx = c.ctx or {}
    step = ctx.get("step_travel")
    if step and c.ok("wavelength"):
        text = (f"the shortest roughness wavelength {lmin:g} m spans {lmin / step:.3g} steps of the "
                f"train's travel (speed x dt = {step:.3g} m)")
        if step > lmin / STEPS_PER_WAVELENGTH:
            fix = (f"simulation.dt <= {lmin / STEPS_PER_WAVELENGTH * ctx['dt'] / step:.3g} s at "
                   "this speed" if ctx.get("dt") else "a smaller simulation.dt")
            c.fail("wavelength", c["wavelength"], f"{text}: at least {STEPS_PER_WAVELENGTH} are "
                   f"needed ({fix}, or a longer wavelength min)")
        elif step > lmin / STEPS_PER_WAVELENGTH_GOOD:
            c.warn("wavelength", c["wavelength"], f"{text}: fewer than {STEPS_PER_WAVELENGTH_GOOD} "
                   "(integration period error above 3 %)")
    mesh = ctx.get("rail_mesh")
    if mesh and c.ok("wavelength") and ctx.get("speed"):
        f = ctx["speed"] / lmin
        lb = bending_wavelength(f, mesh["EI"], mesh["mass"])
        if mesh["element"] > lb / ELEMENTS_PER_BENDING_WAVE:
            need = int(np.ceil(ELEMENTS_PER_BENDING_WAVE * mesh["spacing"] / lb))
            c.warn("wavelength", c["wavelength"], f"excites the rail up to {f:.4g} Hz, where its "
                   f"bending wavelength is {lb:.3g} m: the rail elements ({mesh['element']:.3g} m) "
                   f"need to be <= {lb / ELEMENTS_PER_BENDING_WAVE:.3g} m "
                   f"(track.elements_per_bay >= {need} with fasteners {mesh['spacing']:g} m apart)")
