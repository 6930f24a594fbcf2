"""Coupling instability detection (issue 12 item 6): a ringing run is not `completed: true`."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cosim.errors import RunStopped
from cosim.ringing import WINDOW, RingingDetector

P, DT = 7e4, 1e-4


def feed(det, forces):
    """Observe a (steps, wheels) force history; return the step at which the run was stopped."""
    for n, F in enumerate(forces):
        try:
            det.observe(n, n * DT, SimpleNamespace(F=np.asarray(F, float)))
        except RunStopped as e:
            return n, e
    return None, None


def test_nyquist_amplitude_of_a_pure_alternation_is_its_amplitude():
    """A = |sum (-1)^k F_k| / W equals a for F = P + a (-1)^k (closed form), and stops the run
    once a exceeds max_ringing x P."""
    det = RingingDetector(["w1"], DT, max_ringing=0.25, max_contact_losses=0, P_ref=[P])
    n = np.arange(4 * WINDOW + 1)
    feed(det, (P + 0.2 * P * (-1.0) ** n)[:, None])
    assert det.peak["max_nyquist_amplitude_N"] == pytest.approx(0.2 * P, rel=1e-12)
    det = RingingDetector(["w1"], DT, max_ringing=0.25, max_contact_losses=0, P_ref=[P])
    stopped, e = feed(det, (P + 0.3 * P * (-1.0) ** n)[:, None])
    assert stopped == WINDOW and e.reason == "unstable-coupling"
    assert "w1 rings at the Nyquist frequency with amplitude 21 kN = 0.3 x its static load" in str(e)


def test_physical_signals_do_not_ring():
    """A 50 Hz P2-type oscillation of 50 % and a one-step spike of 3 P stay far below 25 %:
    the 50 Hz sine leaks |sum (-1)^k sin(...)|/32 <= 1/(32 sin(pi/2 - pi f dt)) ~ 3 % of its
    amplitude into the bin, the spike H/W = 9.4 %."""
    t = np.arange(2000) * DT
    F = P * (1 + 0.5 * np.sin(2 * np.pi * 50 * t))
    F[1000] += 3 * P
    det = RingingDetector(["w1"], DT, P_ref=[P])
    assert feed(det, F[:, None]) == (None, None)
    assert det.peak["max_nyquist_relative"] <= 3 / WINDOW + 0.02


def test_contact_chatter_stops_the_run_a_flat_bounce_does_not():
    steps = int(0.01 / DT)  # one 10 ms window
    # a loss every 12 steps (1.2 ms), at steps 6 + 12 k: 8 in steps 1-100, 9 in 101-200
    chatter = np.tile(np.r_[np.full(6, P), np.zeros(6)], 40)
    det = RingingDetector(["w1"], DT, max_ringing=0, P_ref=[P])
    stopped, e = feed(det, chatter[:, None])
    assert stopped == 2 * steps  # two windows over the limit in a row
    assert "w1 loses contact 9 times in 10 ms, 2 windows in a row" in str(e)
    flat = np.full(5 * steps, P)
    flat[::280] = 0.0  # one impact (loss of contact) per wheel revolution, ~28 ms at 350 km/h
    det = RingingDetector(["w1"], DT, P_ref=[P])
    assert feed(det, flat[:, None]) == (None, None)
    assert det.peak["max_contact_losses_per_10ms"] == 1


@pytest.mark.slow
def test_the_lagged_scheme_past_its_limit_is_stopped_not_completed(tmp_path):
    """Slab track, 350 km/h, 0.3 mm weld, dt = 1e-4 s: the lagged scheme rings between 0 and
    ~490 kN with loss of contact ~1 kHz (finite, below max_force); the iterative scheme on the
    same case completes."""
    from cosim.master import prepare, run_scenario

    p = tmp_path / "s.toml"
    p.write_text("[simulation]\nend_time = 0.1\nscheme = \"lagged\"\n[train]\nx_start = 60.0\n"
                 "[[irregularity.welded_joint]]\nposition = 100.0\ndepth = 3.0e-4\n")
    o = run_scenario(prepare(p), write=False)
    assert o.summary["completed"] is False and o.summary["reason"] == "unstable-coupling"
    assert "loses contact" in o.summary["error"] and o.summary["end_time_s"] < 0.1
    o = run_scenario(prepare(p, {"simulation": {"scheme": "iterative"}}), write=False)
    assert o.summary["completed"] is True
    assert o.summary["coupling_ringing"]["max_contact_losses_per_10ms"] == 0
