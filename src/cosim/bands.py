"""Band-limited statistics and one-third-octave spectra of recorded channels, as field data are quoted.

- Band-pass: zero-phase Butterworth, order BUTTERWORTH_ORDER per pass, run forwards and
  backwards (scipy.signal.sosfiltfilt): no phase shift, so peaks stay where they happened; the
  magnitude is squared, |H| = 1/2 (−6 dB) at the band edges, and the roll-off is that of order
  2·BUTTERWORTH_ORDER (S. Butterworth, "On the theory of filter amplifiers", Wireless Engineer 7
  (1930) 536–541; scipy.signal.butter, sosfiltfilt). A band [lo, hi] whose hi reaches the
  Nyquist frequency is a high-pass at lo; lo = 0 gives a low-pass at hi.
- Statistics of the raw signal and of each band: max |x|, RMS and the `quantile` of |x|
  (e.g. 0.99: the level exceeded 1 % of the time, robust against single spikes).
- One-third-octave band levels L = 10 log10(Σ_band PSD·df / x_ref²) [dB re x_ref] on the base-10
  bands of IEC 61260-1:2014 (centres 10^(k/10) Hz, edges centre·10^(±1/20)), from a Hann-window
  periodogram of the whole evaluated record; nominal centres as IEC 61260 rounds them (1, 1.25,
  1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8 x 10^n). A band is reported when its lower edge lies above
  BINS_PER_BAND frequency bins (it holds enough of them) and its upper edge below Nyquist.
  References of ISO 1683:2015 (Table 1): displacement 1 pm, velocity 1 nm/s, acceleration
  1 µm/s², force 1 µN. ISO 1683 has none for a force per metre: the line loads of the layers
  below the rail (`slab.F`, `base.F`, `subgrade.F`, N/m) are given in dB re 1 µN/m.
- Limits of a record: a band whose lower edge is at or above the record's Nyquist frequency
  holds nothing and is refused (BandError); one whose lower edge lies below 1/T (T: the
  evaluated record's duration) is computed but noted, since the record cannot resolve it, and
  so is one whose upper edge lies beyond the Nyquist frequency (it is a high-pass there).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .errors import CosimError

BUTTERWORTH_ORDER = 4
HALF_BAND = 10 ** 0.05  # base-10 one-third-octave edge ratio (IEC 61260-1)
BINS_PER_BAND = 8  # a band narrower than 8 periodogram bins is not reported (too few to average)
NOMINAL = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)
REFERENCES = {"a": (1e-6, "m/s2"), "v": (1e-9, "m/s"), "z": (1e-12, "m"), "F": (1e-6, "N")}
"""ISO 1683:2015 reference values by the channel's last name part (`rail.a`: acceleration)."""
LINE_LOADS = ("slab.F", "base.F", "subgrade.F")
"""Forces per metre of track [N/m] (cosim.observer.LAYER_FORCE_UNITS): dB re 1e-6 N/m."""
THIRD_OCTAVE_CSV = "third_octave.csv"


class BandError(CosimError, ValueError):
    """A frequency band a record cannot hold (says which band, the limit and the rule)."""


def reference(quantity: str) -> tuple[float, str] | None:
    """(x_ref, unit) of ISO 1683 for a monitor quantity (`rail.a`, `fastener.F`, or a full
    channel name), None if none; line loads (LINE_LOADS) in N/m."""
    if ".".join(quantity.rsplit(".", 2)[-2:]) in LINE_LOADS:
        return 1e-6, "N/m"
    return REFERENCES.get(quantity.rsplit(".", 1)[-1])


def bandpass(signal: np.ndarray, dt: float, low: float, high: float) -> np.ndarray:
    """Zero-phase Butterworth band-pass [low, high] Hz of a signal sampled every dt [s] (axis 0).

    Raises BandError for low >= high or low at or above the Nyquist frequency 1/(2 dt)."""
    from scipy.signal import butter, sosfiltfilt

    fs, nyquist = 1.0 / dt, 0.5 / dt
    if not 0 <= low < high:
        raise BandError(f"band [{low:g}, {high:g}] Hz: must be 0 <= low < high")
    if low >= nyquist:
        raise BandError(f"band [{low:g}, {high:g}] Hz: its low edge is at or above the Nyquist "
                        f"frequency {nyquist:g} Hz of a record sampled every {dt:g} s (nothing "
                        "to filter)")
    if low <= 0 and high >= nyquist:
        return np.asarray(signal, dtype=float)
    if high >= nyquist:
        sos = butter(BUTTERWORTH_ORDER, low, btype="high", fs=fs, output="sos")
    elif low <= 0:
        sos = butter(BUTTERWORTH_ORDER, high, btype="low", fs=fs, output="sos")
    else:
        sos = butter(BUTTERWORTH_ORDER, [low, high], btype="band", fs=fs, output="sos")
    x = np.asarray(signal, dtype=float)
    # scipy's default padding (as sosfiltfilt computes it) needs a longer record: a short one pads less
    default = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    pad = min(default, max(x.shape[0] - 1, 0))
    return sosfiltfilt(sos, x, axis=0, padlen=pad)


