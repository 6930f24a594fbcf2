"""Plots of a run and of a sweep (matplotlib, no screen needed).

A run: wheel-rail forces against position with the static load and the low-pass filtered
force, wheel and rail displacements against position, carbody acceleration against position
(front, centre, rear) and its spectrum with the comfort weightings, the monitor points
(rail and slab/sleeper acceleration, fastener force) against the train's position, the
irregularity at the wheels and the synthesized profiles' PSD against their target spectra.
Channels of a car are plotted against the position of that car's leading wheel.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _figure():
    import matplotlib

    matplotlib.use("Agg")  # files only: works on machines without a display
    import matplotlib.pyplot as plt

    return plt


class _Run:
    """Column access to a record: channels of a car, the car's position, its static loads."""

    def __init__(self, recorder, summary: dict | None):
        self.names = list(recorder.names)
        self.time, self.rows = recorder.table()
        self.col = {n: i for i, n in enumerate(self.names)}
        self.summary = summary or {}
        self.cars = sorted({n.split(".")[0] for n in self.names if n.startswith("car")},
                           key=lambda c: int(c[3:]))
        self.dt = float(self.time[1] - self.time[0]) if len(self.time) > 1 else None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.rows[:, self.col[name]]

    def has(self, name: str) -> bool:
        return name in self.col

    def wheels(self, car: str) -> list[int]:
        out, i = [], 1
        while self.has(f"{car}.wheel[{i}].F"):
            out.append(i)
            i += 1
        return out

    def x(self, car: str) -> np.ndarray:
        """Position of the car's leading wheel [m]."""
        return self[f"{car}.wheel[1].x"]

    def static_load(self, key: str) -> float | None:
        w = self.summary.get("wheels", {}).get(key)
        return w["static_load_N"] if w else None


def write_plots(out: Path, recorder, summary: dict | None = None, plan=None,
                filter_cutoff: float | None = 20.0) -> list[Path]:
    """plots/*.png of a run; `summary` adds the static loads, `plan` the irregularity PSD."""
    plt = _figure()
    folder = Path(out) / "plots"
    folder.mkdir(parents=True, exist_ok=True)
    run = _Run(recorder, summary)
    written = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(folder / name, dpi=110)
        plt.close(fig)
        written.append(folder / name)

    _forces(plt, run, filter_cutoff, save)
    _displacements(plt, run, save)
    _carbody(plt, run, save)
    _monitors(plt, run, save)
    _third_octave(plt, run, save)
    _irregularity(plt, run, save)
    if plan is not None:
        _irregularity_psd(plt, plan, save)
    return written


def _forces(plt, run, cutoff, save):
    """Wheel-rail force of each wheel against its own position; static load; filtered force."""
    from .indices import lowpass

    fig, axes = plt.subplots(len(run.cars), 1, figsize=(9, 3.2 * len(run.cars)), squeeze=False)
    for ax, car in zip(axes[:, 0], run.cars):
        for i in run.wheels(car):
            F, x = run[f"{car}.wheel[{i}].F"], run[f"{car}.wheel[{i}].x"]
            line, = ax.plot(x, F / 1e3, lw=0.6, alpha=0.7, label=f"wheel {i}")
            if cutoff and run.dt:
                ax.plot(x, lowpass(np.nan_to_num(F), run.dt, cutoff) / 1e3, lw=1.4,
                        color=line.get_color(), label=f"wheel {i}, {cutoff:g} Hz low-pass")
            P = run.static_load(f"{car}.wheel[{i}]")
            if P is not None and i == 1:
                ax.axhline(P / 1e3, color="k", lw=0.8, ls="--", label="static load P̄")
        ax.set(xlabel="wheel position x [m]", ylabel="wheel-rail force [kN]", title=car)
        ax.legend(fontsize=6, ncol=4)
        ax.grid(alpha=0.3)
    save(fig, "wheel_forces.png")


