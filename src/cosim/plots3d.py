"""Plots of a 3D run: per car the wheel loads Q, lateral forces Y and derailment coefficients
Y/Q of every wheel against the wheelset's position; the wheelsets' lateral displacement and
lateral force H; the rails at the wheels (lateral displacement, gauge widening, roll)."""
from __future__ import annotations

from pathlib import Path


from .plots import _figure

PLOTS_3D = ("wheel_forces_3d.png", "wheelset_lateral.png", "rails_3d.png")


def write_plots3d(out: Path, recorder, summary: dict | None = None) -> list[Path]:
    plt = _figure()
    folder = Path(out) / "plots"
    folder.mkdir(parents=True, exist_ok=True)
    time, rows = recorder.table()
    col = {n: i for i, n in enumerate(recorder.names)}

    def ch(name):
        return rows[:, col[name]]

    cars = sorted({n.split(".")[0] for n in recorder.names if n.startswith("car")}, key=lambda c: int(c[3:]))
    files = []

    def save(fig, name):
        path = folder / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)

    def wheelsets():  # (car, i, position of the wheelset) over the train
        for car in cars:
            i = 1
            while f"{car}.wheelset[{i}].x" in col:
                yield car, i, ch(f"{car}.wheelset[{i}].x")
                i += 1

    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for car, i, x in wheelsets():
        for side, style in (("left", "-"), ("right", "--")):
            key = f"{car}.wheel[{i}].{side}"
            for ax, q, scale in zip(axes, ("Q", "Y", "YQ"), (1e-3, 1e-3, 1.0)):
                ax.plot(x, ch(f"{key}.{q}") * scale, style, lw=0.8, label=f"{car} w{i} {side}")
    for ax, label in zip(axes, ("Q: vertical wheel load [kN]", "Y: lateral force on the rail, +y [kN]",
                                "Y/Q: derailment coefficient (outward +) [-]")):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=4)
    axes[-1].set_xlabel("wheelset position x [m]")
    save(fig, PLOTS_3D[0])

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True, constrained_layout=True)
    for car, i, x in wheelsets():
        axes[0].plot(x, ch(f"{car}.wheelset[{i}].y") * 1e3, lw=0.8, label=f"{car} wheelset {i}")
        axes[1].plot(x, ch(f"{car}.wheelset[{i}].H") * 1e-3, lw=0.8)
    axes[0].set_ylabel("wheelset lateral displacement [mm]")
    axes[1].set_ylabel("H = Y_left + Y_right [kN]")
    axes[1].set_xlabel("wheelset position x [m]")
    axes[0].legend(fontsize=7, ncol=4)
    for ax in axes:
        ax.grid(alpha=0.3)
    save(fig, PLOTS_3D[1])

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    for car, i, x in wheelsets():
        for side, style in (("left", "-"), ("right", "--")):
            axes[0].plot(x, ch(f"{car}.wheel[{i}].{side}.rail.y") * 1e3, style, lw=0.8,
                         label=f"{car} w{i} {side}")
            axes[2].plot(x, ch(f"{car}.wheel[{i}].{side}.rail.roll") * 1e3, style, lw=0.8)
        axes[1].plot(x, ch(f"{car}.wheelset[{i}].gauge_widening") * 1e3, lw=0.8)
    for ax, label in zip(axes, ("rail lateral displacement [mm]", "gauge widening [mm]",
                                "rail roll [mrad]")):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=4)
    axes[-1].set_xlabel("wheelset position x [m]")
    save(fig, PLOTS_3D[2])
    return files
