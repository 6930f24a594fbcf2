"""The whole 3D run against the 2D run per macro step on the same case (issue 9: at most 3x).

    python benchmarks/run3d_vs_2d.py [--distance M] [--repeat N]

The default scenario (one car at 350 km/h on 200 m of slab track, its irregularity, dt of the
scenario) run in 2D and with `simulation.model = "3d"` (the 2D irregularity on both rails),
both through the FMUs in this process. Per model: microseconds per macro step of the master's
loop (execution.run_loop) from the difference of two travels (2 m and 2 m + distance), so the
set-up, the static start and one-off work inside the first steps (the 3D vehicle's stability
check) drop out; and the split of a step into the vehicle FMU step, the track prediction, the
master's contact solve (3D: and the contact law's evaluations inside it), the track step and
(3D) the exchange after it (the law at the track's response, or the solve's forces reused;
`coupling3d.ContactSolver.reusable`) (timers around the master's calls, differenced likewise). Fastest of --repeat pairs. The shared
machine's load average is printed: other jobs make the absolute numbers drift, the ratio less.
benchmarks/step3d.py (the master-3D helper's) times whole runs including the set-up.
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

TOTAL: dict = defaultdict(float)


def _wrap(owner, attr: str, label: str) -> None:
    fn = getattr(owner, attr)
    clock = time.perf_counter

    def timed(*a, **k):
        t0 = clock()
        try:
            return fn(*a, **k)
        finally:
            TOTAL[label] += clock() - t0

    setattr(owner, attr, timed)


def _wrap_inside(owner, attr: str, label: str, outer: set) -> None:
    """Like _wrap, counting only the calls made while `outer` is not empty (inside a solve)."""
    fn = getattr(owner, attr)
    clock = time.perf_counter

    def timed(*a, **k):
        if not outer:
            return fn(*a, **k)
        t0 = clock()
        try:
            return fn(*a, **k)
        finally:
            TOTAL[label] += clock() - t0

    setattr(owner, attr, timed)


def _mark(owner, attr: str, outer: set) -> None:
    fn = getattr(owner, attr)

    def marked(*a, **k):
        outer.add(attr)
        try:
            return fn(*a, **k)
        finally:
            outer.discard(attr)

    setattr(owner, attr, marked)


def instrument() -> None:
    """Timers on the loop and on the master's calls of both models (labels shared: a 2D and
    a 3D run report the same parts)."""
    from cosim import contact3d, coupling3d, system3d

    _wrap(execution, "run_loop", "loop")
    if hasattr(master, "run_loop"):  # imported by name at the top of master.py
        _wrap(master, "run_loop", "loop")
    _wrap(coupling.Interaction, "step_vehicles", "vehicle step")
    _wrap(master.System, "predict_rail", "track prediction")
    _wrap(coupling, "solve_contact", "master contact solve")
    _wrap(coupling.Interaction, "step_track", "track step")
    _wrap(coupling3d.Interaction3D, "step_vehicles", "vehicle step")
    _wrap(system3d.System3D, "predict_rail", "track prediction")
    solving: set = set()
    _mark(coupling3d.ContactSolver, "solve", solving)
    _wrap(coupling3d.ContactSolver, "solve", "master contact solve")
    # the law inside the solve: the compiled path's one C call (the whole Newton with the law
    # and its Jacobian), the numpy path's evaluations
    _wrap_inside(contact3d.FlatContact, "solve", "  contact law evaluations", solving)
    _wrap_inside(contact3d.WheelRailContact, "evaluate_numpy", "  contact law evaluations", solving)
    _wrap(coupling3d.Interaction3D, "step_track", "track step")
    _wrap(coupling3d.Interaction3D, "exchange", "exchange (3D)")


PARTS = ["vehicle step", "track prediction", "master contact solve",
         "  contact law evaluations", "track step", "exchange (3D)"]


def travel(model: str, distance: float) -> tuple[int, dict]:
    """Steps and the timers' seconds of one run over `distance` m."""
    plan = prepare(None, {"simulation": {"model": model, "distance": distance},
                          "output": {"plots": False, "hdf5": False}})
    TOTAL.clear()
    with tempfile.TemporaryDirectory() as out:
        outcome = run_scenario(plan, out, write=True)
    return outcome.summary["steps"], dict(TOTAL)


def per_step(model: str, distance: float, repeat: int) -> dict:
    """us per macro step of the loop and its parts (difference of two travels, fastest)."""
    best = None
    for _ in range(repeat):
        n1, t1 = travel(model, 2.0)
        n2, t2 = travel(model, 2.0 + distance)
        us = {k: (t2.get(k, 0.0) - t1.get(k, 0.0)) / (n2 - n1) * 1e6 for k in t2}
        if best is None or us["loop"] < best["loop"]:
            best = us
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=5.0, help="m between the two travels")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    instrument()
    travel("2d", 0.5)  # build the FMUs and warm the caches outside the timing
    travel("3d", 0.5)
    load = os.getloadavg()[0]
    res = {m: per_step(m, args.distance, args.repeat) for m in ("2d", "3d")}
    print(f"default scenario, us per macro step (difference of travels of 2 and "
          f"{2 + args.distance:g} m; load average {load:.2f} -> {os.getloadavg()[0]:.2f}):")
    print(f"  {'':26s} {'2D':>8s} {'3D':>8s} {'3D/2D':>7s}")
    for key in ["loop"] + PARTS:
        a, b = res["2d"].get(key, 0.0), res["3d"].get(key, 0.0)
        label = "whole macro step" if key == "loop" else key
        ratio = f"{b / a:7.2f}" if a > 0 else "       "
        print(f"  {label:26s} {a:8.0f} {b:8.0f} {ratio}")
    rest = {m: res[m]["loop"] - sum(res[m].get(k, 0.0) for k in PARTS if not k.startswith(" "))
            for m in res}
    print(f"  {'rest (irregularity, recording, checks)':26s} {rest['2d']:8.0f} {rest['3d']:8.0f}")


if __name__ == "__main__":
    main()
