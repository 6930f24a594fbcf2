"""Evaluation indices of a run, each after its standard.

- Ride comfort of the carbody (front, centre, rear):
  - Sperling's ride index Wz (Sperling and Betzhold 1956, as tabulated in GB 5599-85):
    for a harmonic acceleration of amplitude A [cm/s²] at f [Hz], Wz = 0.896 (A³ F(f)/f)^(1/10)
    with the frequency weighting F(f) of `sperling_weighting`.
  - ISO 2631-1:1997 / ISO 2631-4:2001 / EN 12299:2009 frequency weightings W_b (vertical, railway),
    W_d (lateral), W_k (ISO 2631-1 vertical, for comparison), the weighted RMS, and what EN 12299
    defines from them that a vertical-only model can give: the continuous comfort C_Cz(t)
    (W_b-weighted RMS over 5 s) and the vertical term 6 a_ZP95 of the mean comfort N_MV.
- Wheel unloading ΔP/P̄ = (P̄ − P_min)/P̄, raw and from low-pass filtered forces, and the
  percentiles of every wheel's force.
- At every track monitor point: max, min and RMS of each recorded quantity (rail and slab or
  sleeper acceleration, fastener force, ...).

Accelerations are in m/s² (Sperling's cm/s² are converted inside), forces in N, time in s.
A record too short for an index gives `None` and a warning in the summary, never a number.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# --- Sperling ------------------------------------------------------------------------------
SPERLING_BAND = (0.5, 30.0)  # Hz: the frequencies Sperling's weighting F(f) is applied over
SPERLING_MIN_DURATION = 10.0  # s: 5 periods of 0.5 Hz (5 s left a 0.5 Hz tone 12 % low: leakage)


def sperling_weighting(f, direction: str = "vertical") -> np.ndarray:
    """Sperling's frequency weighting F(f) [1] (GB 5599-85, after Sperling and Betzhold 1956).

    vertical: 0.325 f² (0.5–5.9 Hz), 400/f² (5.9–20 Hz), 1 above 20 Hz;
    lateral:  0.8 f² (0.5–5.4 Hz), 650/f² (5.4–26 Hz), 1 above 26 Hz.
    """
    f = np.asarray(f, float)
    if direction == "vertical":
        c_low, f_1, c_mid, f_2 = 0.325, 5.9, 400.0, 20.0
    elif direction == "lateral":
        c_low, f_1, c_mid, f_2 = 0.8, 5.4, 650.0, 26.0
    else:
        raise ValueError(f"direction = {direction!r}: must be 'vertical' or 'lateral'")
    with np.errstate(divide="ignore"):
        return np.where(f <= f_1, c_low * f ** 2, np.where(f <= f_2, c_mid / f ** 2, 1.0))


def sperling(a, dt: float, direction: str = "vertical", band=SPERLING_BAND) -> float:
    """Sperling's ride index Wz [1] of an acceleration record a [m/s²] sampled at dt [s].

    For one frequency the standard's Wz = 0.896 (A³ F(f)/f)^(1/10), A the amplitude in cm/s².
    Writing it 0.896 (A·H(f))^0.3 with the amplitude weighting H = (F/f)^(1/3), a spectrum is
    combined by its energy: A·H is replaced by sqrt(Σ A_k² H(f_k)²) over the spectral lines in
    `band` (the weighted RMS times √2), i.e. Wz = 0.896 (2 ∫ G_a H² df)^0.15. For a single tone
    this is the standard's formula exactly; unlike a sum of tenth powers over spectral lines it
    does not depend on the record length (line spacing).
    """
    a = np.asarray(a, float) * 100.0  # m/s² -> cm/s²
    n = len(a)
    if n < 2:
        raise ValueError("sperling needs at least two samples")
    f = np.fft.rfftfreq(n, dt)
    amp2 = (2.0 * np.abs(np.fft.rfft(a)) / n) ** 2  # squared line amplitudes [cm²/s⁴]
    if n % 2 == 0:
        amp2[-1] /= 4.0  # the Nyquist line is not doubled (never in band at useful rates)
    sel = (f >= band[0]) & (f <= band[1])
    H2 = (sperling_weighting(f[sel], direction) / f[sel]) ** (2.0 / 3.0)
    return float(0.896 * np.sum(amp2[sel] * H2) ** 0.15)


# --- ISO 2631 / EN 12299 frequency weightings ----------------------------------------------
@dataclass(frozen=True)
class Weighting:
    """A frequency weighting of ISO 2631-1:1997 Annex A (parameters as in ISO 8041 Table 3).

    H(p) = K · H_high(f1) · H_low(f2) · H_transition(f3, f4, Q4) · H_step(f5, Q5, f6, Q6):
    second-order Butterworth band limits (Q = 1/√2), the acceleration-velocity transition
    (1 + p/ω3)/(1 + p/(Q4 ω4) + p²/ω4²) and the upward step
    (1 + p/(Q5 ω5) + p²/ω5²)/(1 + p/(Q6 ω6) + p²/ω6²)·(ω5/ω6)². Frequencies in Hz;
    `inf` removes a factor.
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    Q4: float
    f5: float = np.inf
    Q5: float = 1.0
    f6: float = np.inf
    Q6: float = 1.0
    K: float = 1.0

    def response(self, f) -> np.ndarray:
        """Complex response H(j 2π f) [1] of the analogue weighting filter."""
        p = 2j * np.pi * np.asarray(f, float)
        w1, w2, w3, w4 = (2 * np.pi * x for x in (self.f1, self.f2, self.f3, self.f4))
        with np.errstate(divide="ignore", invalid="ignore"):
            h = 1.0 / (1.0 + np.sqrt(2) * w1 / p + (w1 / p) ** 2)
            h = h / (1.0 + np.sqrt(2) * p / w2 + (p / w2) ** 2)
            h = h * (1.0 + p / w3) / (1.0 + p / (self.Q4 * w4) + (p / w4) ** 2)
            if np.isfinite(self.f5):
                w5, w6 = 2 * np.pi * self.f5, 2 * np.pi * self.f6
                h = h * (1.0 + p / (self.Q5 * w5) + (p / w5) ** 2) \
                    / (1.0 + p / (self.Q6 * w6) + (p / w6) ** 2) * (w5 / w6) ** 2
        return self.K * np.where(p == 0, 0.0, h)

    def sos(self, fs: float) -> np.ndarray:
        """Digital filter (bilinear transform, second-order sections) at sampling rate fs [Hz]."""
        from scipy.signal import bilinear_zpk, zpk2sos

        w = {k: 2 * np.pi * getattr(self, k) for k in ("f1", "f2", "f3", "f4", "f5", "f6")}

        def quad(w0, Q):  # roots of p² + p w0/Q + w0²
            return list(np.roots([1.0, w0 / Q, w0 ** 2]))

        zeros = [0.0, 0.0]                                   # high-pass
        poles = quad(w["f1"], 1 / np.sqrt(2)) + quad(w["f2"], 1 / np.sqrt(2)) + quad(w["f4"], self.Q4)
        gain = self.K * w["f2"] ** 2 * w["f4"] ** 2          # low-pass and transition numerators
        if np.isfinite(self.f3):
            zeros.append(-w["f3"])
            gain /= w["f3"]
        if np.isfinite(self.f5):
            zeros += quad(w["f5"], self.Q5)
            poles += quad(w["f6"], self.Q6)
        z, p, k = bilinear_zpk(np.array(zeros), np.array(poles), gain, fs)
        return zpk2sos(z, p, k)


