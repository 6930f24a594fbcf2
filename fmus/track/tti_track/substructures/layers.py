"""Beam layers for substructures made of beams: a concrete track bed, a base, a bridge girder.

A layer is a row of Hermite (Euler-Bernoulli) beam elements with nodes at given x. Two layers
with nodes at the same x are coupled by an interface (a distributed spring-damper between them);
the lowest layer rests on the ground through a foundation. Interfaces and foundations are

* `bonded`: consistent Winkler matrices k * integral(N^T N dx) coupling the two elements (they
  carry tension as well as compression), or
* `tensionless`: compression-only, the distributed spring-damper lumped at the nodes of the upper
  layer (k and c times the node's tributary length) and solved exactly by the model's active set.
  A foundation of this kind is the subgrade surface (a settlement `at = "surface"` opens it).

Everything is per rail.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..beam import beam_stiffness, line_matrix
from ..schema import one_of, param, positive
from .base import ForceProbe, Probe, beam_elements, beam_probe, spring_force

CONTACTS = ("bonded", "tensionless")
contact = one_of(*CONTACTS)


@dataclass
class BedParams:
    """Cast-in-place concrete track bed of CRTS I double-block track, per rail (half the bed).

    C40 concrete, E = 3.25e10 Pa (GB 50010-2010, Table 4.1.5). Section 2.8 m wide x 0.26 m thick
    (the CRTS I double-block track bed of Chinese high-speed lines, TB 10621-2014; dimensions as
    recalled, not re-checked in this project): I = 2.8 * 0.26^3 / 12 / 2 = 2.0505e-3 m4 and
    2500 kg/m3 * 2.8 m * 0.26 m / 2 = 910 kg/m. The sleeper blocks are cast into this section, so
    their concrete is already in the bed's mass."""

    E: float = param(3.25e10, "Pa", "Young's modulus of the track bed", positive)
    I: float = param(2.0505e-3, "m4", "second moment of area of the track bed, per rail", positive)
    mass: float = param(910.0, "kg/m", "track bed mass per length, per rail", positive)


def grid(a: float, b: float, points, h: float) -> np.ndarray:
    """Node positions on [a, b] [m]: both ends, the given points inside, and every interval
    between them divided into equal elements of about h [m] (at least one)."""
    tol = 1e-9 * max(1.0, abs(b - a))
    pts = np.asarray(points, dtype=float).ravel()
    inside = pts[(pts > a + tol) & (pts < b - tol)]
    key = np.unique(np.round(np.concatenate([[a], inside, [b]]), 9))
    key[0], key[-1] = a, b
    out = [key[:1]]
    for p, q in zip(key[:-1], key[1:]):
        n = max(1, int(round((q - p) / h)))
        out.append(np.append(p + (q - p) * np.arange(1, n) / n, q))  # the interval's end exactly
    return np.concatenate(out)


@dataclass
class Layer:
    """A beam with nodes at x [m] and raw DOFs nodes (n, 2) = (z, theta) per node."""

    x: np.ndarray
    nodes: np.ndarray

    @property
    def le(self) -> np.ndarray:
        return np.diff(self.x)

    @property
    def elements(self) -> np.ndarray:
        return beam_elements(self.nodes)

    def probe(self, x: float) -> Probe:
        """z at x (clipped onto the beam)."""
        return beam_probe(self.x[:-1], self.le, self.elements, float(np.clip(x, self.x[0], self.x[-1])))

    def node(self, x) -> np.ndarray:
        """Index of the node at each position x [m] (they must be nodes)."""
        x = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(self.x, x - 1e-7), 0, self.x.size - 1)
        if not np.allclose(self.x[i], x, atol=1e-7):
            raise ValueError("positions that are not nodes of the layer")
        return i

    def tributary(self) -> np.ndarray:
        """Length of beam each node stands for [m] (half of each neighbouring element)."""
        mid = 0.5 * (self.x[1:] + self.x[:-1])
        return np.diff(np.concatenate([[self.x[0]], mid, [self.x[-1]]]))


