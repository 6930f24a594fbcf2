"""Where the time of one co-simulation macro step goes (default scenario, exact scheme).

    python benchmarks/step_profile.py [--distance M] [--scheme exact] [--scenario S.toml]

Runs the scenario through the FMUs as `cosim run` does (results written to a temporary
folder, so the CSV stream and the checkpointer run too) with timers wrapped around the
master's calls and the FMUs' Python callbacks, and prints microseconds per macro step of each
part. Inclusive times: "fmi2GetReal (track)" includes the track's Python getter, which
includes its prediction. "FMI + pythonfmu glue" is what an FMI call costs beyond the FMU's
own Python method (ctypes, the C++ wrapper, list building). The timers add ~1 us per wrapped
call; the unwrapped run's us/step is printed first for comparison. The machine's speed drifts
(shared cores): each figure is the fastest of --repeat runs.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections import defaultdict

import numpy as np

import cosim.master as master
from cosim import coupling, execution, observer, ringing, slave
from cosim.master import prepare, run_scenario

import timers  # benchmarks/timers.py (this script's folder is on sys.path)

TOTAL = defaultdict(float)
CALLS = defaultdict(int)


def wrap(owner, attr: str, label: str) -> None:
    timers.wrap(owner, attr, label, TOTAL, calls=CALLS)


def wrap_fmus() -> None:
    """The FMUs' Python classes, once pythonfmu has imported them from their resources."""
    tf, tm = sys.modules["tti_track_fmu"], sys.modules["tti_track.model"]
    vf, vz = sys.modules["tti_vehicle_fmu"], sys.modules["tti_vehicle_zhai"]
    if getattr(tf, "_timed", False):
        return
    tf._timed = True
    for cls, name in ((tf.TtiTrack, "track"), (vf.TtiVehicle, "vehicle")):
        for attr in ("get_real", "set_real", "do_step"):
            wrap(cls, attr, f"  py {name}.{attr}")
    wrap(tf.TtiTrack, "_prediction", "    track facade _prediction")
    wrap(tm.TrackModel, "predict", "      TrackModel.predict")
    wrap(tm.TrackModel, "step", "      TrackModel.step")
    wrap(tm.TrackModel, "rail_response", "      TrackModel.rail_response")
    wrap(tm.TrackModel, "monitor", "      TrackModel.monitor")
    wrap(vz.ZhaiIntegrator, "step", "      ZhaiIntegrator.step")
    wrap(vf.TtiVehicle, "_compute_outputs", "      vehicle _compute_outputs")


def instrument() -> None:
    original = master.instantiate

    def instantiate(plan, stack):
        system = original(plan, stack)
        wrap_fmus()
        return system

    master.instantiate = instantiate
    I = coupling.Interaction
    wrap(I, "step_vehicles", "step_vehicles (set F, doStep, get x z v)")
    wrap(I, "eta", "irregularity eta(x)")
    wrap(coupling, "solve_contact", "solve_contact (Newton)")
    wrap(I, "step_track", "step_track (set x F, doStep, get z v)")
    wrap(I, "force", "contact force (exchange)")
    wrap(master.System, "predict_rail", "predict_rail (set x F, get z_free C)")
    wrap(execution, "check_state", "check_state (divergence)")
    wrap(observer.Recorder, "observe", "Recorder.observe")
    wrap(ringing.RingingDetector, "observe", "RingingDetector.observe")
    from cosim import checkpoint, interrupt, results
    wrap(results.CsvStream, "observe", "CsvStream.observe")
    wrap(checkpoint.Checkpointer, "observe", "Checkpointer.observe")
    wrap(interrupt.StopRequest, "observe", "StopRequest.observe")
    S = slave.Slave
    wrap(S, "get", "fmi2GetReal")
    wrap(S, "set", "fmi2SetReal")
    wrap(S, "commit", "fmi2SetReal")
    wrap(S, "do_step", "fmi2DoStep")
    # the scheme's advance is looked up on the instance's class: wrap every scheme
    for cls in coupling.SCHEMES.values():
        wrap(cls, "advance", "scheme.advance")


# printed in this order (indented: part of the line above it)
ORDER = ["scheme.advance", "step_vehicles (set F, doStep, get x z v)", "irregularity eta(x)",
         "predict_rail (set x F, get z_free C)", "solve_contact (Newton)",
         "step_track (set x F, doStep, get z v)", "contact force (exchange)",
         "Recorder.observe", "CsvStream.observe", "RingingDetector.observe",
         "Checkpointer.observe", "StopRequest.observe", "check_state (divergence)",
         "fmi2SetReal", "  py vehicle.set_real", "  py track.set_real",
         "fmi2DoStep", "  py vehicle.do_step", "      ZhaiIntegrator.step",
         "      vehicle _compute_outputs", "  py track.do_step", "      TrackModel.step",
         "fmi2GetReal", "  py vehicle.get_real", "  py track.get_real",
         "    track facade _prediction", "      TrackModel.predict",
         "      TrackModel.rail_response", "      TrackModel.monitor"]


def run(plan, out) -> float:
    o = run_scenario(plan, out, write=True)
    return o.summary["wall_time_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=20.0, help="m (default 20)")
    ap.add_argument("--scheme", default=None, help="coupling scheme (default: the scenario's)")
    ap.add_argument("--scenario", default=None, help="scenario TOML (default: the embedded one)")
    ap.add_argument("--repeat", type=int, default=3, help="runs; the fastest counts (default 3)")
    args = ap.parse_args()
    sim = {"distance": args.distance}
    if args.scheme:
        sim["scheme"] = args.scheme
    overrides = {"simulation": sim, "output": {"plots": False, "hdf5": False}}
    plan = prepare(args.scenario, overrides)
    n = plan.n_steps
    best: dict = {}
    with tempfile.TemporaryDirectory() as d:
        run(prepare(args.scenario, {**overrides, "simulation": {**sim, "distance": 1.0}}), d)
        plain = min(run(plan, d) for _ in range(args.repeat))
        instrument()
        timed = float("inf")
        for _ in range(args.repeat):  # the fastest of the repeats, part by part
            TOTAL.clear()
            CALLS.clear()
            timed = min(timed, run(plan, d))
            for label, total in TOTAL.items():
                best[label] = min(best.get(label, total), total)
    TOTAL.update(best)
    print(f"{plan.scheme} scheme, {n} steps, {plan.n_wheels} wheels, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"unwrapped: {1e6 * plain / n:.0f} us/step; with timers: {1e6 * timed / n:.0f} us/step")
    print(f"{'part':<52}{'us/step':>9}{'calls/step':>12}{'us/call':>9}")
    for label in ORDER:
        if label in TOTAL:
            total = TOTAL[label]
            print(f"{label:<52}{1e6 * total / n:>9.1f}{CALLS[label] / n:>12.2f}"
                  f"{1e6 * total / max(CALLS[label], 1):>9.1f}")
    py = sum(TOTAL[k] for k in TOTAL if k.startswith("  py "))
    fmi = sum(TOTAL[k] for k in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"))
    print(f"{'FMI + pythonfmu glue (FMI calls - FMU Python)':<52}{1e6 * (fmi - py) / n:>9.1f}")
    print(f"{'master Python outside FMI calls':<52}{1e6 * (timed - fmi) / n:>9.1f}")

if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
