"""`cosim compare`: a simulated channel beside a field measurement, raw and in bands.

The measured file is a CSV of two columns (one header row and '#' comments allowed):

- a time history: time [s], value (in the channel's SI unit, e.g. m/s² for `rail.a`); or, with
  align = "position", the leading wheel's distance past the measuring point [m], value;
- a spectrum: one-third-octave band centre [Hz], level [dB re the ISO 1683 reference of the
  channel] (a header naming Hz or frequency, or kind = "spectrum").

Alignment of a time history: align = "time" puts it on the simulated time axis after a shift
[s] added to the measured times, given or found (shift = "auto") as the lag of largest
cross-correlation of the two records on the simulated time grid; align = "position" puts both
on the axis "leading wheel past the monitor point" [m] (the simulated one from the leading
wheel's position and the monitor's x in the summary), so a different speed does not blur it.

Statistics (cosim.bands): max |x|, RMS and the quantile of |x|, raw and per band, over the
interval both records cover, with the difference measured − simulated; and both one-third-
octave spectra with their difference per band. Writes a plot, returns a report dictionary.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .bands import band_statistics, reference, statistics, third_octave
from .errors import CosimError
from .irregularity.measured import read_rows

ALIGN = ("time", "position")
KINDS = ("auto", "time", "spectrum")


class CompareError(CosimError):
    """A results directory, channel or measured file that cannot be compared (says why)."""


def load_simulated(results: Path, channel: str) -> dict:
    """{time [s], value, x_lead [m], monitor_x [m] or None, unit, window [s, s]} of a run's channel."""
    results = Path(results)
    summary = {}
    if (results / "summary.json").is_file():
        try:
            summary = json.loads((results / "summary.json").read_text())
        except (ValueError, OSError) as e:
            raise CompareError(f"{results / 'summary.json'}: not a readable summary ({e})") from None
    names, data = _read_timeseries(results)
    if channel not in names:
        close = [n for n in names if n.split(".")[-1] == channel.split(".")[-1]][:8]
        raise CompareError(f"--channel {channel!r}: not in {results}'s time series"
                           + (f" (channels of that kind: {', '.join(close)})" if close else ""))
    lead = next((n for n in names if n.endswith(".wheel[1].x")), None)
    monitor_x = None
    if channel.startswith("monitor["):
        i = int(channel[len("monitor["):channel.index("]")]) - 1
        mons = (summary.get("resolved_scenario") or {}).get("track", {}).get("monitors") or []
        if i < len(mons):
            m = mons[i]
            monitor_x = float(m["x"] if isinstance(m, dict) else m)
    time, value = data["time"], data[channel]
    ev = summary.get("evaluation") or {}
    window = (float(time[0]), float(time[-1]))
    if lead is not None and "x0_m" in ev:  # the summary's window: the start transient left out
        x = data[lead]
        inside = np.flatnonzero((x >= ev["x0_m"] - 1e-9) & (x <= ev["x1_m"] + 1e-9))
        if inside.size:
            window = (float(time[inside[0]]), float(time[inside[-1]]))
    return {"time": time, "value": value, "x_lead": data[lead] if lead else None,
            "monitor_x": monitor_x, "unit": data.get("_unit", {}).get(channel, ""), "window": window}


def _read_timeseries(results: Path) -> tuple[list[str], dict]:
    h5, csv_path = results / "timeseries.h5", results / "timeseries.csv"
    if h5.is_file():
        import h5py

        with h5py.File(h5, "r") as f:
            g = f["channels"]
            names = list(g)
            data = {n: np.asarray(g[n]) for n in names}
            data["time"] = np.asarray(f["time"])
            data["_unit"] = {n: str(g[n].attrs.get("unit", "")) for n in names}
        return names, data
    if csv_path.is_file():
        with open(csv_path) as f:
            header = f.readline().rstrip("\n").split(",")
        cols = [h.rsplit(" [", 1)[0] for h in header]
        rows = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
        data = {n: rows[:, i] for i, n in enumerate(cols)}
        data["_unit"] = {n: h.rsplit(" [", 1)[1].rstrip("]") for n, h in zip(cols, header) if " [" in h}
        return cols[1:], data
    raise CompareError(f"{results}: no timeseries.h5 or timeseries.csv (not a results directory "
                       "of `cosim run`)")


