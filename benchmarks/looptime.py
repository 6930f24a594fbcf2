"""The stepping loop's time apart from the set-up, and the spread over repeats (benchmark helper).

`LoopTimer(clock, warm_up)` reads the clock at the start of every macro step of each 2D
coupling scheme (`CouplingScheme.advance`) and times the master's set-up calls (`instantiate`:
the FMUs' instantiation and parameters; `initialize`: their initialization and the static
start). `run(plan)` runs a plan without writing and returns its `Timing`: the set-up [s] by part
and the mean us per macro step over the steps after the first `warm_up` (the first steps'
one-off work, caches and allocations, drops out; so does everything after the last step).
`spread(values)` gives the median, quartiles and range of repeated measurements, `show` one
line of it. `load()` is the machine's load average (1, 5, 15 min) as text.

A set-up of a few seconds (FMU instantiation, a 20 km line's assembly, the static start) used
to be charged to a few hundred steps: two back-to-back runs gave ratios of 1.16 and 1.82.
"""
from __future__ import annotations

import os
import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

import cosim.master as master
from cosim import coupling

import timers  # benchmarks/timers.py (this script's folder is on sys.path)

CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}  # the FMUs run in this thread
CLOCK_HELP = ("wall: elapsed time; cpu: this thread's CPU time (what other jobs on the machine "
              "take from the run is not counted)")


@dataclass
class Timing:
    """One run: set-up [s] by part, the loop's mean us per macro step, the steps it is over."""

    setup: float
    parts: dict
    us_per_step: float
    steps: int
    outcome: object = field(default=None, repr=False)


def per_step(marks: list[float], warm_up: int) -> tuple[float, int]:
    """Mean us per step between marks[warm_up] and marks[-1] (marks[k]: the start of step k)."""
    steps = len(marks) - 1 - warm_up
    if steps < 1:
        raise SystemExit(f"a travel of {len(marks)} steps leaves no step after the first "
                         f"{warm_up} (--warm-up): raise --distance")
    return (marks[-1] - marks[warm_up]) / steps * 1e6, steps


def _schemes(base) -> list:
    out = []
    for cls in base.__subclasses__():
        out += ([cls] if "advance" in cls.__dict__ else []) + _schemes(cls)
    return out


class LoopTimer:
    """Clock marks at each 2D scheme step and timers on the master's set-up (installed once)."""

    def __init__(self, clock: str = "wall", warm_up: int = 20):
        self.clock, self.warm_up = CLOCKS[clock], warm_up
        self.parts: dict = defaultdict(float)
        self.marks: list[float] = []
        timers.wrap(master, "instantiate", "instantiate", self.parts, clock=self.clock)
        timers.wrap(master, "initialize", "initialize", self.parts, clock=self.clock)
        for cls in _schemes(coupling.CouplingScheme):
            self._mark(cls)

    def _mark(self, cls) -> None:
        fn, marks, clock = cls.advance, self.marks, self.clock

        def advance(*a, **k):
            marks.append(clock())
            return fn(*a, **k)

        cls.advance = advance

    def run(self, plan) -> Timing:
        """Run `plan` (no files written): set-up = from the call to the first step's start."""
        self.parts.clear()
        self.marks.clear()
        t0 = self.clock()
        out = master.run_scenario(plan, write=False)
        if not self.marks:
            raise SystemExit(f"the run took no step: {out.summary.get('error')}")
        setup = self.marks[0] - t0
        parts = dict(self.parts)
        # the rest: recorder and detectors, the scheme's preparation (the iterative and
        # Gauss-Seidel schemes' compliance probe), the observers' first point
        parts["other"] = setup - sum(parts.values())
        us, steps = per_step(self.marks, self.warm_up)
        return Timing(setup, parts, us, steps, out)


def spread(values) -> dict:
    """Median, quartiles and range of repeated measurements."""
    q = np.percentile(np.asarray(values, float), [0, 25, 50, 75, 100])
    return dict(zip(("min", "q25", "median", "q75", "max"), q))


def show(values, fmt: str = ".0f", iqr: bool = False) -> str:
    """'median [min-max]' (with iqr: and 'IQR q25-q75') of repeated measurements."""
    s = spread(values)
    text = f"{s['median']:{fmt}} [{s['min']:{fmt}}-{s['max']:{fmt}}]"
    return text + (f" IQR {s['q25']:{fmt}}-{s['q75']:{fmt}}" if iqr else "")


def load() -> str:
    """Load average over 1, 5 and 15 minutes."""
    return " / ".join(f"{v:.2f}" for v in os.getloadavg())
