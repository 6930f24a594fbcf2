"""Co-simulation (FMUs through fmpy) against the in-process monolithic reference, same case.

    python benchmarks/cosim_vs_monolithic.py [--distance M] [--schemes exact,iterative,...]
        [--repeat N] [--warm-up STEPS] [--clock wall|cpu]

Runs the embedded default scenario (or the first --distance m of it) monolithically and through
the FMUs with each coupling scheme (default: the default scenario's scheme, then iterative,
gauss-seidel, lagged), in one process. Only the stepping loop is timed: us per macro step is the
mean over the steps after the first --warm-up (benchmarks/looptime.py); the set-up (FMU
instantiation and parameters, initialization and static start, the schemes' compliance probe;
the monolithic's assembly and static start) is reported apart. The cases run interleaved,
monolithic, scheme 1, scheme 2, ... and again, --repeat rounds; each round's ratio
co-simulation / monolithic is taken from its own two runs, and the ratios' median, range and
interquartile range over the rounds are printed with the peak force difference. FMU building
and extraction happen before any timing (one short run first). Absolute times depend on the
machine and its load (printed at start and end); quote the ratios with their spread.
"""
from __future__ import annotations

import argparse

import numpy as np

from cosim.errors import CosimError
from cosim.master import prepare
from cosim.reference import Monolithic

import looptime  # benchmarks/looptime.py (this script's folder is on sys.path)

OTHERS = ["iterative", "gauss-seidel", "lagged"]


def run_monolithic(plan, clock, warm_up: int) -> tuple[looptime.Timing, float]:
    """The reference over the plan's steps: its timing (set-up = assembly + static start) and
    the peak wheel force [N]."""
    t0 = clock()
    ref = Monolithic.from_plan(plan)
    t1 = clock()
    ref.initialize()
    marks = [clock()]  # marks[k]: the start of step k
    peak = [0.0]

    def record(s):
        peak[0] = max(peak[0], float(s.F.max()))
        marks.append(clock())

    ref.run(plan.n_steps, record=record)
    us, steps = looptime.per_step(marks, warm_up)
    parts = {"assembly": t1 - t0, "initialize": marks[0] - t1}
    return looptime.Timing(marks[0] - t0, parts, us, steps), peak[0]


def cosim_peak(out) -> float:
    """Peak wheel force [N] over the whole record, as the monolithic peak (the summary's peak
    leaves out the start)."""
    _, rows = out.recorder.table()
    return max(float(rows[:, out.recorder.names.index(n)].max())
               for n in out.recorder.names if n.startswith("car") and n.endswith("].F"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", type=float, default=None, help="m (default: the whole scenario)")
    ap.add_argument("--schemes", default=None,
                    help="comma-separated (default: the default scenario's scheme, then "
                         + ", ".join(OTHERS) + ")")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds (default 3)")
    ap.add_argument("--warm-up", type=int, default=20, help="first steps left out (default 20)")
    ap.add_argument("--clock", choices=looptime.CLOCKS, default="wall", help=looptime.CLOCK_HELP)
    args = ap.parse_args()
    print(f"load average (1 / 5 / 15 min) at the start: {looptime.load()}")
    sim = {"distance": args.distance} if args.distance else {}
    plan = prepare(None, {"simulation": sim})
    default = plan.scheme
    schemes = args.schemes.split(",") if args.schemes else \
        [default] + [s for s in OTHERS if s != default]
    schemes = list(dict.fromkeys(schemes))  # a scheme twice: use --repeat instead
    plans = {s: prepare(None, {"simulation": {**sim, "scheme": s}}) for s in schemes}
    dt = plan.scenario["simulation"]["dt"]
    clock = looptime.CLOCKS[args.clock]
    timer = looptime.LoopTimer(args.clock, args.warm_up)
    # build and extract the FMUs, warm the caches: outside the timing
    warm = {"simulation": {"distance": 1.0, "scheme": default}}
    timer.run(prepare(None, warm))
    run_monolithic(prepare(None, warm), clock, 0)

    mono, peak_m, cases = [], None, {s: [] for s in schemes}  # cases: (Timing, peak) per round
    for _ in range(args.repeat):
        t, peak_m = run_monolithic(plan, clock, args.warm_up)
        mono.append(t)
        for s in schemes:
            t = timer.run(plans[s])
            cases[s].append((t, cosim_peak(t.outcome)))

    print(f"default scenario (scheme {default}): {plan.n_steps} steps of {dt:g} s, "
          f"{plan.n_wheels} wheels; {args.clock} clock; us per macro step = mean over the steps "
          f"after the first {args.warm_up}; {args.repeat} interleaved rounds; "
          "median [min-max] over the rounds")
    print(f"{'case':<28}{'us/step':>18}{'RTF':>7}  {'ratio to monolithic':<28}"
          f"{'peak [kN]':>10}{'|dpeak| [N]':>13}")
    us_m = [t.us_per_step for t in mono]
    print(f"{'monolithic':<28}{looptime.show(us_m):>18}{dt / np.median(us_m) * 1e6:>7.2f}  "
          f"{'1':<28}{peak_m / 1e3:>10.3f}{0.0:>13.3g}")
    notes = []
    for s in schemes:
        runs = cases[s]
        us = [t.us_per_step for t, _ in runs]
        ratios = [t.us_per_step / m.us_per_step for (t, _), m in zip(runs, mono)]
        peaks = [p for _, p in runs]
        out = runs[-1][0].outcome
        label = f"co-sim {s} ({out.summary['scheme']['iterations_mean']:.2f})"
        print(f"{label:<28}{looptime.show(us):>18}{dt / np.median(us) * 1e6:>7.2f}  "
              f"{looptime.show(ratios, '.2f', iqr=True):<28}{peaks[-1] / 1e3:>10.3f}"
              f"{abs(peaks[-1] - peak_m):>13.3g}")
        if out.error is not None:
            notes.append(f"{s} stopped after {runs[-1][0].steps + args.warm_up + 1} steps: "
                         f"{out.error}")
        if max(peaks) != min(peaks):
            notes.append(f"{s}: the peak differs between rounds ({min(peaks):.6g} to "
                         f"{max(peaks):.6g} N)")
    print("(in parentheses: mean track steps per macro step; ratio: co-sim / monolithic us per "
          "step of the same round; RTF: simulated / elapsed time of the loop, at the median)")
    print("set-up [s], median [min-max] over the rounds (not in the figures above):")
    rows = [("monolithic", mono)] + [(f"co-sim {s}", [t for t, _ in cases[s]]) for s in schemes]
    for label, ts in rows:
        parts = ", ".join(f"{k} {looptime.show([t.parts[k] for t in ts], '.2f')}"
                          for k in ts[0].parts)
        print(f"  {label:<26}{looptime.show([t.setup for t in ts], '.2f'):>18}  ({parts})")
    for n in notes:
        print(f"note: {n}")
    print(f"load average (1 / 5 / 15 min) at the end: {looptime.load()}")


if __name__ == "__main__":
    np.seterr(all="ignore")  # lagged coupling may ring; its numbers are still printed
    try:
        main()
    except CosimError as e:  # a bad --schemes or --distance: the message, not a traceback
        raise SystemExit(f"error: {e}") from None