WEIGHTINGS = {
    # ISO 2631-4:2001 Table A.1 = EN 12299:2009 Annex A: vertical, railway passenger comfort
    "Wb": Weighting("Wb", 0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024),
    # ISO 2631-1:1997 Table 3: horizontal (EN 12299 uses it laterally and longitudinally)
    "Wd": Weighting("Wd", 0.4, 100.0, 2.0, 2.0, 0.63),
    # ISO 2631-1:1997 Table 3: vertical, general (health and comfort, seated)
    "Wk": Weighting("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
}
COMFORT_BLOCK = 5.0        # s: EN 12299's RMS block
COMFORT_BLOCKS_N_MV = 60   # EN 12299's mean comfort: 95th percentile of 60 blocks (5 min)


def weighted(a, dt: float, weighting: str = "Wb") -> np.ndarray:
    """The frequency-weighted acceleration [m/s²] (causal filter, as a measuring instrument)."""
    from scipy.signal import sosfilt

    return sosfilt(WEIGHTINGS[weighting].sos(1.0 / dt), np.asarray(a, float))


def weighted_rms(a, dt: float, weighting: str = "Wb") -> float:
    """Frequency-weighted RMS acceleration a_w [m/s²] (ISO 2631-1 clause 6.1)."""
    return float(np.sqrt(np.mean(weighted(a, dt, weighting) ** 2)))


def block_rms(a_w, dt: float, block: float = COMFORT_BLOCK) -> np.ndarray:
    """RMS [m/s²] of each whole block of `block` seconds of a weighted signal (EN 12299)."""
    n = int(round(block / dt))
    m = len(a_w) // n
    return np.sqrt(np.mean(np.asarray(a_w[: m * n]).reshape(m, n) ** 2, axis=1))


def continuous_comfort(a, dt: float, weighting: str = "Wb") -> np.ndarray:
    """EN 12299 continuous comfort C_C(t) [m/s²]: weighted RMS over the preceding 5 s.

    The first 5 s have no full window and are NaN.
    """
    a_w2 = weighted(a, dt, weighting) ** 2
    n = int(round(COMFORT_BLOCK / dt))
    c = np.full(len(a_w2), np.nan)
    if len(a_w2) >= n:
        s = np.cumsum(np.r_[0.0, a_w2])
        c[n - 1:] = np.sqrt((s[n:] - s[:-n]) / n)
    return c


def mean_comfort_vertical(a_w, dt: float) -> float:
    """The vertical term 6·a_ZP95 of EN 12299's mean comfort N_MV [1] from W_b-weighted a_w.

    N_MV = 6 sqrt(a_XP95² + a_YP95² + a_ZP95²) with the 95th percentiles of the 5 s RMS values
    over 5 min; a vertical model gives the Z term only, which is a lower bound of N_MV.
    """
    return float(6.0 * np.percentile(block_rms(a_w, dt), 95))


def comfort(a, dt: float, mask=None) -> dict:
    """Ride-comfort indices of one carbody acceleration channel a [m/s²] (vertical).

    Filters run over the whole record (their start transient then lies before the window);
    the indices use the samples selected by `mask`. Returns the indices and `warnings`.
    """
    a = np.asarray(a, float)
    mask = np.ones(len(a), bool) if mask is None else np.asarray(mask, bool)
    sel = a[mask]
    duration = len(sel) * dt
    out = {"max_abs_m_s2": float(np.max(np.abs(sel))) if len(sel) else None,
           "rms_m_s2": float(np.sqrt(np.mean(sel ** 2))) if len(sel) else None,
           "sperling_Wz": None, "Wb_rms_m_s2": None, "Wk_rms_m_s2": None,
           "Cz_max_m_s2": None, "N_MV_z": None, "duration_s": duration}
    warnings = []
    if duration < COMFORT_BLOCK:
        warnings.append(f"{duration:.2f} s evaluated: the weighted RMS and EN 12299 indices need "
                        f"at least one {COMFORT_BLOCK:g} s block, Sperling Wz "
                        f"{SPERLING_MIN_DURATION:g} s (a spectrum down to {SPERLING_BAND[0]:g} "
                        "Hz); not computed")
        return {**out, "warnings": warnings}
    if duration < SPERLING_MIN_DURATION:
        warnings.append(f"{duration:.2f} s evaluated: Sperling Wz needs at least "
                        f"{SPERLING_MIN_DURATION:g} s (a spectrum down to {SPERLING_BAND[0]:g} "
                        "Hz); not computed")
    else:
        out["sperling_Wz"] = sperling(sel, dt, "vertical")
    a_b = weighted(a, dt, "Wb")[mask]
    out["Wb_rms_m_s2"] = float(np.sqrt(np.mean(a_b ** 2)))
    out["Wk_rms_m_s2"] = float(np.sqrt(np.mean(weighted(a, dt, "Wk")[mask] ** 2)))
    blocks = block_rms(a_b, dt)
    out["Cz_max_m_s2"] = float(np.max(blocks))  # largest 5 s block (C_Cz sampled per block)
    if len(blocks) >= COMFORT_BLOCKS_N_MV:
        out["N_MV_z"] = mean_comfort_vertical(a_b, dt)
    else:
        warnings.append(f"{len(blocks)} blocks of {COMFORT_BLOCK:g} s: EN 12299's mean comfort "
                        f"N_MV needs {COMFORT_BLOCKS_N_MV} (5 min); N_MV_z not computed")
    return {**out, "warnings": warnings}


# --- wheel forces --------------------------------------------------------------------------
FORCE_PERCENTILES = (1, 5, 50, 95, 99)


def lowpass(signal: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass (cutoff [Hz]) of a sampled signal (step dt [s])."""
    from scipy.signal import butter, sosfiltfilt

    if cutoff >= 0.5 / dt or len(signal) < 16:
        return signal
    sos = butter(4, cutoff, btype="low", fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, signal, axis=0)


def load_reduction(P: float, forces) -> float | None:
    """Wheel-load reduction rate ΔP/P̄ = (P̄ − min F)/P̄ [1] (P̄ the static load [N])."""
    return float((P - np.min(forces)) / P) if P else None


def wheel_indices(f, P: float, t) -> dict:
    """Static load, extremes, ΔP/P̄ and percentiles of one wheel's force record f [N]."""
    return {"static_load_N": P, "max_force_N": float(np.max(f)), "min_force_N": float(np.min(f)),
            "max_load_reduction_rate": load_reduction(P, f),
            "time_of_max_s": float(t[np.argmax(f)]),
            "percentiles_N": {f"P{q}": float(v)
                              for q, v in zip(FORCE_PERCENTILES, np.percentile(f, FORCE_PERCENTILES))}}


from .bands import channel_tables  # noqa: E402  band and one-third-octave tables of a channel


def channel_stats(x) -> dict:
    """max, min and RMS of a record (monitor quantities: m, m/s, m/s², N)."""
    return {"max": float(np.max(x)), "min": float(np.min(x)), "rms": float(np.sqrt(np.mean(x ** 2)))}


# --- the evaluation window -----------------------------------------------------------------
START_SETTLING_TIME = 0.1
"""s: how long a static start still influences the wheel forces on rough track. Measured
(CRH3 on slab track, German low-interference 1-80 m, seeds 1-3): the forces of a run differ
from those of a run started 44 m earlier by more than the support-passing level (3.0 % at
97 m/s, 2.3 % at 50 m/s) for the first 9.0-10.0 m at 97 m/s and 3.1-3.3 m at 50 m/s, i.e.
0.06-0.10 s: the bodies start in their quasi-static state, not the dynamic one (the wheels'
own impact on the sloped profile is removed by the moving start, docs/design-notes.md)."""


def evaluation_window(x_lead, x_start: float, settle: float, window=None):
    """The rows the summary evaluates and a description of the window.

    x_lead: leading-wheel position of every row [m]; settle: distance after x_start that the
    start still influences [m] (excluded by default); window: [x0, x1] of `output.evaluate`.
    Returns (mask, {"x0_m", "x1_m", "excluded_start_m", "from"}, warnings). A run shorter
    than the settling distance is evaluated whole, with a warning.
    """
    x_lead = np.asarray(x_lead, float)
    warnings = []
    x_end = float(x_lead[-1]) if len(x_lead) else x_start
    if window is not None:
        x0, x1, source = float(window[0]), float(window[1]), "output.evaluate"
        if x0 < x_start + settle:
            warnings.append(f"output.evaluate starts {x0 - x_start:.2f} m after the start, inside "
                            f"the {settle:.2f} m the start still influences: its transient is "
                            "in the indices")
    elif x_end - x_start > settle:
        x0, x1, source = x_start + settle, x_end, "default: the start's settling distance excluded"
    else:
        x0, x1, source = x_start, x_end, "the whole run (shorter than the settling distance)"
        warnings.append(f"the run ({x_end - x_start:.2f} m) is not longer than the {settle:.2f} m "
                        "the start still influences: the indices include the start transient "
                        "(run longer, or choose output.evaluate)")
    mask = (x_lead >= x0 - 1e-9) & (x_lead <= x1 + 1e-9)
    info = {"x0_m": x0, "x1_m": x1, "excluded_start_m": max(0.0, x0 - x_start), "from": source}
    return mask, info, warnings


# --- the summary's index block -------------------------------------------------------------
CARBODY_POINTS = {"front": ".carbody.a_front", "centre": ".carbody.a", "rear": ".carbody.a_rear"}


def summarize(names: list[str], time: np.ndarray, rows: np.ndarray, static_loads: dict[str, float],
              mask: np.ndarray | None = None, filter_cutoff: float | None = 20.0,
              forces: list[str] | None = None, bands=(), quantile: float = 0.99) -> dict:
    """Indices over the recorded rows (`mask` selects the rows that count, e.g. a window).

    forces: the wheel-load channels [N] (default the 2D `car.wheel[i].F`; the 3D summary's
    `car.wheel[i].left.Q` ...), each wheel's key its name without the last `.suffix`.

    Wheel-force indices are given raw and, with `filter_cutoff` [Hz], also from low-pass
    filtered forces: raw peaks include the P2 resonance (~50 Hz on slab track) that safety
    criteria usually filter out; the criterion you evaluate against says which cut-off.
    Monitor channels also get the `quantile` of |x|, statistics in `bands` [[lo, hi] Hz] and
    one-third-octave levels (cosim.bands).
    """
    if mask is None:
        mask = np.ones(len(time), bool)
    sel = rows[mask] if mask.any() else rows[:0]
    col = {n: i for i, n in enumerate(names)}
    dt = float(time[1] - time[0]) if len(time) > 1 else None
    if forces is None:
        forces = [n for n in names if ".wheel[" in n and n.endswith("].F")]
    filtered = {}  # force channel -> low-pass filtered samples (the whole record, then masked)
    if filter_cutoff and dt and forces:
        low = lowpass(np.nan_to_num(rows[:, [col[n] for n in forces]]), dt, filter_cutoff)
        filtered = {n: low[mask, k] for k, n in enumerate(forces)}
    wheels = {}
    for name in forces:
        key = name.rsplit(".", 1)[0]
        f = sel[:, col[name]]
        if not len(f):
            continue
        P = static_loads.get(key, float(np.mean(f)))
        wheels[key] = {**wheel_indices(f, P, time[mask]),
                       "static_load_from": "F_static" if key in static_loads else "mean force"}
        if filtered:
            g = filtered[name]
            wheels[key]["filtered"] = {
                "cutoff_Hz": filter_cutoff, "max_force_N": float(np.max(g)),
                "min_force_N": float(np.min(g)), "max_load_reduction_rate": load_reduction(P, g)}

    def peak(suffix):
        cols = [col[n] for n in names if n.endswith(suffix)]
        return float(np.max(np.abs(sel[:, cols]))) if cols and len(sel) else None

    out = {"wheels": wheels,
           "max_force_N": max((w["max_force_N"] for w in wheels.values()), default=None),
           "min_force_N": min((w["min_force_N"] for w in wheels.values()), default=None),
           "max_load_reduction_rate": max((w["max_load_reduction_rate"] or 0
                                           for w in wheels.values()), default=None),
           "max_carbody_acceleration_m_s2": peak(".carbody.a"),
           "rms_carbody_acceleration_m_s2": _rms(names, sel, col, ".carbody.a"),
           "max_rail_displacement_m": _peak_rail(names, sel, col)}
    if filtered and wheels:
        out["filtered"] = {
            "cutoff_Hz": filter_cutoff,
            "max_force_N": max(w["filtered"]["max_force_N"] for w in wheels.values()),
            "min_force_N": min(w["filtered"]["min_force_N"] for w in wheels.values()),
            "max_load_reduction_rate": max(w["filtered"]["max_load_reduction_rate"] or 0
                                           for w in wheels.values())}
    where: dict[str, list[str]] = {}  # warning -> the carbody points it concerns
    carbody = {}
    for car in sorted({n.split(".")[0] for n in names if n.endswith(".carbody.a")}):
        points = {}
        for point, suffix in CARBODY_POINTS.items():
            if car + suffix in col and dt and len(sel):
                c = comfort(rows[:, col[car + suffix]], dt, mask)
                for w in c.pop("warnings"):
                    where.setdefault(w, []).append(f"{car} {point}")
                points[point] = c
        carbody[car] = points
    if carbody:
        out["carbody"] = carbody
    monitors = {}
    for name in names:
        if name.startswith("monitor[") and len(sel):
            point, _, quantity = name.partition("].")
            monitors.setdefault(point + "]", {})[quantity] = {
                **channel_stats(sel[:, col[name]]),
                **channel_tables(rows[:, col[name]], dt, mask, quantity, bands, quantile)}
    if monitors:
        out["monitors"] = monitors
    out["warnings"] = [f"carbody ({', '.join(points)}): {w}" for w, points in where.items()]
    return out


def _rms(names, sel, col, suffix):
    """Largest RMS over the cars of a channel (e.g. carbody acceleration, a ride-quality measure)."""
    cols = [col[n] for n in names if n.endswith(suffix)]
    if not cols or not len(sel):
        return None
    return float(np.max(np.sqrt(np.mean(sel[:, cols] ** 2, axis=0))))


def _peak_rail(names, sel, col):
    cols = [col[n] for n in names if ".rail[" in n and n.endswith("].z")]
    return float(np.max(sel[:, cols])) if cols and len(sel) else None