def _displacements(plt, run, save):
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for car in run.cars:
        x = run[f"{car}.wheel[1].x"]
        ax.plot(x, run[f"{car}.wheel[1].z"] * 1e3, lw=0.8, label=f"{car} wheel 1")
        ax.plot(x, run[f"{car}.rail[1].z"] * 1e3, lw=0.8, ls="--", label=f"{car} rail under wheel 1")
    ax.set(xlabel="position of wheel 1 [m]", ylabel="displacement (down) [mm]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    save(fig, "displacements.png")


CARBODY_POINTS = (("a_front", "front"), ("a", "centre"), ("a_rear", "rear"))


def _carbody(plt, run, save):
    """Carbody acceleration (front, centre, rear) against position, and its spectrum."""
    from .indices import WEIGHTINGS, sperling_weighting

    cars = [c for c in run.cars if run.has(f"{c}.carbody.a")]
    if not cars:
        return
    fig, axes = plt.subplots(len(cars), 1, figsize=(9, 3 * len(cars)), squeeze=False)
    for ax, car in zip(axes[:, 0], cars):
        for q, label in CARBODY_POINTS:
            if run.has(f"{car}.carbody.{q}"):
                ax.plot(run.x(car), run[f"{car}.carbody.{q}"], lw=0.8, label=label)
        ax.set(xlabel=f"position of {car} wheel 1 [m]", ylabel="vertical acceleration [m/s²]",
               title=f"{car} carbody (down positive)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    save(fig, "carbody.png")
    if not run.dt or len(run.time) < 16:
        return
    fig, ax = plt.subplots(figsize=(9, 4))
    for car in cars:
        a = np.nan_to_num(run[f"{car}.carbody.a"])
        f = np.fft.rfftfreq(len(a), run.dt)[1:]
        amp = 2 * np.abs(np.fft.rfft(a))[1:] / len(a)
        ax.loglog(f, amp, lw=0.8, label=f"{car} centre: amplitude spectrum")
        ax.loglog(f, amp * np.abs(WEIGHTINGS["Wb"].response(f)), lw=0.8,
                  label=f"{car} centre: W_b-weighted (EN 12299)")
    fw = np.logspace(-1, np.log10(min(100.0, 0.5 / run.dt)), 200)
    ax2 = ax.twinx()
    ax2.semilogx(fw, np.abs(WEIGHTINGS["Wb"].response(fw)), "k--", lw=1, label="W_b")
    ax2.semilogx(fw, (sperling_weighting(fw) / fw) ** (1 / 3) / np.max(
        (sperling_weighting(fw) / fw) ** (1 / 3)), "k:", lw=1, label="Sperling (F/f)^1/3, scaled")
    ax2.set_ylabel("weighting [1]")
    ax.set(xlabel="frequency [Hz]", ylabel="acceleration amplitude [m/s²]",
           xlim=(max(f[0], 0.1), min(f[-1], 200.0)),
           title=f"record {run.time[-1] - run.time[0]:.2f} s: lines below {1 / max(run.time[-1] - run.time[0], 1e-9):.2g} Hz are not resolved")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=7, loc="lower left")
    ax.grid(alpha=0.3, which="both")
    save(fig, "carbody_spectrum.png")


MONITOR_LABELS = {"rail.a": "rail acceleration [m/s²]", "slab.a": "slab/sleeper acceleration [m/s²]",
                  "fastener.F": "fastener force [kN]", "rail.z": "rail displacement [mm]",
                  "slab.z": "slab/sleeper displacement [mm]", "rail.v": "rail velocity [m/s]",
                  # layer monitors ({x, layer}): the layers below the slab, and a bridge's girder
                  "base.a": "base acceleration [m/s²]", "base.z": "base displacement [mm]",
                  "subgrade.a": "subgrade-surface acceleration [m/s²]",
                  "subgrade.z": "subgrade-surface displacement [mm]",
                  "girder.a": "girder acceleration [m/s²]", "girder.z": "girder displacement [mm]"}
MONITOR_SCALE = {"fastener.F": 1e-3, "rail.z": 1e3, "slab.z": 1e3, "base.z": 1e3, "subgrade.z": 1e3,
                 "girder.z": 1e3}


def _monitors(plt, run, save):
    """Each monitor's quantities against the position of the train's leading wheel."""
    points = sorted({n.split("].")[0] + "]" for n in run.names if n.startswith("monitor[")})
    if not points:
        return
    quantities = [q for q in MONITOR_LABELS if any(run.has(f"{p}.{q}") for p in points)]
    if not quantities:
        return
    fig, axes = plt.subplots(len(quantities), 1, figsize=(9, 2.6 * len(quantities)),
                             squeeze=False, sharex=True)
    x = run.x(run.cars[0])
    for ax, q in zip(axes[:, 0], quantities):
        for p in points:
            if run.has(f"{p}.{q}"):
                ax.plot(x, run[f"{p}.{q}"] * MONITOR_SCALE.get(q, 1.0), lw=0.7, label=p)
        ax.set(ylabel=MONITOR_LABELS[q])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(f"position of {run.cars[0]} wheel 1 [m] (the train passing the monitors)")
    save(fig, "monitors.png")


def _third_octave(plt, run, save):
    """One plot per monitor quantity: its one-third-octave levels (summary, cosim.bands) at every point."""
    tables: dict[str, dict] = {}
    for point, quantities in (run.summary.get("monitors") or {}).items():
        for q, stats in quantities.items():
            t = stats.get("third_octave") if isinstance(stats, dict) else None
            if t and t["centre_Hz"]:
                tables.setdefault(q, {})[point] = t
    for q, points in tables.items():
        fig, ax = plt.subplots(figsize=(9, 3.8))
        for point, t in points.items():
            ax.semilogx(t["exact_centre_Hz"], t["level_dB"], marker="o", ms=3, lw=1, label=point)
        unit = next(iter(points.values()))["unit"]
        ax.set(xlabel="one-third-octave band centre [Hz]", ylabel=f"{q} level [{unit}]",
               title=f"{q}: one-third-octave levels over the evaluated run")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        save(fig, f"third_octave_{q.replace('.', '_')}.png")


def _irregularity(plt, run, save) -> bool:
    """The irregularity (rail and wheel defects) at each wheel of the first car that has one;
    no figure (False) on a perfectly smooth track with round wheels: a flat zero line says
    nothing."""
    car = run.cars[0]
    wheels = [i for i in run.wheels(car) if run.has(f"{car}.irregularity[{i}]")
              and np.any(np.nan_to_num(run[f"{car}.irregularity[{i}]"]) != 0)]
    if not wheels:
        return False
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for i in wheels:
        ax.plot(run[f"{car}.wheel[{i}].x"], run[f"{car}.irregularity[{i}]"] * 1e3, lw=0.8,
                label=f"wheel {i}")
    ax.set(xlabel="wheel position x [m]", ylabel="irregularity at the wheel (down) [mm]",
           title=f"{car}: rail irregularity and wheel defects under each wheel")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    save(fig, "irregularity.png")
    return True


def _irregularity_psd(plt, plan, save):
    """The synthesized random profiles' PSD (Welch) against their target spectra."""
    from scipy.signal import welch

    from .irregularity.psd_profile import PSDProfile

    profiles = [t for t in getattr(plan.irregularity, "rail_terms", []) if isinstance(t, PSDProfile)]
    if not profiles:
        return
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for p in profiles:
        n = min(len(p.eta), max(256, int(4 * p.wavelength_max / p.dx)))
        f, S_f = welch(p.eta, fs=1 / p.dx, nperseg=n)  # one-sided, m²/(1/m)
        band = (f >= 1 / p.wavelength_max) & (f <= 1 / p.wavelength_min)
        name = getattr(p.spectrum, "name", "spectrum")
        line, = ax.loglog(f[band], S_f[band], lw=0.8, label=f"{name}, seed {p.seed}: synthesized (Welch)")
        target = p.scale ** 2 * 2 * np.pi * p.spectrum.S(2 * np.pi * f[band])  # S(Ω) dΩ = S_f df
        ax.loglog(f[band], target, "--", color=line.get_color(), lw=1.5, label=f"{name}: target")
    ax.set(xlabel="spatial frequency [1/m] (wavelength = 1/f)", ylabel="PSD [m²/(1/m)]",
           title="irregularity: synthesized profile against its target spectrum")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    save(fig, "irregularity_psd.png")
