"""The protocol every substructure kind follows, and what it hands back to the model.

A substructure is one class per file in this package:

    class Slab:
        kind = "slab"                        # the name in a layout section
        Params = SlabParams                  # its parameter dataclass (schema.param fields)

        @staticmethod
        def default_fastener() -> FastenerParams: ...
        @staticmethod
        def check(section, problems) -> None: ...     # rules across its keys (optional)
        @staticmethod
        def build(ctx: Context) -> Support: ...       # add its elements below the fasteners
        @staticmethod
        def monitor_layers(params) -> tuple: ...       # its LAYERS below the rail, top down

`build` adds DOFs, elements, springs, masses, fixed supports and tensionless springs to
`ctx.asm` for the section's x-range and returns the DOF under each fastener of the section (the
model adds the fasteners themselves, from the rail), the linear probes its monitor quantities are
read with, and the DOFs at its ends that a neighbouring substructure of the same make may share.
A new kind is a new file here plus one line in `__init__.py`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..assembly import Assembler


@dataclass
class Probe:
    """A linear functional of the displacement field: value = weights . U[dofs] (raw DOFs).

    weights (k,) for one quantity, or (q, k) for q quantities read at once (e.g. the three
    stresses of a continuum point). Applied to u, v or a it gives the value, rate or acceleration.
    """

    dofs: np.ndarray
    weights: np.ndarray


@dataclass
class ForceProbe:
    """The force in the springs below a layer at a point, compression positive, per support [N]
    or per metre of track [N/m] (monitors.LAYER_FORCE_UNITS says which for each layer):
    value = k_weights . u[dofs] + c_weights . v[dofs] (raw DOFs; the springs and the dampers).

    ground_k: the stiffness of the part that ends on the ground (a settlement `at = "base"` of
    the ground at x moves its far end: value -= ground_k * s(x)). tensionless: the raw upper DOF
    of a compression-only spring whose force this is (the model's active set then gives it: 0
    when open), `scale` turning its force [N] into the quantity (1 / tributary length [1/m]).
    """

    dofs: np.ndarray
    k_weights: np.ndarray
    c_weights: np.ndarray
    ground_k: float = 0.0
    tensionless: int = -1
    scale: float = 1.0


@dataclass
class Context:
    """What a substructure builds on: the assembler and its section below the rail."""

    asm: Assembler
    section: object            # layout.Section: kind, x0, x1, params, fastener, index
    fasteners: np.ndarray      # x of the fasteners of this section [m]
    left: object = None        # the neighbouring Section before this one (None: track start)
    right: object = None       # the neighbouring Section after this one (None: track end)

    @property
    def label(self) -> str:
        return self.section.label


# probe(x [m], depth [m below the top of the structure]) -> Probe, or None if the kind has no such
# quantity at that point
ProbeFn = Callable[[float, float], "Probe | None"]


@dataclass
class Support:
    """What a substructure hands back to the model.

    below: raw DOF under each fastener of the section (-1: the fastener sits on the rigid ground).
    probes: named probe functions, see PROBES.
    ends: {"left": {key: dof}, "right": {key: dof}}: DOFs at the section ends that are tied to
        the neighbour's DOFs with the same key (e.g. continuum nodes at equal depth).
    fields: named callables U_raw -> JSON-able dict (e.g. the stress field of a continuum).
    surface: raw DOFs of the top of the subgrade (for settlement at = "surface" on fixed DOFs).
    """

    below: np.ndarray
    probes: dict[str, ProbeFn] = field(default_factory=dict)
    ends: dict[str, dict] = field(default_factory=dict)
    fields: dict[str, Callable] = field(default_factory=dict)


# The probe names the model knows (monitor quantities are read through them):
#   "layer":  the structure right under the fastener (slab, sleeper, concrete bed, top of the
#             continuum), its vertical displacement -> monitor slab.z / slab.v / slab.a
#   "bridge": the girder's vertical displacement -> monitor bridge.z / bridge.a, girder.z|v|a
#   "stress": (3, k) weights giving sigma_xx, sigma_zz, sigma_xz [Pa, tension positive] at
#             (x, depth) -> monitor stress.xx / .zz / .xz (and von Mises from them)
#   "base", "subgrade": the vertical displacement of that layer (its top surface)
#             -> monitor base.z|v|a, subgrade.z|v|a
#   "slab.F", "base.F", "subgrade.F", "girder.F": a ForceProbe, the force in the springs below
#             that layer -> monitor <layer>.F
# A kind lists the layers it has (besides the rail) in `monitor_layers(params)`.
PROBES = ("layer", "bridge", "stress", "base", "subgrade", "slab.F", "base.F", "subgrade.F",
          "girder.F")
# the monitor layers of the scenario (`monitors = [{x, layer}]`), from the top down
LAYERS = ("rail", "slab", "base", "subgrade", "girder")


def beam_probe(el_x0: np.ndarray, el_le: np.ndarray, el_dofs: np.ndarray, x: float) -> Probe:
    """Hermite interpolation of z at x over beam elements starting at el_x0 [m] with lengths
    el_le [m] and raw DOFs el_dofs (n, 4) = (z1, theta1, z2, theta2), sorted by x."""
    from ..beam import shape

    k = int(np.clip(np.searchsorted(el_x0, x, side="right") - 1, 0, el_x0.size - 1))
    xi = float(np.clip((x - el_x0[k]) / el_le[k], 0.0, 1.0))
    return Probe(el_dofs[k], shape(xi, el_le[k]))


def beam_elements(nodes: np.ndarray) -> np.ndarray:
    """(n - 1, 4) element DOFs (z1, theta1, z2, theta2) of a beam with node DOFs (n, 2)."""
    return np.stack([nodes[:-1, 0], nodes[:-1, 1], nodes[1:, 0], nodes[1:, 1]], -1)


def nearest_probe(x_points: np.ndarray, dofs: np.ndarray, x: float) -> Probe:
    """The DOF of the point nearest to x (e.g. the nearest sleeper)."""
    j = int(np.argmin(np.abs(x_points - x)))
    return Probe(np.array([dofs[j]]), np.array([1.0]))


class OutsideError(ValueError):
    """Raised by a probe function for a point outside its structure (e.g. a monitor depth below
    the bottom of a continuum); the message says why, the model names the monitor."""


def spring_force(upper: Probe, lower: Probe | None, k: float, c: float) -> ForceProbe:
    """The force of springs k and dampers c between the points `upper` and `lower` (None: the
    ground) read by two displacement probes: k (z_upper - z_lower) + c (v_upper - v_lower).
    Distributed springs [N/m2, N.s/m2] between Hermite-interpolated beams give the force per
    metre [N/m] at x (the consistent Winkler matrices are exactly this line load)."""
    if lower is None:
        w = np.asarray(upper.weights, dtype=float)
        return ForceProbe(np.asarray(upper.dofs), k * w, c * w, ground_k=k)
    dofs = np.concatenate([upper.dofs, lower.dofs])
    w = np.concatenate([np.asarray(upper.weights, float), -np.asarray(lower.weights, float)])
    return ForceProbe(dofs, k * w, c * w)
