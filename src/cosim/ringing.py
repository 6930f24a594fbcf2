"""Coupling instability: wheel forces that ring while every value stays finite and bounded.

A conditionally stable scheme (lagged, Gauss-Seidel) past its step limit does not always blow
up into the divergence limits: with loss of contact the Hertz law saturates the growth and the
force rings between 0 and several times the static load for the whole run. Two measures,
both per wheel, both observers of the exchanged forces only:

- **Contact chatter**: the number of times contact is lost (F falls to 0 from F > 0) in a
  window of 10 ms. Measured on slab track at 350 km/h over a 0.3 mm weld, dt = 1e-4 s: the
  lagged scheme loses contact 6 to 10 times in every 10 ms from 60 ms on (force 0 to 490 kN
  at ~1.1 kHz); a physical 60 mm wheel flat (iterative scheme) at most once per 10 ms (one
  impact per revolution). `max_contact_losses` (default 5) in two windows in a row stops the
  run.
- **Nyquist ringing**: the amplitude of the period-2 component over W = 32 steps,
  A = |sum_k (-1)^k F_k| / W (the DFT bin at 1/(2 dt)); a pure alternation of amplitude a gives
  A = a, a single spike of height H at most H/W. Above `max_ringing` x the static load the
  run stops. (The lagged instability above is *not* at Nyquist: A stays at 7 kN there, 4.5 kN
  for the wheel flat; this measure catches period-2 ringing, e.g. of an iterative scheme
  with too strong a relaxation.)

The run stops with RunStopped (reason "unstable-coupling"); the largest values of both go
into the summary either way.
"""
from __future__ import annotations

import numpy as np

from .errors import RunStopped

WINDOW = 32  # steps of the Nyquist measure
CHATTER_WINDOW = 0.01  # s
CHATTER_REPEATS = 2  # consecutive windows over the limit before the run is stopped


class RingingDetector:
    """Observer of the wheel forces; raises RunStopped when they ring (a limit 0 = off).

    labels: wheel names, e.g. "car1.wheel[2]"; dt: macro step [s].
    max_ringing: Nyquist amplitude limit relative to P_ref (static loads [N], one per wheel;
        None = the window's mean |F|, at least 1 kN).
    max_contact_losses: contact losses per 10 ms allowed (in two windows in a row).
    """

    def __init__(self, labels: list[str], dt: float, max_ringing: float = 0.25,
                 max_contact_losses: int = 5, P_ref=None):
        n = len(labels)
        self.labels, self.max_ringing, self.max_losses = labels, max_ringing, max_contact_losses
        self.P_ref = None if P_ref is None else np.asarray(P_ref, float)
        self._sum, self._abs, self._k = np.zeros(n), np.zeros(n), 0
        self.chatter_steps = max(WINDOW, int(round(CHATTER_WINDOW / dt)))
        self._losses, self._over, self._j = np.zeros(n, int), np.zeros(n, int), 0
        self._in_contact = None
        self.peak = {"max_nyquist_amplitude_N": 0.0, "max_nyquist_relative": 0.0,
                     "nyquist_time_s": None, "nyquist_wheel": None,
                     "max_contact_losses_per_10ms": 0, "chatter_time_s": None,
                     "chatter_wheel": None}

    def observe(self, n: int, t: float, ex, iterations: int = 1) -> None:
        F = ex.F
        contact = F > 0
        if n == 0 or self._in_contact is None:
            self._in_contact = contact
            return
        if self.max_ringing > 0:
            self._nyquist(F, t)
        if self.max_losses > 0:
            self._chatter(contact, t)
        self._in_contact = contact

    def _nyquist(self, F, t) -> None:
        if self._k % 2:
            self._sum -= F
        else:
            self._sum += F
        self._abs += np.abs(F)
        self._k += 1
        if self._k < WINDOW:
            return
        amplitude = np.abs(self._sum) / WINDOW
        ref = self.P_ref if self.P_ref is not None else np.maximum(self._abs / WINDOW, 1e3)
        rel = amplitude / ref
        w = int(np.argmax(rel))
        if rel[w] > self.peak["max_nyquist_relative"]:
            self.peak.update(max_nyquist_amplitude_N=float(amplitude[w]),
                             max_nyquist_relative=float(rel[w]), nyquist_time_s=float(t),
                             nyquist_wheel=self.labels[w])
        self._sum[:], self._abs[:], self._k = 0.0, 0.0, 0
        if rel[w] > self.max_ringing:
            self._stop(t, w, f"rings at the Nyquist frequency with amplitude "
                       f"{amplitude[w] / 1e3:.4g} kN = {rel[w]:.3g} x its static load over "
                       f"{WINDOW} steps (limit simulation.max_ringing = {self.max_ringing:g})")

    def _chatter(self, contact, t) -> None:
        self._losses += self._in_contact & ~contact
        self._j += 1
        if self._j < self.chatter_steps:
            return
        w = int(np.argmax(self._losses))
        if self._losses[w] > self.peak["max_contact_losses_per_10ms"]:
            self.peak.update(max_contact_losses_per_10ms=int(self._losses[w]),
                             chatter_time_s=float(t), chatter_wheel=self.labels[w])
        over = self._losses > self.max_losses
        self._over = np.where(over, self._over + 1, 0)
        losses = int(self._losses[w])
        self._losses[:], self._j = 0, 0
        if self._over[w] >= CHATTER_REPEATS:
            self._stop(t, w, f"loses contact {losses} times in {CHATTER_WINDOW * 1e3:g} ms, "
                       f"{CHATTER_REPEATS} windows in a row (limit "
                       f"simulation.max_contact_losses = {self.max_losses})")

    def _stop(self, t, w, what: str) -> None:
        raise RunStopped(f"coupling instability at t = {t:.6f} s: {self.labels[w]} {what}; the "
                         "scheme rings: use a smaller dt or the iterative scheme",
                         reason="unstable-coupling")

    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        """What a checkpoint keeps of the detector: its arrays (window sums, loss counts, the
        contact flags of the last step) and its counters and peaks (plain JSON values)."""
        arrays = {"sum": self._sum.astype(np.float64), "abs": self._abs.astype(np.float64),
                  "losses": self._losses.astype(np.int64), "over": self._over.astype(np.int64),
                  "in_contact": np.asarray(self._in_contact, dtype=bool)}
        return arrays, {"k": int(self._k), "j": int(self._j), "peak": dict(self.peak)}

    def set_state(self, arrays: dict[str, np.ndarray], counters: dict) -> None:
        """The detector as `state()` gave it (checked by the caller: shapes, windows)."""
        self._sum, self._abs = arrays["sum"].copy(), arrays["abs"].copy()
        self._losses, self._over = arrays["losses"].astype(int), arrays["over"].astype(int)
        self._in_contact = arrays["in_contact"].copy()
        self._k, self._j, self.peak = counters["k"], counters["j"], dict(counters["peak"])

    def summary(self) -> dict:
        """The largest ringing measures seen, where and when, and the limits."""
        return {**self.peak, "max_ringing": self.max_ringing,
                "max_contact_losses": self.max_losses}