def layer(asm, x, rank: int, EI: float, mass: float, stiffness_damping: float = 0.0) -> Layer:
    """A beam layer of bending stiffness EI [N.m2] and mass [kg/m] with nodes at x [m];
    stiffness_damping beta [s] adds C = beta * K (stiffness-proportional damping)."""
    x = np.asarray(x, dtype=float)
    lay = Layer(x, asm.beam_dofs(x, rank))
    K = beam_stiffness(EI, lay.le)
    asm.add("K", lay.elements, K)
    asm.add("M", lay.elements, line_matrix(mass, lay.le))
    if stiffness_damping > 0:
        asm.add("C", lay.elements, stiffness_damping * K)
    return lay


def interface(asm, upper: Layer, lower: Layer, k: float, c: float, kind: str, where: str) -> None:
    """Distributed spring k [N/m2] and damper c [N.s/m2] between `upper` and `lower` along the
    upper layer (every upper node must be a node of the lower layer); kind bonded|tensionless."""
    j = lower.node(upper.x)
    if kind == "tensionless":
        t = upper.tributary()
        asm.tensionless(upper.nodes[:, 0], lower.nodes[j, 0], k * t, c * t, where=where)
        return
    if not np.allclose(lower.x[j[1:]] - lower.x[j[:-1]], upper.le) or np.any(np.diff(j) != 1):
        raise ValueError("a bonded interface needs the same elements above and below")
    lo = np.stack([lower.nodes[j[:-1], 0], lower.nodes[j[:-1], 1],
                   lower.nodes[j[1:], 0], lower.nodes[j[1:], 1]], -1)
    pair = np.concatenate([upper.elements, lo], -1)
    for which, q in (("K", k), ("C", c)):
        if q > 0:
            W = line_matrix(q, upper.le)
            asm.add(which, pair, np.block([[W, -W], [-W, W]]))


def foundation(asm, lay: Layer, k: float, c: float, kind: str, where: str) -> None:
    """Distributed spring k [N/m2] and damper c [N.s/m2] from `lay` to the ground; tensionless
    ones are the subgrade surface (a settlement at = "surface" opens them)."""
    if kind == "tensionless":
        t = lay.tributary()
        asm.tensionless(lay.nodes[:, 0], None, k * t, c * t, where=where, surface=True)
        return
    asm.add("K", lay.elements, line_matrix(k, lay.le), ground=True)
    if c > 0:
        asm.add("C", lay.elements, line_matrix(c, lay.le), ground=True)


def support_force(upper: Layer, lower: Layer | None, k: float, c: float, kind: str,
                  x: float) -> ForceProbe:
    """The force per metre [N/m] at x of an interface (lower: the layer below) or a foundation
    (lower None) made by `interface` / `foundation`: bonded, the interpolated line load
    k (z_upper - z_lower) + c (v_upper - v_lower); tensionless, the lumped spring of the upper
    layer's node nearest to x over its tributary length (0 while open)."""
    if kind == "tensionless":
        i = int(np.argmin(np.abs(upper.x - x)))
        t = float(upper.tributary()[i])
        return ForceProbe(np.zeros(0, int), np.zeros(0), np.zeros(0),
                          tensionless=int(upper.nodes[i, 0]), scale=1.0 / t)
    return spring_force(upper.probe(x), None if lower is None else lower.probe(x), k, c)


def fastener_nodes(lay: Layer, xf: np.ndarray) -> np.ndarray:
    """Raw z DOF of `lay` under each fastener at xf [m] (fasteners beyond the layer's ends sit
    on its end nodes)."""
    return lay.nodes[lay.node(np.clip(xf, lay.x[0], lay.x[-1])), 0]


__all__ = ["CONTACTS", "contact", "BedParams", "grid", "Layer", "layer", "interface",
           "foundation", "support_force", "fastener_nodes"]