def statistics(x: np.ndarray, quantile: float) -> dict:
    """max |x|, RMS and the `quantile` of |x| of a record (its unit)."""
    a = np.abs(np.asarray(x, dtype=float))
    return {"max_abs": float(np.max(a)), "rms": float(np.sqrt(np.mean(a ** 2))),
            "quantile_abs": float(np.quantile(a, quantile))}


def band_statistics(x: np.ndarray, dt: float, bands, quantile: float,
                    mask: np.ndarray | None = None) -> list[dict]:
    """statistics() of x in each band [lo, hi] Hz, filtered over the whole record, then `mask`ed."""
    out = []
    for lo, hi in bands:
        y = bandpass(x, dt, lo, hi)
        out.append({"band_Hz": [float(lo), float(hi)],
                    **statistics(y if mask is None else y[mask], quantile)})
    return out


def nominal(k: int) -> float:
    """IEC 61260 nominal centre [Hz] of base-10 band k (exact centre 10^(k/10))."""
    return float(NOMINAL[k % 10] * 10.0 ** (k // 10))


def third_octave(x: np.ndarray, dt: float, x_ref: float) -> dict:
    """One-third-octave levels [dB re x_ref] of a record: {centre_Hz, exact_centre_Hz, level_dB}."""
    from scipy.signal import periodogram

    x = np.asarray(x, dtype=float)
    if x.size < 16:
        return {"centre_Hz": [], "exact_centre_Hz": [], "level_dB": []}
    f, psd = periodogram(x, fs=1.0 / dt, window="hann", detrend=False, scaling="density")
    df = f[1] - f[0]
    cum = np.concatenate(([0.0], np.cumsum(psd) * df))  # power below each bin's upper edge
    edges = np.concatenate((f - 0.5 * df, [f[-1] + 0.5 * df]))
    k_lo = int(np.ceil(10 * np.log10(BINS_PER_BAND * df / (HALF_BAND - 1 / HALF_BAND)) + 1e-9))
    k_hi = int(np.floor(10 * np.log10(0.5 / dt / HALF_BAND) - 1e-9))
    centres, exact, levels = [], [], []
    for k in range(k_lo, k_hi + 1):
        fc = 10.0 ** (k / 10)
        power = np.interp(fc * HALF_BAND, edges, cum) - np.interp(fc / HALF_BAND, edges, cum)
        centres.append(nominal(k))
        exact.append(fc)
        levels.append(float(10 * np.log10(max(power, 1e-300) / x_ref ** 2)))
    return {"centre_Hz": centres, "exact_centre_Hz": exact, "level_dB": levels}


def channel_tables(x: np.ndarray, dt: float | None, mask: np.ndarray, quantity: str,
                   bands, quantile: float) -> dict:
    """What the summary adds to a monitor channel: raw quantile and max |x|, `bands`, and
    `third_octave` (for quantities with an ISO 1683 reference) over the masked rows."""
    sel = x[mask]
    if not len(sel):
        return {}
    raw = statistics(sel, quantile)
    out = {"max_abs": raw["max_abs"], "quantile": quantile, "quantile_abs": raw["quantile_abs"]}
    if dt and bands:
        out["bands"] = []
        duration = len(sel) * dt
        for lo, hi in bands:
            try:
                (row,) = band_statistics(np.nan_to_num(x), dt, [[lo, hi]], quantile, mask)
            except BandError as e:  # e.g. record_every made the record's Nyquist lower
                row = {"band_Hz": [float(lo), float(hi)], "max_abs": None, "rms": None,
                       "quantile_abs": None, "note": str(e)}
            if hi > 0.5 / dt and "note" not in row:
                row["note"] = (f"the high edge {hi:g} Hz is beyond the Nyquist frequency "
                               f"{0.5 / dt:g} Hz of the record: a high-pass at {lo:g} Hz")
            if 0 < lo < 1.0 / duration and "note" not in row:
                row["note"] = (f"the low edge {lo:g} Hz is below 1/T = {1.0 / duration:.3g} Hz of "
                               f"the {duration:.3g} s evaluated: the record cannot resolve it")
            out["bands"].append(row)
    ref = reference(quantity)
    if dt and ref is not None:
        out["third_octave"] = {"reference": ref[0], "unit": f"dB re {ref[0]:g} {ref[1]}",
                               **third_octave(np.nan_to_num(sel), dt, ref[0])}
    return out


def write_third_octave_csv(path: Path, summary: dict) -> Path | None:
    """third_octave.csv: nominal centre [Hz], then one column per monitor channel [dB re ref]."""
    columns = {}
    for point, quantities in (summary.get("monitors") or {}).items():
        for q, stats in quantities.items():
            t = stats.get("third_octave") if isinstance(stats, dict) else None
            if t and t["centre_Hz"]:
                columns[f"{point}.{q} [{t['unit']}]"] = dict(zip(t["centre_Hz"], t["level_dB"]))
    if not columns:
        return None
    centres = sorted({c for col in columns.values() for c in col})
    tmp = Path(path).with_name("." + Path(path).name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["centre [Hz]", *columns])
        for c in centres:
            w.writerow([f"{c:g}", *(f"{col[c]:.2f}" if c in col else "" for col in columns.values())])
    tmp.replace(path)
    return Path(path)