def load_measured(path: Path, kind: str = "auto") -> dict:
    """{kind: 'time' | 'spectrum', axis, value} of a measured CSV (module docstring)."""
    if kind not in KINDS:
        raise CompareError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
    path = Path(path)
    try:
        rows = read_rows(path)
    except ValueError as e:
        raise CompareError(f"measured file: {e}") from None
    axis, value, header = [], [], ""
    for j, (lineno, line, cells) in enumerate(rows):
        try:
            a, v = float(cells[0]), float(cells[1])
        except (ValueError, IndexError):
            if j == 0:
                header = line.lower()
                continue
            raise CompareError(f"{path}: line {lineno}: {line!r}: needs two numbers") from None
        axis.append(a)
        value.append(v)
    if len(axis) < 2:
        raise CompareError(f"{path}: needs at least 2 rows of data")
    axis, value = np.array(axis), np.array(value)
    if kind == "auto":
        kind = "spectrum" if ("hz" in header or "freq" in header) else "time"
        if kind == "time" and _looks_like_band_centres(axis):
            raise CompareError(f"{path}: the first column ({axis[0]:g} ... {axis[-1]:g}) looks like "
                               "one-third-octave band centres [Hz], but no header names Hz: "
                               "give --kind spectrum (or --kind time for a time history)")
    if not (np.all(np.isfinite(axis)) and np.all(np.isfinite(value))):
        raise CompareError(f"{path}: values must be finite numbers")
    if kind == "time" and np.any(np.diff(axis) <= 0):
        k = int(np.argmax(np.diff(axis) <= 0))
        raise CompareError(f"{path}: the first column must increase strictly (row {k + 2})")
    return {"kind": kind, "axis": axis, "value": value}


def _looks_like_band_centres(axis: np.ndarray) -> bool:
    """Every value within a sixth of a band of a base-10 one-third-octave centre, increasing,
    spanning at least 3 bands (a time history sampled like that is implausible)."""
    if axis.size < 3 or np.any(axis <= 0) or np.any(np.diff(axis) <= 0):
        return False
    k = 10 * np.log10(axis)
    return bool(np.all(np.abs(k - np.round(k)) < 1 / 6) and np.round(k[-1] - k[0]) >= 2)


MAX_SHIFT_SAMPLES = 20_000_000
"""Samples of the measured record on the simulated time grid that `shift = auto` correlates
(160 MB); a longer record gets a clear error instead of a memory failure."""


def find_shift(t: np.ndarray, sim: np.ndarray, t_meas: np.ndarray, meas: np.ndarray) -> float:
    """Shift [s] to add to the measured times for the largest cross-correlation with `sim`."""
    dt = t[1] - t[0]
    n_grid = (t_meas[-1] - t_meas[0]) / dt
    if n_grid > MAX_SHIFT_SAMPLES:
        raise CompareError(f"--shift auto: the measured record spans {t_meas[-1] - t_meas[0]:.4g} s, "
                           f"{n_grid:.3g} steps of the run's {dt:g} s (at most {MAX_SHIFT_SAMPLES:.0e}): "
                           "cut it to the train's passage or give --shift SECONDS")
    grid_t = np.arange(t_meas[0], t_meas[-1], dt)
    m = np.interp(grid_t, t_meas, meas) - np.mean(meas)
    s = sim - np.mean(sim)
    n = 1 << int(np.ceil(np.log2(len(s) + len(m))))
    xc = np.fft.irfft(np.fft.rfft(s, n) * np.conj(np.fft.rfft(m, n)), n)
    lag = int(np.argmax(xc))
    lag = lag - n if lag > n // 2 else lag  # sim[i + lag] ~ m[i]
    return float(t[0] + lag * dt - grid_t[0])


