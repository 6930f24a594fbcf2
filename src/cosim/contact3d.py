"""The 3D model's wheel–rail force law: wheelset pose and rail response in, forces out.

For every wheelset and side, from the wheelset's pose and rates (vehicle outputs), the rail's
response at the wheel's contact (track outputs) and the irregularity of each rail:

1. relative lateral shift of the wheel on its rail, y_rel = y_wheelset − (y_rail + y_irr);
   the contact points (two per wheel: tread and flange side) come from the rigid contact
   table at that shift (`cosim.wheelrail.geometry.ContactTable`);
2. the rails' vertical positions w = z_rail + η_irr define a track plane (mid height w̄ and
   cross-level roll φ_t = (w_R − w_L)/(2d), d the contact points' half distance); the
   wheelset's height and roll relative to that plane and to the rigid pose at y_rel give each
   point's normal penetration (`normal_penetration`'s first-order formula), corrected by the
   rail's own roll between the slot's load position and the point;
3. Hertz normal force N = (δ_n/G)^{3/2} per point, G from the point's curvatures
   (`hertz.py`, precomputed per table row), or one given G for every point (`G`: a 2D
   study's [contact] G repeated in 3D; the creep ellipse stays the curvatures');
4. creepages with the rail velocities (`creep.py`), Kalker's linear coefficients at the
   point's ellipse (`kalker.py`; f11, f22 ∝ N^{2/3}, f23 ∝ N, f33 ∝ N^{4/3}, precomputed per
   table row), Shen–Hedrick–Elkins saturation with μ;
5. the forces on the wheel in track axes (the contact frame turned by the cross-level),
   summed into the wheelset wrench (Fy, Fz, Mx, My, Mz about its centre, as
   `Vehicle3D.contact_generalised_forces` sums them) and, per wheel, the rail load
   (vertical F down +, lateral Fy +y, load position e on the rail head).

Per wheel it also gives Q (vertical wheel load, −ΣF_z), Y (lateral force of the wheel on the
rail, +y), the derailment coefficient σY/Q (σ = −1 left, +1 right: positive when the wheel
pushes its rail outward, i.e. flange contact) and per wheelset H = Y_left + Y_right.

`evaluate` runs the law compiled (`contact3d_kernel`, C through ctypes, with the analytic
derivatives of the rail loads for the contact solver's Newton: `flat`, `FlatContact`) where a C
compiler is found, else `evaluate_numpy`, the reference (the same to round-off; the tests
compare both).

Arrays: per wheelset (n,), per wheel (n, 2) [wheelset, side 0 = left, 1 = right], per point
(n, 2, 2) [wheelset, side, point 0 = field-side/tread, 1 = flange side]. Stated
approximations (docs/3d.md): rigid zero-yaw geometry per side at the side's own shift;
first order in the roll off the rigid pose; the rail's roll moves the point vertically
(roll × lateral offset) but does not tilt the contact angle.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import contact3d_kernel as kernel
from .errors import CosimError, ParameterError
from .wheelrail.creep import WheelsetMotion, creep_forces, creepages, track_forces
from .wheelrail.geometry import SIDES, ContactPoint, ContactTable
from .wheelrail.hertz import contact_modulus, hertz_contact
from .wheelrail.kalker import CreepCoefficients, kalker_coefficients

SIGMA = np.array(SIDES, dtype=float)  # -1 left, +1 right
SIDE_NAMES = ("left", "right")
# quantities per table row and point, interpolated together (one gather per evaluation)
GAP_FADE = 2e-4  # m: gap added across a table cell to a point that vanishes in it (> a wheel's penetration ~0.1 mm: unloaded by the far node, and as gentle as that allows)
B_FLOOR = 0.1  # smallest lateral curvature sum, as a fraction of the rolling one (conformal points)
_SIDE = np.array([0, 1])
_POINT = kernel.ROW


class ContactRangeError(CosimError):
    """A wheel left the contact table (flange climb beyond the range); names the wheelset, the
    side and the shift."""


@dataclass(frozen=True)
class Wheelsets:
    """Wheelset motion (vehicle3d outputs), arrays (n,): y, z [m], roll, yaw [rad], vy, vz
    [m/s], vroll, vyaw [rad/s], vpitch [rad/s] (spin perturbation: total spin −V/r0 + vpitch)."""

    y: np.ndarray
    z: np.ndarray
    roll: np.ndarray
    yaw: np.ndarray
    vy: np.ndarray
    vz: np.ndarray
    vroll: np.ndarray
    vyaw: np.ndarray
    vpitch: np.ndarray

    @classmethod
    def at_rest(cls, n: int, **values) -> "Wheelsets":
        """n centred wheelsets, every field 0 unless given."""
        z = np.zeros(n)
        return cls(**{k: np.asarray(values.get(k, z), dtype=float) * np.ones(n) for k in
                      cls.__dataclass_fields__})


@dataclass(frozen=True)
class Rails:
    """Rail response at each wheel's load position (track3d outputs), arrays (n, 2):
    z, v [m, m/s] vertical at the load position e (down +, roll × e included), y, vy [m, m/s]
    lateral at the running surface (+y), roll, vroll [rad, rad/s] (right side down +), and the
    load positions e [m] the response was computed at."""

    z: np.ndarray
    v: np.ndarray
    y: np.ndarray
    vy: np.ndarray
    roll: np.ndarray | float = 0.0
    vroll: np.ndarray | float = 0.0
    e: np.ndarray | float = 0.0

    @classmethod
    def rigid(cls, n: int) -> "Rails":
        z = np.zeros((n, 2))
        return cls(z, z, z, z)

    def flat(self) -> np.ndarray:
        """(8n,) z, y, v, vy in the contact solver's flat order: [z|y block, v|vy block][rail]
        [z|v, y|vy][wheelset] (`contact3d_kernel`'s resp)."""
        r = np.empty((2, 2, 2, self.z.shape[0]))
        r[0, :, 0], r[0, :, 1], r[1, :, 0], r[1, :, 1] = self.z.T, self.y.T, self.v.T, self.vy.T
        return r.ravel()


@dataclass(frozen=True)
class RailIrregularity:
    """Irregularity at each wheel, arrays (n, 2) per rail: vertical eta [m] (> 0: running
    surface lower), lateral lat [m] (+y), and their rates along the wheel's path eta_rate,
    lat_rate [m/s] (V · d/dx)."""

    eta: np.ndarray
    lat: np.ndarray
    eta_rate: np.ndarray
    lat_rate: np.ndarray

    @classmethod
    def none(cls, n: int) -> "RailIrregularity":
        z = np.zeros((n, 2))
        return cls(z, z, z, z)


@dataclass
class ContactForces:
    """What the law gives (arrays as in the module docstring)."""

    shift: np.ndarray          # (n, 2) relative lateral shift of each wheel on its rail [m]
    penetration: np.ndarray    # (n, 2, 2) normal penetration [m] (< 0: separated)
    N: np.ndarray              # (n, 2, 2) normal force [N]
    creep: tuple               # (Fx, Fy, Mz) per point, contact frame, on the wheel [N, N, N.m]
    force: np.ndarray          # (n, 2, 2, 3) force on the wheel, track axes [N]
    moment: np.ndarray         # (n, 2, 2, 3) spin moment on the wheel, track axes [N.m]
    offset: np.ndarray         # (n, 2, 2, 2) contact point from the wheelset centre (b, h) [m]
    e_point: np.ndarray        # (n, 2, 2) lateral position on the rail head [m]
    rail_e: np.ndarray | float = 0.0  # (n, 2) load positions the rail response was at [m]

    @cached_property  # (read many times per step: Newton residual, loads, records)
    def Q(self) -> np.ndarray:
        """(n, 2) vertical wheel load [N] (compression +)."""
        return -self.force[..., 2].sum(-1)

    @cached_property
    def Y(self) -> np.ndarray:
        """(n, 2) lateral force of the wheel on the rail [N], +y."""
        return -self.force[..., 1].sum(-1)

    @cached_property
    def wrench(self) -> np.ndarray:
        """(n, 5) Fy, Fz, Mx, My, Mz on each wheelset about its centre [N, N.m]."""
        F, M = self.force, self.moment
        b, h = self.offset[..., 0], self.offset[..., 1]
        Fx, Fy, Fz = F[..., 0], F[..., 1], F[..., 2]
        w = np.empty(F.shape[:1] + (5,))
        w[:, 0] = Fy.sum((1, 2))
        w[:, 1] = Fz.sum((1, 2))
        w[:, 2] = (b * Fz - h * Fy + M[..., 0]).sum((1, 2))
        w[:, 3] = (h * Fx + M[..., 1]).sum((1, 2))
        w[:, 4] = (-b * Fx + M[..., 2]).sum((1, 2))
        return w

    @cached_property
    def e(self) -> np.ndarray:
        """(n, 2) load position on the rail head [m]: the vertical-force-weighted position of
        the points keeps the moment F·e exact (the loaded point's, or the tread's, without load)."""
        Fv = np.maximum(-self.force[..., 2], 0.0)
        total = Fv.sum(-1)
        lead = np.where(self.N[..., 1] > self.N[..., 0], self.e_point[..., 1], self.e_point[..., 0])
        lead = np.where(np.isfinite(lead), lead, np.nan_to_num(self.e_point[..., 0]))
        return np.where(total > 0, (Fv * np.nan_to_num(self.e_point)).sum(-1) /
                        np.where(total > 0, total, 1.0), lead)

    @cached_property
    def roll_lever(self) -> tuple[np.ndarray, np.ndarray]:
        """(lever, clearance) (n, 2) per wheel: the largest |e_point − rail_e| of its loaded
        points [m] (a change Δθ of the rail roll moves them by Δθ·lever toward the rail) and
        the smallest roll change that brings an unloaded point into contact, −pen/|e_point −
        rail_e| [rad] (inf: none)."""
        arm = np.abs(self.e_point - np.asarray(self.rail_e)[..., None])  # NaN: no point
        loaded = self.N > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = np.where(~loaded & (arm > 0), -self.penetration / arm, np.inf)
        return np.where(loaded, arm, 0.0).max(-1), reach.min(-1)

    @property
    def rail_load(self) -> tuple[np.ndarray, np.ndarray]:
        """(F, Fy) on each rail at each wheel [N]: vertical down +, lateral +y."""
        return self.Q, self.Y

    @property
    def derailment(self) -> np.ndarray:
        """(n, 2) σ·Y/Q: > 0 when the wheel pushes its rail outward (0 without load)."""
        Q = self.Q
        return np.where(Q > 0, SIGMA * self.Y / np.where(Q > 0, Q, 1.0), 0.0)

    @property
    def H(self) -> np.ndarray:
        """(n,) lateral force of each wheelset on the track [N], +y."""
        return self.Y.sum(-1)


class WheelRailContact:
    """The 3D force law over a contact table (built once per run).

    Args:
        table: the rigid contact table of the wheel–rail pair.
        speed: running speed V [m/s] (> 0).
        mu: friction coefficient [-] (> 0).
        E, nu: Young's modulus [Pa] and Poisson's ratio [-] of wheel and rail (steel).
        labels: a name per wheelset for messages (default "wheelset[i]").
        G: the Hertz constant [m/N^{2/3}] of every point, N = (δ_n/G)^{3/2}, in place of the
            one from the points' curvatures (None, the default); Kalker's coefficients keep
            the curvatures' ellipse (the creep law is not the normal stiffness).
        compiled: evaluate with the C kernel (`contact3d_kernel`) when it can be built;
            False (or no compiler, or TTI_KERNELS=numpy) keeps the numpy law, the reference.
    """

    def __init__(self, table: ContactTable, speed: float, mu: float, E: float = 2.1e11,
                 nu: float = 0.3, labels: list[str] | None = None, compiled: bool = True,
                 G: float | None = None):
        if not (np.isfinite(mu) and mu > 0):
            raise ParameterError("mu", mu, "must be a friction coefficient > 0 [-]")
        if not (np.isfinite(speed) and speed > 0):
            raise ParameterError("speed", speed, "must be > 0 [m/s] (creepages are slip per "
                                 "running speed)")
        if G is not None and not (isinstance(G, (int, float)) and np.isfinite(G) and G > 0):
            raise ParameterError("G", G, "must be a Hertz constant > 0 [m/N^(2/3)]")
        self.G = None if G is None else float(G)  # the given normal stiffness, or None
        self.table, self.V, self.mu, self.labels = table, float(speed), float(mu), labels
        pair = table.pair
        self.r0 = pair.r0
        self.rail_centre = pair.placement[0]  # Y0: the right rail's head centreline [m]
        E_star = contact_modulus(E, nu)
        G_shear = E / (2 * (1 + nu))
        ok = np.isfinite(table.gap)
        A = np.where(ok, 0.5 * table.curv_x_wheel, 1.0)
        B = np.where(ok, 0.5 * (table.kappa_wheel + table.kappa_rail), 1.0)
        # Hertz needs B > 0. The tables have conformal points (B <= 0) only where a gap
        # minimum sits on a profile's curvature break (UIC60's R300/R80 joint near the centred
        # S1002 contact), where the curvature is ambiguous: B is floored at B_FLOOR x A there
        # (docs/3d.md, limits); `conformal` counts the points so treated.
        self.conformal = ok & ~(B > B_FLOOR * A)
        h = hertz_contact(A, np.where(self.conformal, B_FLOOR * A, B), E_star)
        C = kalker_coefficients(h.alpha / h.beta, nu)
        ab = h.alpha * h.beta  # a b = αβ N^{2/3}
        rows = dict(gap=np.where(ok, table.gap, np.inf), eta=table.eta, r=table.r,
                    delta=table.delta, e=table.Y - SIGMA[:, None] * self.rail_centre,
                    # both paths read G from these rows: the override holds in C as in numpy
                    G=np.where(ok, h.G if self.G is None else self.G, np.nan),
                    c11=G_shear * ab * C[..., 0], c22=G_shear * ab * C[..., 1],
                    c23=G_shear * ab**1.5 * C[..., 2], c33=G_shear * ab**2 * C[..., 3])
        self._rows = np.stack([np.nan_to_num(rows[k], nan=0.0, posinf=np.inf)
                               if k not in ("G", "gap") else rows[k] for k in _POINT], -1)
        # each table cell's two rows side by side, quantity first: one gather per evaluation
        # gives (K, n, 2, lo/hi, point), unpacked per quantity without a transpose
        self._cells = np.ascontiguousarray(
            np.moveaxis(np.stack([self._rows[:-1], self._rows[1:]], 2), -1, 0))
        self._rigid = np.stack([table.z - table.z[len(table.y) // 2], table.roll], -1)
        self._rigid_cells = np.stack([self._rigid[:-1], self._rigid[1:]], 1)
        self._lo, self._step = float(table.y[0]), float(table.y[1] - table.y[0])
        self._n = len(table.y)
        Yc = np.abs(table.contact("Y")[len(table.y) // 2])
        self.half_distance = float(Yc.mean())  # d: the centred contacts' half distance [m]
        lib = kernel.library() if compiled else None
        params = dict(lo=self._lo, step=self._step, n_rows=self._n, half_distance=self.half_distance,
                      V=self.V, r0=self.r0, mu=self.mu, gap_fade=GAP_FADE)
        self.kernel = None if lib is None else kernel.CompiledLaw(
            lib, self._rows, self._rigid, np.array([params[k] for k in kernel.PARAMS]))

    # --- table lookup per side ------------------------------------------------------------
    def _lookup(self, shift):
        """Point quantities (K, n, 2, 2) (K as in _POINT) and rigid pose (n, 2, 2) at each
        wheel's own shift."""
        x = (shift - self._lo) / self._step
        bad = ~((x >= 0) & (x <= self._n - 1))
        if bad.any():
            raise self._range_error(*np.argwhere(bad)[0], shift)
        i = np.minimum(x.astype(int), self._n - 2)
        w = (x - i)[..., None]
        cell = self._cells[:, i, _SIDE]                   # (K, n, 2, 2: lo/hi, 2)
        lo, hi = cell[..., 0, :], cell[..., 1, :]
        with np.errstate(invalid="ignore"):
            rows = lo + w * (hi - lo)
        # a point present in one row only (the set of gap minima changes in this cell): that
        # row's values, its gap rising by GAP_FADE across the cell toward the row without it,
        # so that its force fades out continuously (a jump would stall the contact Newton)
        has_lo, has_hi = np.isfinite(lo[0]), np.isfinite(hi[0])
        one = has_lo != has_hi
        if one.any():
            present = np.where(has_lo, lo, hi)
            toward_absent = np.where(has_lo, w, 1 - w)
            present[0] = present[0] + toward_absent * GAP_FADE
            rows = np.where(one, present, rows)
        r = self._rigid_cells[i]                          # (n, 2, 2: lo/hi, 2)
        rigid = r[:, :, 0] + w * (r[:, :, 1] - r[:, :, 0])
        return rows, rigid

    def _range_error(self, i, s, shift) -> ContactRangeError:
        """The error for wheel (i, s) off the table (the same text on both paths)."""
        hi = self._lo + (self._n - 1) * self._step
        return ContactRangeError(
            f"{self._label(i)}, {SIDE_NAMES[s]} wheel: lateral shift on the rail = "
            f"{shift[i, s] * 1e3:.4g} mm is outside the contact table [{self._lo * 1e3:g}, "
            f"{hi * 1e3:g}] mm (flange climb beyond the tabulated range; widen "
            "wheelrail.table_range if the profiles cover it)")

    def _label(self, i) -> str:
        return self.labels[i % len(self.labels)] if self.labels else f"wheelset[{i + 1}]"

    # --- the law --------------------------------------------------------------------------
    def evaluate(self, ws: Wheelsets, rails: Rails, irr: RailIrregularity) -> ContactForces:
        """Contact forces for the wheelsets on the rails (see the module docstring): the C
        kernel's, else `evaluate_numpy`'s (the same to round-off)."""
        if self.kernel is None:
            return self.evaluate_numpy(ws, rails, irr)
        flat = self.flat(ws, irr, rails.roll, rails.vroll, rails.e)
        flat(rails.flat(), derivatives=False)
        return flat.forces()

    def flat(self, ws: Wheelsets, irr: RailIrregularity, roll, vroll, e) -> "FlatContact | None":
        """The compiled law at these wheelsets, irregularity, rail rolls and load positions as
        a function of the flat rail response (`FlatContact`); None on the numpy path."""
        return None if self.kernel is None else FlatContact(self, ws, irr, roll, vroll, e)

    def evaluate_numpy(self, ws: Wheelsets, rails: Rails, irr: RailIrregularity) -> ContactForces:
        """The law in numpy: the reference and the fallback without a C compiler."""
        w = rails.z + irr.eta                      # (n, 2) rail heights at the slots
        phi_t = (w[:, 1] - w[:, 0]) / (2 * self.half_distance)
        w_mid = 0.5 * (w[:, 0] + w[:, 1])
        shift = ws.y[:, None] - (rails.y + irr.lat)
        P, rigid = self._lookup(shift)
        gap, eta, r, delta, e_p, G, c11, c22, c23, c33 = P
        dz = (ws.z - w_mid)[:, None] - rigid[..., 0]          # (n, 2)
        droll = (ws.roll - phi_t)[:, None] - rigid[..., 1]
        sig = SIGMA[:, None]
        roll_r = np.asarray(rails.roll)[..., None]
        de = e_p - np.asarray(rails.e)[..., None]  # point off the slot's load position
        with np.errstate(invalid="ignore"):
            pen = (-sig * r * np.sin(delta) * droll[..., None]
                   + np.cos(delta) * (dz[..., None] + eta * droll[..., None] - gap - roll_r * de))
        pen = np.where(np.isfinite(pen), pen, -1.0)
        loaded = pen > 0  # (an absent point has pen = -1; every present point has a finite G)
        d = np.where(loaded, pen, 0.0)
        N = np.where(loaded, (d / np.where(loaded, G, 1.0)) ** 1.5, 0.0)
        roll = ws.roll[:, None, None]
        delta_abs = delta - sig * phi_t[:, None, None]  # the contact frame turned by the cross-level
        c, s = np.cos(roll), np.sin(roll)
        b = eta * c - r * s
        h = eta * s + r * c
        point = ContactPoint(np.broadcast_to(sig, N.shape), delta_abs, b, h)
        col = (slice(None), None, None)
        motion = WheelsetMotion(self.V, ws.vy[col], ws.vz[col], roll, ws.vroll[col],
                                ws.yaw[col], ws.vyaw[col], self.V / self.r0 - ws.vpitch[col])
        vroll_r = np.asarray(rails.vroll)[..., None]
        rail_v = ((rails.vy + irr.lat_rate)[..., None],
                  (rails.v + irr.eta_rate)[..., None] + vroll_r * de)
        xi = creepages(motion, point, rail_v, self.r0)
        N23 = np.cbrt(N) ** 2
        coeff = CreepCoefficients(c11 * N23, c22 * N23, c23 * N, c33 * N23 * N23)
        Fx, Fy, Mz = creep_forces(*xi, coeff, N, self.mu)
        Fx_t, Fy_t, Fz_t = track_forces(Fx, Fy, N, point)
        force = np.empty(N.shape + (3,))  # (filled in place: np.stack costs more on small arrays)
        force[..., 0], force[..., 1], force[..., 2] = Fx_t, Fy_t, Fz_t
        moment = np.empty(N.shape + (3,))
        moment[..., 0] = 0.0
        moment[..., 1] = Mz * sig * np.sin(delta_abs)
        moment[..., 2] = Mz * np.cos(delta_abs)
        offset = np.empty(N.shape + (2,))
        offset[..., 0], offset[..., 1] = b, h
        return ContactForces(shift, pen, N, (Fx, Fy, Mz), force, moment, offset,
                             np.where(np.isfinite(gap), e_p, np.nan), rails.e)

    # --- static start -----------------------------------------------------------------------
    def compression(self, Q) -> np.ndarray:
        """Vertical approach Δz [m] of a centred wheel at rest that carries the load Q [N]
        (arrays (n, 2)): Σ_points N cos δ = Q (the static start's Hertz compression)."""
        Q = np.asarray(Q, dtype=float)
        if np.any(~np.isfinite(Q) | (Q < 0)):
            raise ParameterError("Q", Q.tolist(), "a static wheel load must be finite and >= 0 [N]")
        P, _ = self._lookup(np.zeros(Q.shape))  # the centred rigid pose is z = 0, roll = 0
        gap, _, _, delta, _, G = P[:6]
        c = np.cos(delta)

        def load(dz):
            d = np.maximum(c * (dz[..., None] - gap), 0.0)
            return np.where(np.isfinite(G), (d / np.where(np.isfinite(G), G, 1.0)) ** 1.5 * c, 0.0).sum(-1)

        lo, hi = np.zeros(Q.shape), np.full(Q.shape, 1e-3)  # 1 mm carries far more than a wheel
        for _ in range(80):  # bisection: monotone, robust with two points; 1e-3 / 2^80 m
            mid = 0.5 * (lo + hi)
            more = load(mid) < Q
            lo, hi = np.where(more, mid, lo), np.where(more, hi, mid)
        return 0.5 * (lo + hi)

    def equivalent_G(self, Q: float) -> float:
        """The 2D law's G [m/N^{2/3}] with the same vertical compression at the load Q [N] as
        the centred wheel (G_2D = Δz / Q^{2/3}; the reduction to 2D uses it)."""
        return float(self.compression(np.array([[Q, Q]]))[0, 0] / Q ** (2 / 3))


class FlatContact:
    """The compiled law with the wheelsets, irregularity, rail roll and load positions fixed,
    on flat arrays in the kernel's reused buffers (the contact solver's entry point):

    - `__call__`: rail response (`Rails.flat` order) in, rail loads g (4n,: [rail][F|Fy]
      [wheelset], the solver's flat order) out, and optionally D = dg/d(response) (4n, 8n);
    - `solve`: with a linear rail model response = free + C x (`set_rail_model`), the loads
      x = g(x) by Newton (Jacobian I − D C), the whole iteration in one call;
    - `forces()` builds the ContactForces of the last call only (the solver needs them for
      its converged answer, not per iteration).
    """

    def __init__(self, law: WheelRailContact, ws: Wheelsets, irr: RailIrregularity, roll,
                 vroll, e):
        self.law, self.kernel, self.ws, self.irr = law, law.kernel, ws, irr
        self._bind(roll, vroll, e)

    D = property(lambda self: self.kernel.D, doc="dg/d(response) (4n, 8n) of the last call")
    g = property(lambda self: self.kernel.g, doc="rail loads g (4n,) of the last call")
    expected = property(lambda self: self.kernel.expected,
                        doc="free + C g (8n,) at the last solve's loads g")

    def _bind(self, roll, vroll, e) -> None:
        k = self.kernel
        k.bind(self.ws.y.shape[0])
        k.owner = self  # (the buffers hold this one's inputs)
        k.ws[:] = tuple(getattr(self.ws, name) for name in kernel.WHEELSET)  # (one copy)
        irr = self.irr  # (in kernel.SIDE's order)
        for j, value in enumerate((roll, vroll, e, irr.eta, irr.lat, irr.eta_rate, irr.lat_rate)):
            k.side[j] = value

    def at(self, rails: Rails) -> ContactForces:
        """The ContactForces at `rails` (its roll, vroll and e too) for these wheelsets and
        irregularity: `evaluate` without packing the wheelsets again."""
        k = self.kernel
        if k.owner is self:  # only the rail roll, its rate and e are new (kernel.SIDE[:3])
            k.side[0], k.side[1], k.side[2] = rails.roll, rails.vroll, rails.e
        else:
            self._bind(rails.roll, rails.vroll, rails.e)
        self(rails.flat(), derivatives=False)
        return self.forces()

    def __call__(self, response: np.ndarray, derivatives: bool = True) -> np.ndarray:
        """g (4n,) at the rail response (8n,) (a view of the scratch: use before the next call);
        D in self.D when `derivatives`. Raises ContactRangeError as the numpy law does."""
        k = self.kernel
        k.resp[:] = response
        self._check(k.run(derivatives))
        return k.g

    def set_rail_model(self, free: np.ndarray, C: np.ndarray) -> None:
        """response = free + C x: free (8n,) and C (8n, 4n) in the flat orders."""
        self.kernel.free[:] = free
        self.kernel.C[:] = C

    def solve(self, x0: np.ndarray, tol: float, max_iterations: int) -> tuple[int | None, float]:
        """The contact solve from the flat loads x0 in one call (`ContactSolver`'s rules):
        (iterations, or None if not converged; the last max |dx| [N]); the answer's loads in
        self.g, the rail model's response at them in self.expected, `forces()` its
        ContactForces. Raises ContactRangeError as the law does."""
        k = self.kernel
        k.x[:] = x0
        status, iterations, dmax = k.solve(tol, max_iterations)
        if status == -2:
            return None, dmax
        self._check(status)
        return iterations, dmax

    def _check(self, status: int) -> None:
        if status == -1:
            raise CosimError("3D contact: singular Newton Jacobian I - D C (a rail model or "
                             "contact state without stiffness)")
        if status:
            raise self.law._range_error((status - 1) // 2, (status - 1) % 2, self.kernel.shifts())

    def forces(self) -> ContactForces:
        """The ContactForces of the last call (views of one copy of the buffers)."""
        k = self.kernel
        point, wheel, wrench = k.results()
        P, W = kernel.POINT, kernel.WHEEL
        fx, mx, b = P["force_x"], P["moment_x"], P["b"]
        f = ContactForces(wheel[W["shift"]], point[..., P["pen"]], point[..., P["N"]],
                          (point[..., P["Fx"]], point[..., P["Fy"]], point[..., P["Mz"]]),
                          point[..., fx:fx + 3], point[..., mx:mx + 3], point[..., b:b + 2],
                          point[..., P["e_point"]], k.side[kernel.SIDE.index("e")].copy())
        # the kernel computed Q, Y, e, the wrench and the roll lever too: preset the cached
        # properties
        f.__dict__.update(Q=wheel[W["Q"]], Y=wheel[W["Y"]], e=wheel[W["e"]], wrench=wrench,
                          roll_lever=(wheel[W["lever"]], wheel[W["clearance"]]))
        return f
