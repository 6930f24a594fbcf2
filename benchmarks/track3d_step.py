"""Cost of a macro step of the two-rail track (TrackModel3D) against the one-rail track, measured
in one run: the exact scheme's prediction at the contacts plus the step, one car (4 wheels per
rail) at 83 m/s on 200 m of slab track, dt = 1e-4 s.

    python benchmarks/track3d_step.py [--fmu]

Prints the median us per macro step of: the 2D TrackModel (one rail), the 3D model (two rails,
vertical + lateral) through its compiled two-rail path (rail_pair.py) and through the per-rail
path it replaces (model3d.Rail3D: four models' passes), and the ratios 3D / 2D and
3D / (2 x 2D) (what the lateral model adds per rail). With --fmu also both built FMUs under fmpy with an exact-scheme master's traffic (set the
positions, read the prediction of the used slots, set the forces, do_step, read the outputs).
The shared machine's load average is printed beside them: other jobs make the numbers noisy.
"""
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "fmus" / "common"), str(ROOT / "fmus" / "track"), str(ROOT / "benchmarks")]

from tti_track import TrackModel, preset  # noqa: E402
from tti_track.model3d import TrackModel3D  # noqa: E402
from track_step import median_us  # noqa: E402  (the sibling benchmark's timer)

DT, V, LENGTH = 1e-4, 83.0, 200.0
X0 = 60.0 + np.array([0.0, 2.5, 17.5, 20.0])


def main():
    spec = preset("slab", length=LENGTH)
    m2 = TrackModel(spec)
    m3, per_rail = TrackModel3D(spec), TrackModel3D(spec)
    per_rail._pair = None  # the per-rail path (what a layout the pair cannot take runs)
    F = np.full(4, 70e3)
    x3 = lambda i: np.stack([X0, X0]) + V * i * DT
    e3 = np.array([[0.01, 0.005, -0.01, 0.0], [-0.01, 0.0, 0.004, 0.002]])
    F3, Fy3 = np.stack([F, F]), np.array([[3e3, -1e3, 0.0, 2e3], [-3e3, 1e3, 0.5e3, 0.0]])
    m2.static_solve(X0, F)
    for m in (m3, per_rail):
        m.static_solve(x3(0), e3, F3, Fy3)

    def step2(i):
        x = X0 + V * i * DT
        m2.predict(x, DT)
        m2.step(x, F, DT)

    def stepper(m):
        def step3(i):
            x = x3(i)
            m.predict(x, e3, DT)
            m.step(x, e3, F3, Fy3, DT)
        return step3

    load = os.getloadavg()[0]
    t2, t3, tr = median_us(step2), median_us(stepper(m3)), median_us(stepper(per_rail))
    print(f"200 m slab track, 4 contacts per rail, predict + step (load average {load:.2f}):")
    print(f"  2D one rail     {t2:7.0f} us")
    print(f"  3D two rails    {t3:7.0f} us   3D/2D = {t3 / t2:.2f}   3D/(2 x 2D) = {t3 / (2 * t2):.2f}")
    print(f"  3D per rail     {tr:7.0f} us   (the path before rail_pair.py: {tr / t3:.2f} x the two-rail path)")


def fmu_traffic():
    """us per macro step through fmpy: 4 contacts per rail, the exact scheme's reads."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from cosim.build import build_fmu

    def slave(name):
        path = build_fmu(name)
        md = read_model_description(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu.setReal([vr["length"]], [LENGTH])
        return fmu, vr

    out = {}
    for name, sides, pred, outs in (
            ("track", [""], ["z_free"] + [f"compliance[{j}]" for j in range(1, 5)], ["z", "v"]),
            ("track3d", [".left", ".right"],
             ["z_free", "y_free", "v_free", "vy_free"] + [f"{c}[{j}]" for c in ("czz", "czy", "cyz", "cyy")
                                                         for j in range(1, 5)],
             ["z", "v", "y", "vy", "roll", "vroll"])):
        fmu, vr = slave(name)
        c = lambda k, s, q: vr[f"contact[{k}]{s}.{q}"]
        xs = [c(k, s, "x") for s in sides for k in range(1, 5)]
        fs = [c(k, s, "F") for s in sides for k in range(1, 5)]
        reads = [c(k, s, q) for s in sides for k in range(1, 5) for q in pred]
        outv = [c(k, s, q) for s in sides for k in range(1, 5) for q in outs]
        fmu.setReal(xs, list(np.tile(X0, len(sides))))
        fmu.setReal(fs, [70e3] * len(fs))
        fmu.exitInitializationMode()

        def step(i):
            fmu.setReal(xs, list(np.tile(X0 + V * (i + 1) * DT, len(sides))))
            fmu.getReal(reads)
            fmu.setReal(fs, [70e3] * len(fs))
            fmu.doStep(i * DT, DT)
            fmu.getReal(outv)
        out[name] = median_us(step, n=200, repeats=3)
        fmu.terminate()
        fmu.freeInstance()
    t2, t3 = out["track"], out["track3d"]
    print(f"  FMUs under fmpy (exact-scheme traffic): 2D {t2:.0f} us, 3D {t3:.0f} us, "
          f"3D/2D = {t3 / t2:.2f}")


if __name__ == "__main__":
    main()
    if "--fmu" in sys.argv:
        fmu_traffic()