def compare(results, measured, channel: str, bands=(), quantile: float = 0.99,
            align: str = "time", shift="auto", kind: str = "auto", out: Path | None = None) -> dict:
    """Compare `channel` of the run in `results` with the `measured` CSV; write a plot into
    `out` (default RESULTS/plots) and return the report (statistics, spectra, shift, plot)."""
    if align not in ALIGN:
        raise CompareError(f"--align {align!r}: must be one of {', '.join(ALIGN)}")
    for lo, hi in bands:
        if not 0 <= lo < hi:
            raise CompareError(f"--band {lo:g} {hi:g}: must be 0 <= low < high [Hz]")
    if not 0 < quantile < 1:
        raise CompareError(f"--quantile {quantile:g}: must be between 0 and 1")
    if shift != "auto":
        try:
            shift = float(shift)
        except (TypeError, ValueError):
            raise CompareError(f"--shift {shift!r}: must be a number [s] or 'auto'") from None
    sim = load_simulated(Path(results), channel)
    mea = load_measured(Path(measured), kind)
    t, y = sim["time"], sim["value"]
    dt = float(t[1] - t[0])
    w = (t >= sim["window"][0]) & (t <= sim["window"][1])
    report = {"channel": channel, "unit": sim["unit"], "measured": str(measured),
              "kind": mea["kind"], "quantile": quantile, "align": align}
    ref = reference(channel)
    if mea["kind"] == "spectrum":
        if ref is None:
            raise CompareError(f"--channel {channel!r}: no ISO 1683 reference level for a spectrum")
        s = third_octave(np.nan_to_num(y[w]), dt, ref[0])
        sim_levels = dict(zip(s["centre_Hz"], s["level_dB"]))
        rows = [{"centre_Hz": float(c), "simulated_dB": sim_levels[_nearest(sim_levels, c)],
                 "measured_dB": float(v)} for c, v in zip(mea["axis"], mea["value"])
                if _nearest(sim_levels, c) is not None]
        for r in rows:
            r["difference_dB"] = r["measured_dB"] - r["simulated_dB"]
        report.update(third_octave=rows, reference=ref[0], reference_unit=ref[1])
        report["plot"] = str(_plot_spectrum(report, out or Path(results) / "plots"))
        return report
    # a time history: on the simulated time axis (align = time) or on the position axis
    if align == "position":
        if sim["x_lead"] is None or sim["monitor_x"] is None:
            raise CompareError(f"--align position: {channel!r} needs a monitor channel and the "
                               "run's summary.json (the monitor's x) and leading-wheel positions")
        axis_sim = sim["x_lead"] - sim["monitor_x"]
        t_meas = np.interp(mea["axis"], axis_sim, t)  # the times the train was at those positions
        report["shift_s"] = None
    else:
        if shift == "auto":
            shift = find_shift(t[w], y[w], mea["axis"], mea["value"])
        t_meas = mea["axis"] + float(shift)
        report["shift_s"] = float(shift)
    lo_t, hi_t = max(sim["window"][0], t_meas[0]), min(sim["window"][1], t_meas[-1])
    if hi_t <= lo_t:
        raise CompareError(f"{measured}: covers no time of the run's evaluated window "
                           f"[{sim['window'][0]:.4g}, {sim['window'][1]:.4g}] s after alignment")
    eps = 1e-6 * dt  # round-off of a shift: the same samples on both sides
    ws = (t >= lo_t - eps) & (t <= hi_t + eps)
    dtm = float(np.median(np.diff(t_meas)))
    wm = (t_meas >= lo_t - eps) & (t_meas <= hi_t + eps)
    report["interval_s"] = [float(lo_t), float(hi_t)]
    table = [{"band_Hz": "raw", "simulated": statistics(y[ws], quantile),
              "measured": statistics(mea["value"][wm], quantile)}]
    for lo, hi in bands:
        for who, step in (("simulated", dt), ("measured", dtm)):
            if lo >= 0.5 / step:
                raise CompareError(f"--band {lo:g} {hi:g}: at or above the Nyquist frequency "
                                   f"{0.5 / step:g} Hz of the {who} record (sampled every "
                                   f"{step:.4g} s)")
    # like with like: a band beyond the slower record's Nyquist frequency ends there for both
    common = _clip(bands, max(dt, dtm))
    for (lo, hi), (lo_c, hi_c), a, b in zip(
            bands, common, band_statistics(np.nan_to_num(y), dt, common, quantile, ws),
            band_statistics(mea["value"], dtm, common, quantile, wm)):
        row = {"band_Hz": [float(lo_c), float(hi_c)], "simulated": _stats(a), "measured": _stats(b)}
        if hi_c < hi:
            row["requested_Hz"] = [float(lo), float(hi)]
        table.append(row)
    for row in table:
        row["difference"] = {k: row["measured"][k] - row["simulated"][k] for k in row["simulated"]}
    report["statistics"] = table
    if ref is not None:
        a = third_octave(np.nan_to_num(y[ws]), dt, ref[0])
        b = third_octave(mea["value"][wm], dtm, ref[0])
        mb = dict(zip(b["centre_Hz"], b["level_dB"]))
        report["third_octave"] = [{"centre_Hz": c, "simulated_dB": L, "measured_dB": mb[c],
                                   "difference_dB": mb[c] - L}
                                  for c, L in zip(a["centre_Hz"], a["level_dB"]) if c in mb]
        report["reference"], report["reference_unit"] = ref
    report["plot"] = str(_plot_time(report, t[ws], y[ws], t_meas[wm], mea["value"][wm],
                                    out or Path(results) / "plots"))
    return report


