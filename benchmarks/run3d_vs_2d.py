"""The whole 3D run against the 2D run per macro step on the same case (issue 9: at most 3x).

    python benchmarks/run3d_vs_2d.py [--distance M] [--repeat N] [--warm-up STEPS] [--clock wall|cpu]

The default scenario (one car at 350 km/h on 200 m of slab track, its irregularity, dt of the
scenario) run in 2D and with `simulation.model = "3d"` (the 2D irregularity on both rails),
both through the FMUs in this process. Per model: microseconds per macro step of the master's
loop (execution.run_loop), the mean over the steps after the first --warm-up of a travel of
--distance m: a timer snapshot at the start of every scheme step, so the set-up, the static
start and the one-off work of the first steps (the 3D vehicle's stability check: 0.3-0.8 s in
its first step, which made a difference of two travels noise of several hundred us a step)
drop out. The split of a step: the vehicle FMU step, the track prediction, the master's
contact solve (3D: and the contact law inside it: the compiled path's one C call for the whole
Newton, or the numpy path's evaluations), the track step, the exchange after it (the law at
the track's response, or the solve's forces reused: `coupling3d.ContactSolver.forces_at`) (timers around the master's calls), and the rest of the loop with its
irregularity, recording and divergence check. Fastest of --repeat travels. The shared
machine's load average is printed: other jobs make the absolute numbers drift, the ratio less;
`--clock cpu` counts this thread's CPU time only (the FMUs run in it), steadier under load.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import defaultdict

import cosim.master as master
from cosim import coupling, execution
from cosim.master import prepare, run_scenario

import timers  # benchmarks/timers.py (this script's folder is on sys.path)

TOTAL: dict = defaultdict(float)
SNAPSHOTS: list = []  # (time, copy of TOTAL) at the start of each scheme step
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}  # the FMUs run in this thread
clock = CLOCKS["wall"]


def _wrap(owner, attr: str, label: str, inside: set | None = None) -> None:
    timers.wrap(owner, attr, label, TOTAL, inside=inside, clock=clock)


def _mark(cls) -> None:
    """Snapshot the timers when a step of scheme class `cls` starts."""
    fn = cls.advance

    def advance(*a, **k):
        SNAPSHOTS.append((clock(), dict(TOTAL)))
        return fn(*a, **k)

    cls.advance = advance


def _schemes(base) -> list:
    out = []
    for cls in base.__subclasses__():
        out += ([cls] if "advance" in cls.__dict__ else []) + _schemes(cls)
    return out


def instrument() -> None:
    """Timers on the master's calls of both models (labels shared: a 2D and a 3D run report
    the same parts) and a snapshot at each scheme step."""
    from cosim import contact3d, coupling3d, execution3d, observer, system3d

    _wrap(coupling.Interaction, "step_vehicles", "vehicle step")
    _wrap(master.System, "predict_rail", "track prediction")
    _wrap(coupling, "solve_contact", "master contact solve")
    _wrap(coupling.Interaction, "step_track", "track step")
    _wrap(coupling.Interaction, "exchange", "exchange evaluation")
    _wrap(coupling.Interaction, "eta", "  irregularity")
    _wrap(observer.Recorder, "observe", "  recording")
    _wrap(execution, "check_state", "  divergence check")
    _wrap(coupling3d.Interaction3D, "step_vehicles", "vehicle step")
    _wrap(system3d.System3D, "predict_rail", "track prediction")
    solving: set = set()
    timers.mark_inside(coupling3d.ContactSolver, "solve", solving)
    _wrap(coupling3d.ContactSolver, "solve", "master contact solve")
    # the law inside the solve: the compiled path's one C call (the whole Newton with the law
    # and its Jacobian), the numpy path's evaluations
    _wrap(contact3d.FlatContact, "solve", "  contact law evaluations", solving)
    _wrap(contact3d.WheelRailContact, "evaluate_numpy", "  contact law evaluations",
          solving)
    _wrap(coupling3d.Interaction3D, "step_track", "track step")
    _wrap(coupling3d.Interaction3D, "exchange", "exchange evaluation")
    _wrap(coupling3d.Interaction3D, "irregularity", "  irregularity")
    _wrap(system3d.Recorder3D, "observe", "  recording")
    _wrap(execution3d, "check_state3d", "  divergence check")
    for cls in _schemes(coupling.CouplingScheme) + _schemes(coupling3d.CouplingScheme3D):
        _mark(cls)


PARTS = ["vehicle step", "track prediction", "master contact solve",
         "  contact law evaluations", "track step", "exchange evaluation"]
REST = ["  irregularity", "  recording", "  divergence check"]


def travel(model: str, distance: float, warm_up: int = 0) -> dict:
    """us per macro step of the loop ("loop") and of the timed parts: the mean over the steps
    of a run over `distance` m after the first `warm_up`."""
    plan = prepare(None, {"simulation": {"model": model, "distance": distance},
                          "output": {"plots": False, "hdf5": False}})
    TOTAL.clear()
    SNAPSHOTS.clear()
    with tempfile.TemporaryDirectory() as out:
        run_scenario(plan, out, write=True)
    (t0, a), (t1, b) = SNAPSHOTS[warm_up], SNAPSHOTS[-1]  # the last step's start: complete steps
    steps = len(SNAPSHOTS) - 1 - warm_up
    us = {k: (b[k] - a.get(k, 0.0)) / steps * 1e6 for k in b}
    us["loop"] = (t1 - t0) / steps * 1e6
    return us


def per_step(model: str, distance: float, repeat: int, warm_up: int) -> dict:
    """us per macro step of the loop and its parts (fastest of `repeat` travels)."""
    runs = [travel(model, distance, warm_up) for _ in range(repeat)]
    return min(runs, key=lambda us: us["loop"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=5.0, help="m travelled per timed run")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--warm-up", type=int, default=20, help="first steps left out")
    ap.add_argument("--clock", choices=CLOCKS, default="wall",
                    help="cpu: this thread's CPU time (what other jobs on the machine take "
                         "from the run is not counted)")
    args = ap.parse_args()
    global clock
    clock = CLOCKS[args.clock]
    instrument()
    travel("2d", 0.5)  # build the FMUs and warm the caches outside the timing
    travel("3d", 0.5)
    load = os.getloadavg()[0]
    res = {m: per_step(m, args.distance, args.repeat, args.warm_up) for m in ("2d", "3d")}
    print(f"default scenario, us per macro step ({args.clock} clock, mean over a travel of "
          f"{args.distance:g} m after its first {args.warm_up} steps; load average {load:.2f} -> "
          f"{os.getloadavg()[0]:.2f}):")
    print(f"  {'':38s} {'2D':>8s} {'3D':>8s} {'3D/2D':>7s}")
    rest = {m: res[m]["loop"] - sum(res[m].get(k, 0.0) for k in PARTS if not k.startswith(" "))
            for m in res}
    rows = [("whole macro step", "loop")] + [(k, k) for k in PARTS] + \
        [("rest (irregularity, recording, checks)", None)] + [(k, k) for k in REST]
    for label, key in rows:
        a, b = (rest["2d"], rest["3d"]) if key is None else \
            (res["2d"].get(key, 0.0), res["3d"].get(key, 0.0))
        ratio = f"{b / a:7.2f}" if a > 0 else "       "
        print(f"  {label:38s} {a:8.0f} {b:8.0f} {ratio}")


if __name__ == "__main__":
    main()
