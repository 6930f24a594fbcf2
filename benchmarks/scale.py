"""Cost per macro step against line length and train length, with the moving track window.

    python benchmarks/scale.py [--distance M] [--window M] [--window1 M] [--repeat N]
        [--warm-up STEPS] [--clock wall|cpu]

Co-simulation through the FMUs (default scenario otherwise: slab track, 350 km/h, exact
scheme, irregularity and monitor as in the default). Only the stepping loop is timed: us per
macro step is the mean over the steps of a travel of --distance m after its first --warm-up
(benchmarks/looptime.py); the set-up (FMU instantiation and parameters, a 20 km line's assembly,
initialization and the static start) is reported apart. The four cases run interleaved, A B C D
and again, --repeat rounds; each ratio is taken from one round's two runs, and its median,
range and interquartile range over the rounds are printed. The issue-10 ratios:

- one car on a 20 km line with a 125 m window against one car on the whole 200 m line (same
  travel): <= 1.2;
- 8 cars (32 wheels) against 1 car (4 wheels) on a 10 km line, both with the 300 m window
  eight cars need: <= 8.5.
"""
from __future__ import annotations

import argparse
import os

from cosim.errors import CosimError
from cosim.master import prepare

import looptime  # benchmarks/looptime.py (this script's folder is on sys.path)


def case(length: float, cars: int, window: float | None, distance: float) -> dict:
    track = {"length": length, "monitors": [60.0]}
    if window:
        track["window"] = {"length": window}
    return {"train": {"cars": cars, "car_spacing": 25.0}, "track": track,
            "simulation": {"distance": distance}, "output": {"plots": False, "hdf5": False}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=10.0, help="m of travel (default 10)")
    ap.add_argument("--window", type=float, default=300.0,
                    help="window length [m] (default 300: eight cars need 277)")
    ap.add_argument("--window1", type=float, default=125.0,
                    help="window length [m] of the one-car 20 km case (default 125)")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds (default 3)")
    ap.add_argument("--warm-up", type=int, default=20, help="first steps left out (default 20)")
    ap.add_argument("--clock", choices=looptime.CLOCKS, default="wall", help=looptime.CLOCK_HELP)
    args = ap.parse_args()
    d, w, w1 = args.distance, args.window, args.window1
    print(f"load average (1 / 5 / 15 min) at the start: {looptime.load()}")
    rows = {
        "1 car, 200 m line, whole line": case(200.0, 1, None, d),
        f"1 car, 20 km line, {w1:g} m window": case(20000.0, 1, w1, d),
        f"1 car, 10 km line, {w:g} m window": case(10000.0, 1, w, d),
        f"8 cars, 10 km line, {w:g} m window": case(10000.0, 8, w, d),
    }
    plans = {name: prepare(None, over) for name, over in rows.items()}  # builds the FMUs
    timer = looptime.LoopTimer(args.clock, args.warm_up)
    timer.run(prepare(None, case(200.0, 1, None, 1.0)))  # extract the FMUs, warm the caches
    runs = {name: [] for name in rows}
    for _ in range(args.repeat):
        for name, plan in plans.items():
            runs[name].append(timer.run(plan))
    steps = {name: plan.n_steps for name, plan in plans.items()}
    print(f"{os.cpu_count()} cores; {args.clock} clock; travel {d:g} m ({min(steps.values())} "
          f"steps), us per macro step = mean over the steps after the first {args.warm_up}; "
          f"windows with the 40 m margin; {args.repeat} interleaved rounds; median [min-max] over "
          "the rounds")
    print(f"  {'case':<36}{'us/step':>20}{'set-up [s]':>20}")
    for name, ts in runs.items():
        print(f"  {name:<36}{looptime.show([t.us_per_step for t in ts]):>20}"
              f"{looptime.show([t.setup for t in ts], '.2f'):>20}")
        err = ts[-1].outcome.error
        if err is not None:
            print(f"    stopped: {err}")
    names = list(rows)

    def ratio(a: str, b: str) -> str:
        return looptime.show([x.us_per_step / y.us_per_step for x, y in zip(runs[a], runs[b])],
                             ".2f", iqr=True)

    print(f"20 km (window) / 200 m (whole line): {ratio(names[1], names[0])} (target <= 1.2)")
    print(f"32 wheels / 4 wheels (10 km, same window): {ratio(names[3], names[2])} "
          "(target <= 8.5)")
    print("set-up parts [s], median [min-max]:")
    for name, ts in runs.items():
        parts = ", ".join(f"{k} {looptime.show([t.parts[k] for t in ts], '.2f')}"
                          for k in ts[0].parts)
        print(f"  {name:<36}{parts}")
    print(f"load average (1 / 5 / 15 min) at the end: {looptime.load()}")


if __name__ == "__main__":
    try:
        main()
    except CosimError as e:  # e.g. a window too short for the train: the message only
        raise SystemExit(f"error: {e}") from None