def _stats(row: dict) -> dict:
    return {k: row[k] for k in ("max_abs", "rms", "quantile_abs")}


def _clip(bands, dt):
    """Bands for a record sampled every dt: an upper edge beyond its Nyquist ends there (a
    high-pass at the lower edge)."""
    return [[float(lo), float(min(hi, 0.5 / dt))] for lo, hi in bands]


def _nearest(levels: dict, c: float):
    """The centre in `levels` within a sixth of a band of c [Hz], or None."""
    if not levels:
        return None
    best = min(levels, key=lambda k: abs(np.log10(k / c)))
    return best if abs(np.log10(best / c)) < 1 / 60 + 0.01 else None


def _plot_name(report, what: str) -> str:
    return f"compare_{report['channel'].replace('[', '').replace(']', '').replace('.', '_')}_{what}.png"


def _plot_time(report, ts, ys, tm, ym, folder: Path) -> Path:
    from .plots import _figure

    plt = _figure()
    folder.mkdir(parents=True, exist_ok=True)
    n = 2 if report.get("third_octave") else 1
    fig, axes = plt.subplots(n, 1, figsize=(9, 3.4 * n), squeeze=False)
    ax = axes[0, 0]
    ax.plot(tm, ym, lw=0.6, label="measured", color="tab:red", alpha=0.8)
    ax.plot(ts, ys, lw=0.6, label="simulated", color="tab:blue", alpha=0.8)
    shift = report.get("shift_s")
    ax.set(xlabel="time [s]" + (f" (measured shifted by {shift:+.4g} s)" if shift else ""),
           ylabel=f"{report['channel']} [{report['unit']}]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if n == 2:
        _spectrum_axes(axes[1, 0], report)
    fig.tight_layout()
    path = folder / _plot_name(report, "time")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _spectrum_axes(ax, report):
    rows = report["third_octave"]
    c = [r["centre_Hz"] for r in rows]
    ax.semilogx(c, [r["measured_dB"] for r in rows], "o-", ms=3, color="tab:red", label="measured")
    ax.semilogx(c, [r["simulated_dB"] for r in rows], "o-", ms=3, color="tab:blue", label="simulated")
    ax.set(xlabel="one-third-octave band centre [Hz]",
           ylabel=f"level [dB re {report['reference']:g} {report['reference_unit']}]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")


def _plot_spectrum(report, folder: Path) -> Path:
    from .plots import _figure

    plt = _figure()
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 3.8))
    _spectrum_axes(ax, report)
    ax.set_title(report["channel"])
    fig.tight_layout()
    path = folder / _plot_name(report, "spectrum")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def format_report(report: dict) -> str:
    """The statistics side by side, as `cosim compare` prints them."""
    lines = [f"{report['channel']} [{report['unit']}] vs {report['measured']}"]
    if report.get("shift_s") is not None:
        lines.append(f"measured times shifted by {report['shift_s']:+.6g} s")
    if "statistics" in report:
        q = report["quantile"]
        lines.append(f"{'band [Hz]':>16} {'':>10} {'max |x|':>12} {'RMS':>12} {f'q{q:g} |x|':>12}")
        for row in report["statistics"]:
            band = "raw" if row["band_Hz"] == "raw" else f"{row['band_Hz'][0]:g}-{row['band_Hz'][1]:g}"
            if "requested_Hz" in row:
                lines.append(f"{'':>16} (band {row['requested_Hz'][0]:g}-{row['requested_Hz'][1]:g} "
                             "Hz asked: it ends at the Nyquist frequency of the slower record)")
            for who in ("simulated", "measured", "difference"):
                s = row[who]
                lines.append(f"{band if who == 'simulated' else '':>16} {who:>10} "
                             f"{s['max_abs']:12.4g} {s['rms']:12.4g} {s['quantile_abs']:12.4g}")
    if report.get("third_octave"):
        lines.append(f"one-third-octave levels [dB re {report['reference']:g} "
                     f"{report['reference_unit']}]: centre [Hz], "
                     "simulated, measured, difference")
        for r in report["third_octave"]:
            lines.append(f"{r['centre_Hz']:>10g} {r['simulated_dB']:8.1f} {r['measured_dB']:8.1f} "
                         f"{r['difference_dB']:+8.1f}")
    lines.append(f"plot: {report['plot']}")
    return "\n".join(lines)
