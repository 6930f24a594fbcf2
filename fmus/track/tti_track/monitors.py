"""Monitor points: the track's responses at fixed points as linear functionals of its state.

Every quantity at a point is a row of one sparse probe matrix P over the free DOFs (plus a
constant from the fixed DOFs' prescribed displacements): the rail's Hermite interpolation, the
structure under the fastener ("layer" probe of the section's substructure), the nearest
fastener's spring and damper, the continuum stresses ("stress" probe: sxx, szz, sxz, syy) and the
girder ("bridge" probe). One product P @ [u v a]^T per read gives them all; von Mises follows
from the four stresses. With gravity the displacement rows are measured from the as-built state;
forces and stresses are total.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .kernels import CsrState
from .schema import problem, raise_if
from .substructures.base import OutsideError

# Monitor quantities, in output order. slab.* is the structure under the fastener (slab, sleeper,
# concrete bed or the top of a continuum), stress.* a continuum point at monitor depth (Pa,
# tension positive), bridge.* the girder. Then the layer quantities <layer>.z|v|a|F of the
# monitor layers (substructures/base.py LAYERS; girder.z|a = bridge.z|a, rail.F = fastener.F).
# Quantities a section does not have read 0.
MONITOR_QUANTITIES = ("rail.z", "rail.v", "rail.a", "slab.z", "slab.a", "fastener.F",
                      "stress.xx", "stress.zz", "stress.xz", "stress.mises", "bridge.z", "bridge.a",
                      "rail.F", "slab.v", "slab.F", "base.z", "base.v", "base.a", "base.F",
                      "subgrade.z", "subgrade.v", "subgrade.a", "subgrade.F",
                      "girder.z", "girder.v", "girder.a", "girder.F")
# <layer>.F: per support [N] (the fastener; the girder's nearest bearing) or per metre of track
LAYER_FORCE_UNITS = {"rail": "N", "slab": "N/m", "base": "N/m", "subgrade": "N/m", "girder": "N"}
# rows of the probe matrix: each a linear functional of the field (the first nine as before the
# layer monitors: their values bit for bit the same)
ROWS = ("rail", "layer", "fastener_k", "fastener_c", "sxx", "szz", "sxz", "syy", "bridge",
        "base", "subgrade", "slab_k", "slab_c", "base_k", "base_c", "subgrade_k", "subgrade_c",
        "girder_k", "girder_c")
FORCE_LAYERS = ("slab", "base", "subgrade", "girder")


class MonitorPlan:
    """The probe matrix of fixed monitor points; `values(X)` reads every quantity."""

    def __init__(self, model, x, depth):
        """The probe matrix of points x [m] at depth [m] of `model` (a TrackModel)."""
        # the plan reads the model's numbering, rail mesh and supports (a friend of model.py)
        problems = []
        for j in np.flatnonzero(~(np.isfinite(x) & (x >= 0) & (x <= model.length))):
            problems.append(problem(f"monitor[{j + 1}].x", f"must lie on the modelled track "
                                    f"[0, {model.length:g}] m", float(x[j])))
        for j in np.flatnonzero(~(np.isfinite(depth) & (depth >= 0))):
            problems.append(problem(f"monitor[{j + 1}].depth", "must be a number >= 0 [m]",
                                    float(depth[j])))
        bad = ~(np.isfinite(x) & (x >= 0) & (x <= model.length)) | ~(np.isfinite(depth) & (depth >= 0))
        m = x.size
        row = {name: i for i, name in enumerate(ROWS)}
        entries = []  # (row, raw dofs, weights)
        ground = []   # (row, constant)
        tensionless = []  # (point, layer, ForceProbe) of compression-only springs

        def put(name, j, dofs, w):
            entries.append((row[name] * m + j, np.asarray(dofs), np.asarray(w, dtype=float)))

        bounds = np.array([s.x0 for s in model.sections[1:]])
        for j, (xj, dj) in enumerate(zip(x, depth)):
            if bad[j]:  # reported above; the other points are still probed (all problems at once)
                continue
            sup = model.supports[int(np.searchsorted(bounds, xj, side="right"))]
            e, xi = model._locate([xj])
            put("rail", j, model._rail_el_raw(e)[0], np.vander(xi, 4, increasing=True)[0] @ model._shape_c[e[0]])
            f = int(np.argmin(np.abs(model.x_fasteners - xj)))
            fr = model._rail_raw[model._fastener_nodes[f], 0]
            fb = int(model._below[f])
            both = [fr, fb] if fb >= 0 else [fr]
            put("fastener_k", j, both, [model._kf[f], -model._kf[f]][:len(both)])
            if fb < 0:  # on the ground, which may have settled
                ground.append((row["fastener_k"] * m + j, -model._kf[f] * model._ground_u([fr])[0]))
            put("fastener_c", j, both, [model._cf[f], -model._cf[f]][:len(both)])
            for probe, names in (("layer", ("layer",)), ("bridge", ("bridge",)),
                                 ("stress", ("sxx", "szz", "sxz", "syy")), ("base", ("base",)),
                                 ("subgrade", ("subgrade",))):
                try:
                    p = sup.probes[probe](xj, dj) if probe in sup.probes else None
                except OutsideError as err:  # e.g. a depth below the bottom of a continuum
                    problems.append(problem(f"monitor[{j + 1}].depth", str(err), float(dj)))
                    continue
                if p is not None:
                    w = np.atleast_2d(p.weights)
                    for k, name in enumerate(names):
                        put(name, j, p.dofs, w[k])
            for name in FORCE_LAYERS:
                f = sup.probes[name + ".F"](xj, dj) if name + ".F" in sup.probes else None
                if f is None:
                    continue
                if f.tensionless >= 0:  # from the active set at each read (0 while open)
                    tensionless.append((j, name, f))
                    continue
                put(name + "_k", j, f.dofs, f.k_weights)
                put(name + "_c", j, f.dofs, f.c_weights)
                if f.ground_k and model.layout.settlement is not None \
                        and model.layout.settlement.at == "base":  # the ground below has settled
                    ground.append((row[name + "_k"] * m + j, -f.ground_k * float(model.layout.settlement(xj))))
        raise_if(problems, "monitor points")
        r = np.concatenate([np.full(d.size, i) for i, d, _ in entries])
        ext = model._ext[np.concatenate([d for _, d, _ in entries])]
        w = np.concatenate([v for _, _, v in entries])
        free = ext < model.n_dof
        q = len(ROWS) * m
        P = sp.csr_matrix((w[free], (r[free], ext[free])), shape=(q, model.n_dof))
        const = np.bincount(r[~free], w[~free] * model._u_fixed[ext[~free] - model.n_dof],
                            minlength=q).astype(float)
        for i, c in ground:
            const[i] += c
        ref = model._reference()
        if ref is not None:  # displacements from the as-built state; forces and stresses total
            shift = P @ ref
            for name in ("rail", "layer", "bridge", "base", "subgrade"):
                rows = slice(row[name] * m, (row[name] + 1) * m)
                const[rows] -= shift[rows]
        self.P, self.const, self.m = P, const, m
        P.sort_indices()
        # the product in one compiled call where the model uses the kernels (kernels.py)
        self._product = CsrState(P) if model._lib is not None and P.nnz < 2**31 else None
        # no stress probe (no continuum at these points): the stresses and von Mises are 0
        stress = slice(row["sxx"] * m, (row["syy"] + 1) * m)
        self._stress = bool(P[stress].nnz or const[stress].any())
        self._tensionless = self._springs(model, tensionless)

    @staticmethod
    def _springs(model, found):
        """(point, layer, spring index in the active set, scale) of tensionless layer forces."""
        act = model._active
        out = []
        for j, name, f in found:
            a = model._ext[f.tensionless]
            i = np.flatnonzero(act.a == a)
            if i.size != 1:  # the substructure named a DOF that is no single tensionless spring
                raise AssertionError(f"monitor[{j + 1}].{name}.F: no tensionless spring at DOF {a}")
            out.append((j, name, int(i[0]), f.scale))
        return out

    def values(self, X: np.ndarray, open_: np.ndarray | None = None, act=None) -> dict[str, np.ndarray]:
        """Every MONITOR_QUANTITIES entry at the points, from the state X = [u; v; a] (3, n);
        open_ (the open tensionless supports) and act (the model's ActiveSet) for the forces of
        tensionless layers."""
        m = self.m
        # probe rows applied to u, v, a: one kernel call, else three sparse mat-vecs (P @ X.T
        # copies X into C order first, 2x slower; the sums are the same, bit for bit)
        if self._product is not None:
            val = self._product(X).reshape(len(ROWS), m, 3)
        else:
            val = np.stack([self.P @ X[0], self.P @ X[1], self.P @ X[2]], -1).reshape(len(ROWS), m, 3)
        val[..., 0] += self.const.reshape(len(ROWS), m)
        r = {name: val[i] for i, name in enumerate(ROWS)}
        sxx, szz, sxz, syy = (r[k][:, 0] for k in ("sxx", "szz", "sxz", "syy"))
        force = {name: r[name + "_k"][:, 0] + r[name + "_c"][:, 1] for name in FORCE_LAYERS}
        if self._tensionless:  # k (d - gap) + c (v_a - v_b) while closed, 0 while open
            d, rate = act.compression(X[0]) - act.gap, act.compression(X[1])
            for j, name, i, scale in self._tensionless:
                force[name][j] = 0.0 if open_[i] else scale * (act.k[i] * d[i] + act.c[i] * rate[i])
        fastener = r["fastener_k"][:, 0] + r["fastener_c"][:, 1]
        out = {
            "rail.z": r["rail"][:, 0], "rail.v": r["rail"][:, 1], "rail.a": r["rail"][:, 2],
            "slab.z": r["layer"][:, 0], "slab.a": r["layer"][:, 2],
            "fastener.F": fastener,
            "stress.xx": sxx, "stress.zz": szz, "stress.xz": sxz,
            "stress.mises": np.sqrt(0.5 * ((sxx - szz) ** 2 + (szz - syy) ** 2 + (syy - sxx) ** 2)
                                    + 3.0 * sxz ** 2) if self._stress else np.zeros(m),
            "bridge.z": r["bridge"][:, 0], "bridge.a": r["bridge"][:, 2],
            "rail.F": fastener.copy(), "slab.v": r["layer"][:, 1], "slab.F": force["slab"],
        }
        for name in ("base", "subgrade"):
            out.update({f"{name}.z": r[name][:, 0], f"{name}.v": r[name][:, 1],
                        f"{name}.a": r[name][:, 2], f"{name}.F": force[name]})
        out.update({"girder.z": r["bridge"][:, 0].copy(), "girder.v": r["bridge"][:, 1],
                    "girder.a": r["bridge"][:, 2].copy(), "girder.F": force["girder"]})
        return out
