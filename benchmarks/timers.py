"""Timers put around functions of the master and the FMUs, shared by the benchmark scripts.

`wrap(owner, attr, label, total)` replaces owner.attr (a function on a class or module) by a
version that adds its run time to `total[label]` (and counts the call in `calls[label]` when
given). With `inside`, only the calls made while that set is not empty count (e.g. the force
law's calls inside the contact solve, not those of the exchange after the track step);
`mark_inside` keeps such a set filled while a call runs. `clock` is time.perf_counter unless
given (time.thread_time counts this thread's CPU time only: steadier on a shared machine).
"""
from __future__ import annotations

import time


def wrap(owner, attr: str, label: str, total: dict, *, calls: dict | None = None,
         inside: set | None = None, clock=time.perf_counter) -> None:
    fn = getattr(owner, attr)

    def timed(*a, **k):
        if inside is not None and not inside:
            return fn(*a, **k)
        t0 = clock()
        try:
            return fn(*a, **k)
        finally:
            total[label] += clock() - t0
            if calls is not None:
                calls[label] += 1

    setattr(owner, attr, timed)


def mark_inside(owner, attr: str, inside: set) -> None:
    """Keep `attr` in the set `inside` while a call of owner.attr runs."""
    fn = getattr(owner, attr)

    def marked(*a, **k):
        inside.add(attr)
        try:
            return fn(*a, **k)
        finally:
            inside.discard(attr)

    setattr(owner, attr, marked)
