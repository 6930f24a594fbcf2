"""The 3D force law (`contact3d.WheelRailContact.evaluate`) in C, with the derivatives of the
rail loads: one ctypes call per evaluation instead of ~200 numpy calls on 16-point arrays.

`contact3d_eval` does, per wheelset and side, everything the numpy law does (table lookup with
the GAP_FADE rule, penetration, Hertz, creepages as `wheelrail/creep.py`, Kalker coefficients
per row, Shen–Hedrick–Elkins, track-axis forces, Q, Y, e, the wheelset wrench) in the same
formulas, and optionally the derivatives D of the rail loads (F, Fy per wheel) with respect
to the rail response (z, y, v, vy per side): forward mode with five tangents per wheel
(w̄, φ_t, the shift, the rail's vertical and lateral velocity at the wheel), carried through
the same operations as the values (the `dual` type below), then mapped to the rail inputs
(z_L, z_R through w̄ = (w_L + w_R)/2 and φ_t = (w_R − w_L)/2d; y through shift = y_ws − y − lat;
v, vy one to one). `contact3d_newton` is one evaluation of the contact solver's Newton
(`coupling3d.ContactSolver`): the rail response free + C x of a linear rail model, the law
there, the residual x − g, the Jacobian I − D C and the update (Gaussian elimination with
partial pivoting, 4n unknowns); `contact3d_solve` iterates it with the solver's rules (the
numpy path's loop in `ContactSolver._iterate`), so that a whole solve is one call. The numpy law stays the
reference and the fallback (tests compare both).

Measured (4 wheelsets, 16 points): one evaluation ~3 µs of C (the tangent loops must be
unrolled: at the loader's -O2 gcc keeps them and spills the dual numbers, 11 µs), ~5 µs with
the ctypes call, against ~190 µs for the numpy law.

Layouts (all float64, C order):
    rows (n_rows, 2 sides, 2 points, len(ROW)): the table's per-row point quantities;
    rigid (n_rows, 2): rigid pose (z relative to the centre, roll) per row;
    params: PARAMS;  ws (len(WHEELSET), n): the Wheelsets fields;
    side (len(SIDE), n, 2): rail roll, vroll, load position e and the irregularity;
    resp (2, 2, 2, n): [position | velocity block][rail][z|v, y|vy][wheelset], the order of
    the contact solver's flat vectors (`coupling3d._flat`);
    out: per point (n, 2, 2, len(POINT_OUT)), then per wheel (len(WHEEL_OUT), n, 2), the
    wrench (n, 5) and the rail loads g (2 rails, 2: F|Fy, n);  D (4n, 8n) or NULL;
    status: 0, or 1 + 2 i + s for the first wheel (wheelset i, side s) outside the table.

The loader is the project's `tti_ckernels` (compile on first use into the kernel cache, None
without a compiler, `TTI_KERNELS=numpy` forces numpy), imported from the installed data
package `cosim_fmu_sources.common`: that is the same file the FMUs carry, found the same way
from a checkout (editable install) and a wheel, without putting the FMU source directories on
sys.path (where the FMUs' own copies of `tti_*` modules are imported by bare name). It is
infrastructure (a compiler call and ctypes), not physics, so the master may use it.
"""
from __future__ import annotations

import ctypes

import numpy as np

from cosim_fmu_sources.common import tti_ckernels

ROW = ("gap", "eta", "r", "delta", "e", "G", "c11", "c22", "c23", "c33")  # per table row, point
PARAMS = ("lo", "step", "n_rows", "half_distance", "V", "r0", "mu", "gap_fade")
WHEELSET = ("y", "z", "roll", "yaw", "vy", "vz", "vroll", "vyaw", "vpitch")
SIDE = ("roll", "vroll", "e", "eta", "lat", "eta_rate", "lat_rate")
POINT_OUT = ("pen", "N", "Fx", "Fy", "Mz", "force_x", "force_y", "force_z", "moment_x",
             "moment_y", "moment_z", "b", "h", "e_point")
WHEEL_OUT = ("shift", "Q", "Y", "e", "lever", "clearance")
POINT = {name: j for j, name in enumerate(POINT_OUT)}
WHEEL = {name: j for j, name in enumerate(WHEEL_OUT)}


def _enum(prefix: str, names) -> str:
    return "enum { " + ", ".join(f"{prefix}{k.upper()}" for k in names) + f", {prefix}COUNT }};\n"


BODY = r"""
#include <math.h>
#include <string.h>

/* A value with its derivatives along the five tangents of one wheel. The tangent loops are
   unrolled (the loader builds at -O2, which keeps them and spills the structs: 4x slower) */
#define NT 5
#define EACH_T _Pragma("GCC unroll 8") for (int k = 0; k < NT; k++)
enum { T_WMID, T_PHIT, T_SHIFT, T_VZ, T_VY };
typedef struct { double v, d[NT]; } dual;

static dual cst(double v) { dual r; r.v = v; EACH_T r.d[k] = 0.0; return r; }
static dual var(double v, int t) { dual r = cst(v); r.d[t] = 1.0; return r; }
static dual add(dual a, dual b) { a.v += b.v; EACH_T a.d[k] += b.d[k]; return a; }
static dual sub(dual a, dual b) { a.v -= b.v; EACH_T a.d[k] -= b.d[k]; return a; }
static dual scale(dual a, double c) { a.v *= c; EACH_T a.d[k] *= c; return a; }
static dual mul(dual a, dual b)
{
    dual r; r.v = a.v * b.v;
    EACH_T r.d[k] = a.d[k] * b.v + a.v * b.d[k];
    return r;
}
static dual quot(dual a, dual b)
{
    dual r; r.v = a.v / b.v;
    EACH_T r.d[k] = (a.d[k] - r.v * b.d[k]) / b.v;
    return r;
}
static dual dcos(dual a) { dual r = scale(a, -sin(a.v)); r.v = cos(a.v); return r; }
static dual dsin(dual a) { dual r = scale(a, cos(a.v)); r.v = sin(a.v); return r; }

/* a point's row quantities at the shift (value, d/dshift): linear between the cell's rows;
   a point present in one row only takes that row's values, its gap rising by gap_fade across
   the cell toward the row without it (contact3d._lookup) */
static void lookup(const double *lo, const double *hi, double w, double step, double fade,
                   dual *q)
{
    int has_lo = isfinite(lo[R_GAP]), has_hi = isfinite(hi[R_GAP]);
    if (has_lo != has_hi) {
        const double *p = has_lo ? lo : hi;
        for (int k = 0; k < R_COUNT; k++) q[k] = cst(p[k]);
        q[R_GAP].v += (has_lo ? w : 1 - w) * fade;
        q[R_GAP].d[T_SHIFT] = (has_lo ? fade : -fade) / step;
    } else {
        for (int k = 0; k < R_COUNT; k++) {
            q[k] = cst(lo[k] + w * (hi[k] - lo[k]));
            q[k].d[T_SHIFT] = (hi[k] - lo[k]) / step;
        }
    }
}

void contact3d_eval(int n, const double *rows, const double *rigid, const double *par,
                    const double *ws, const double *side, const double *resp, double *out,
                    double *D, int *status)
{
    const int m = 2 * n, nr = (int)par[P_N_ROWS];
    const double lo = par[P_LO], step = par[P_STEP], V = par[P_V], mu = par[P_MU];
    const double fade = par[P_GAP_FADE], spin0 = V / par[P_R0], d2 = 2 * par[P_HALF_DISTANCE];
    double *pt = out, *wheel = out + (size_t)4 * n * O_COUNT;
    double *wrench = wheel + (size_t)W_COUNT * m, *g = wrench + 5 * (size_t)n;
#define WS(q, i) ws[(q) * n + (i)]
#define SD(q, i, s) side[((q) * n + (i)) * 2 + (s)]
#define POS(s, c, i) resp[(s) * m + (c) * n + (i)]
#define VEL(s, c, i) resp[2 * m + (s) * m + (c) * n + (i)]
#define WH(q, i, s) wheel[((q) * n + (i)) * 2 + (s)]
    /* the shifts first: a wheel off the table stops the evaluation (the first one named) */
    *status = 0;
    for (int i = 0; i < n; i++)
        for (int s = 0; s < 2; s++) {
            double shift = WS(WS_Y, i) - (POS(s, 1, i) + SD(S_LAT, i, s));
            double x = (shift - lo) / step;
            WH(W_SHIFT, i, s) = shift;
            if (!(x >= 0 && x <= nr - 1) && *status == 0) *status = 1 + 2 * i + s;
        }
    if (*status) return;
    if (D) memset(D, 0, sizeof(double) * (size_t)(4 * n) * (size_t)(8 * n));
    for (int i = 0; i < n; i++) {
        const double roll = WS(WS_ROLL, i), yaw = WS(WS_YAW, i), cr = cos(roll), sr = sin(roll);
        const double wL = POS(0, 0, i) + SD(S_ETA, i, 0), wR = POS(1, 0, i) + SD(S_ETA, i, 1);
        const dual phit = var((wR - wL) / d2, T_PHIT), wmid = var(0.5 * (wL + wR), T_WMID);
        /* the wheelset's angular velocity (creep.py): (φ̇ + Ωψ, −Ω, ψ̇ − Ωφ) */
        const double spin = spin0 - WS(WS_VPITCH, i);
        const double ox = WS(WS_VROLL, i) + spin * yaw, oy = -spin, oz = WS(WS_VYAW, i) - spin * roll;
        double wr[5] = {0, 0, 0, 0, 0};
        for (int s = 0; s < 2; s++) {
            const double sig = s ? 1.0 : -1.0, shift = WH(W_SHIFT, i, s);
            const double x = (shift - lo) / step;
            int c = (int)x;
            if (c > nr - 2) c = nr - 2;
            const double w = x - c;
            const double *rg = rigid + 2 * c;
            dual rz = cst(rg[0] + w * (rg[2] - rg[0])), rroll = cst(rg[1] + w * (rg[3] - rg[1]));
            rz.d[T_SHIFT] = (rg[2] - rg[0]) / step;
            rroll.d[T_SHIFT] = (rg[3] - rg[1]) / step;
            const dual dz = sub(sub(cst(WS(WS_Z, i)), wmid), rz);
            const dual droll = sub(sub(cst(roll), phit), rroll);
            const double roll_r = SD(S_ROLL, i, s), vroll_r = SD(S_VROLL, i, s);
            dual rvy = var(VEL(s, 1, i) + SD(S_LAT_RATE, i, s), T_VY);
            dual rvz0 = var(VEL(s, 0, i) + SD(S_ETA_RATE, i, s), T_VZ);
            dual Q = cst(0.0), Y = cst(0.0);
            double Nw[2], ep[2], Fv[2], lever = 0.0, clearance = INFINITY;
            for (int p = 0; p < 2; p++) {
                dual q[R_COUNT];
                const double *row = rows + ((size_t)(c * 2 + s) * 2 + p) * R_COUNT;
                lookup(row, row + 4 * R_COUNT, w, step, fade, q);
                double *o = pt + ((size_t)(i * 2 + s) * 2 + p) * O_COUNT;
                /* penetration (normal_penetration's first order, the rail's own roll) */
                const dual de = sub(q[R_E], cst(SD(S_E, i, s)));
                const dual cd0 = dcos(q[R_DELTA]), sd0 = dsin(q[R_DELTA]);
                dual pen = add(scale(mul(mul(q[R_R], sd0), droll), -sig),
                               mul(cd0, sub(sub(add(dz, mul(q[R_ETA], droll)), q[R_GAP]),
                                            scale(de, roll_r))));
                if (!isfinite(pen.v)) pen = cst(-1.0);
                const int loaded = pen.v > 0;
                /* Hertz: N = (δ/G)^{3/2}; N^{2/3} = δ/G carries the derivative (finite at 0) */
                dual qn = loaded ? quot(pen, q[R_G]) : cst(0.0), N = cst(0.0), N23 = cst(0.0);
                if (loaded) {
                    N = scale(qn, 1.5 * sqrt(qn.v));
                    N.v = pow(qn.v, 1.5);
                    N23 = qn;
                    N23.v = cbrt(N.v) * cbrt(N.v);
                }
                /* the contact frame turned by the cross-level; the point from the centre */
                const dual dabs = sub(q[R_DELTA], scale(phit, sig));
                const dual cd = dcos(dabs), sd = dsin(dabs);
                const dual b = sub(scale(q[R_ETA], cr), scale(q[R_R], sr));
                const dual h = add(scale(q[R_ETA], sr), scale(q[R_R], cr));
                /* creepages (creep.py): v = v_centre + ω × ρ, ρ = (−ψ b, b, h) */
                const dual rvz = add(rvz0, scale(de, vroll_r));
                const dual vx = sub(add(cst(V), scale(h, oy)), scale(b, oz));
                const dual vyr = sub(sub(add(cst(WS(WS_VY, i)), scale(b, -yaw * oz)), scale(h, ox)), rvy);
                const dual vzr = sub(add(add(cst(WS(WS_VZ, i)), scale(b, ox)), scale(b, oy * yaw)), rvz);
                const dual xi_x = scale(vx, 1 / V);
                const dual xi_y = scale(sub(mul(vyr, cd), scale(mul(vzr, sd), sig)), 1 / V);
                const dual phi = scale(add(scale(sd, oy * sig), scale(cd, oz)), 1 / V);
                /* Kalker per row (f11, f22 ∝ N^{2/3}, f23 ∝ N, f33 ∝ N^{4/3}), then SHE */
                const dual f11 = mul(q[R_C11], N23), f22 = mul(q[R_C22], N23);
                const dual f23 = mul(q[R_C23], N), f33 = mul(q[R_C33], mul(N23, N23));
                dual Fx = scale(mul(f11, xi_x), -1.0);
                dual Fy = sub(scale(mul(f22, xi_y), -1.0), mul(f23, phi));
                double Mz = f23.v * xi_y.v - f33.v * phi.v;
                const double limit = mu * N.v;
                dual eps = cst(0.0);
                if (limit > 0) {
                    dual F = cst(hypot(Fx.v, Fy.v));
                    if (F.v > 0)
                        EACH_T F.d[k] = (Fx.v * Fx.d[k] + Fy.v * Fy.d[k]) / F.v;
                    const dual u = quot(F, scale(N, mu));
                    if (u.v < 3) {
                        eps = scale(u, -1.0 / 3 + 2 * u.v / 27);
                        eps.v = 1 - u.v / 3 + u.v * u.v / 27;
                    } else {
                        eps = scale(u, -1 / (u.v * u.v));
                        eps.v = 1 / u.v;
                    }
                }
                Fx = mul(eps, Fx);
                Fy = mul(eps, Fy);
                Mz *= eps.v;
                /* forces on the wheel in track axes: Fx x̂ + Fy t − N n */
                const dual Fyt = sub(mul(Fy, cd), scale(mul(N, sd), sig));
                const dual Fz = sub(scale(mul(Fy, sd), -sig), mul(N, cd));
                Q = sub(Q, Fz);
                Y = sub(Y, Fyt);
                const double My = Mz * sig * sd.v, Mzt = Mz * cd.v;
                o[O_PEN] = pen.v; o[O_N] = N.v; o[O_FX] = Fx.v; o[O_FY] = Fy.v; o[O_MZ] = Mz;
                o[O_FORCE_X] = Fx.v; o[O_FORCE_Y] = Fyt.v; o[O_FORCE_Z] = Fz.v;
                o[O_MOMENT_X] = 0.0; o[O_MOMENT_Y] = My; o[O_MOMENT_Z] = Mzt;
                o[O_B] = b.v; o[O_H] = h.v;
                o[O_E_POINT] = isfinite(q[R_GAP].v) ? q[R_E].v : NAN;
                Nw[p] = N.v; ep[p] = o[O_E_POINT]; Fv[p] = Fz.v < 0 ? -Fz.v : 0.0;
                /* the rail roll's reach (ContactForces.roll_lever) */
                const double arm = fabs(de.v);
                if (N.v > 0) { if (arm > lever) lever = arm; }
                else if (isfinite(q[R_GAP].v) && arm > 0 && -pen.v / arm < clearance)
                    clearance = -pen.v / arm;
                wr[0] += Fyt.v;
                wr[1] += Fz.v;
                wr[2] += b.v * Fz.v - h.v * Fyt.v;
                wr[3] += h.v * Fx.v + My;
                wr[4] += -b.v * Fx.v + Mzt;
            }
            /* the load position: vertical-force weighted (the loaded point's, or the tread's) */
            const double total = Fv[0] + Fv[1];
            const double e0 = isfinite(ep[0]) ? ep[0] : 0.0, e1 = isfinite(ep[1]) ? ep[1] : 0.0;
            double lead = Nw[1] > Nw[0] ? ep[1] : ep[0];
            if (!isfinite(lead)) lead = e0;
            WH(W_Q, i, s) = Q.v;
            WH(W_Y, i, s) = Y.v;
            WH(W_E, i, s) = total > 0 ? (Fv[0] * e0 + Fv[1] * e1) / total : lead;
            WH(W_LEVER, i, s) = lever;
            WH(W_CLEARANCE, i, s) = clearance;
            g[s * m + i] = Q.v;
            g[s * m + n + i] = Y.v;
            if (D) {
                const dual *load[2] = {&Q, &Y};
                for (int c_out = 0; c_out < 2; c_out++) {
                    const double *t = load[c_out]->d;
                    double *row = D + (size_t)(s * m + c_out * n + i) * (8 * n);
                    row[0 * m + i] = 0.5 * t[T_WMID] - t[T_PHIT] / d2;  /* z_L */
                    row[1 * m + i] = 0.5 * t[T_WMID] + t[T_PHIT] / d2;  /* z_R */
                    row[s * m + n + i] = -t[T_SHIFT];                    /* y_s */
                    row[4 * n + s * m + i] = t[T_VZ];                    /* v_s */
                    row[4 * n + s * m + n + i] = t[T_VY];                /* vy_s */
                }
            }
        }
        for (int k = 0; k < 5; k++) wrench[5 * i + k] = wr[k];
    }
}

/* One Newton evaluation of the contact solve at the flat loads x (4n): the rail response
   free + C x (C (8n, 4n)), the law there (out, D), the residual R = x - g, the Jacobian
   J = I - D C and the update dx = J^-1 R (Gaussian elimination, partial pivoting, in the
   scratch J); norm = (max |R|, max |dx|). status as contact3d_eval's, -1 for a singular J. */
void contact3d_newton(int n, const double *rows, const double *rigid, const double *par,
                      const double *ws, const double *side, const double *free, const double *C,
                      const double *x, double *resp, double *out, double *D, double *J,
                      double *R, double *dx, double *norm, int *status)
{
    const int m = 4 * n, mr = 8 * n;
    for (int r = 0; r < mr; r++) {
        double acc = free[r];
        for (int c = 0; c < m; c++) acc += C[r * m + c] * x[c];
        resp[r] = acc;
    }
    contact3d_eval(n, rows, rigid, par, ws, side, resp, out, D, status);
    if (*status) return;
    const double *g = out + (size_t)4 * n * O_COUNT + (size_t)W_COUNT * 2 * n + 5 * (size_t)n;
    double rmax = 0.0;
    for (int r = 0; r < m; r++) {
        R[r] = x[r] - g[r];
        dx[r] = R[r];
        if (fabs(R[r]) > rmax) rmax = fabs(R[r]);
        double *Jr = J + (size_t)r * m;
        for (int c = 0; c < m; c++) Jr[c] = (r == c) ? 1.0 : 0.0;
        for (int k = 0; k < mr; k++) {  /* D is block-diagonal per wheelset: 8 of 8n nonzero */
            const double d = D[(size_t)r * mr + k];
            if (d == 0.0) continue;
            const double *Ck = C + (size_t)k * m;
            for (int c = 0; c < m; c++) Jr[c] -= d * Ck[c];
        }
    }
    for (int c = 0; c < m; c++) {  /* forward elimination with row pivoting */
        int p = c;
        for (int r = c + 1; r < m; r++) if (fabs(J[r * m + c]) > fabs(J[p * m + c])) p = r;
        if (J[p * m + c] == 0.0) { *status = -1; return; }
        if (p != c) {
            for (int k = 0; k < m; k++) { double t = J[c * m + k]; J[c * m + k] = J[p * m + k]; J[p * m + k] = t; }
            double t = dx[c]; dx[c] = dx[p]; dx[p] = t;
        }
        for (int r = c + 1; r < m; r++) {
            const double f = J[r * m + c] / J[c * m + c];
            if (f == 0.0) continue;
            for (int k = c; k < m; k++) J[r * m + k] -= f * J[c * m + k];
            dx[r] -= f * dx[c];
        }
    }
    double dmax = 0.0;
    for (int r = m - 1; r >= 0; r--) {
        double acc = dx[r];
        for (int k = r + 1; k < m; k++) acc -= J[r * m + k] * dx[k];
        dx[r] = acc / J[r * m + r];
        if (fabs(dx[r]) > dmax) dmax = fabs(dx[r]);
    }
    norm[0] = rmax;
    norm[1] = dmax;
}

/* The contact solve with the rules of coupling3d.ContactSolver's iteration: Newton from x
   (in/out) until the next update is at most tol, each step backtracked on max |R| (halved
   until the residual falls, or below 1/16, or at once if already within tol; a trial off the
   table is halved too, below 1/64 it stops the solve). The buffers end at the answer's
   evaluation. info = (0, or the stopping status: a wheel off the table 1 + 2 i + s, -1 a
   singular Jacobian, -2 not converged in max_iterations; iterations; last max |dx|); the
   predicted response free + C g at the answer's loads g in work[8n:16n]. */
void contact3d_solve(int n, const double *rows, const double *rigid, const double *par,
                     const double *ws, const double *side, const double *free, const double *C,
                     double *x, double *resp, double *out, double *D, double *J, double *R,
                     double *dx, double *norm, int *status, double *work, const double *opts,
                     double *info)
{
    const int m = 4 * n, max_iterations = (int)opts[1];
    const double tol = opts[0];
    double *x_try = work, *update = work + m, dmax = 0.0;
    int k;
#define NEWTON(xv) contact3d_newton(n, rows, rigid, par, ws, side, free, C, xv, resp, out, D, \
                                    J, R, dx, norm, status)
    info[0] = info[1] = info[2] = 0.0;
    NEWTON(x);
    if (*status) { info[0] = *status; return; }
    double r = norm[0];
    for (k = 1; k <= max_iterations; k++) {
        dmax = norm[1];  /* the update at x, from its evaluation */
        if (dmax <= tol) break;
        memcpy(update, dx, sizeof(double) * (size_t)m);
        const double r0 = r;
        double step = 1.0;
        for (;;) {
            for (int i = 0; i < m; i++) x_try[i] = x[i] - step * update[i];
            NEWTON(x_try);
            if (*status == -1) { info[0] = -1; info[1] = k; return; }
            if (*status) {
                if (step < 1.0 / 64) { info[0] = *status; info[1] = k; return; }
            } else {
                r = norm[0];
                if (r < r0 || step < 1.0 / 16 || r0 <= tol) break;
            }
            step /= 2;
        }
        memcpy(x, x_try, sizeof(double) * (size_t)m);
        if (step * dmax <= tol) break;
    }
#undef NEWTON
    if (k > max_iterations) { info[0] = -2; k = max_iterations; }
    info[1] = k;
    info[2] = dmax;
    /* the rail response the model predicts at the answer's loads g (the exchange's check) */
    const double *g = out + (size_t)4 * n * O_COUNT + (size_t)W_COUNT * 2 * n + 5 * (size_t)n;
    double *expected = work + 2 * m;
    for (int r = 0; r < 2 * m; r++) {
        double acc = free[r];
        for (int c = 0; c < m; c++) acc += C[r * m + c] * g[c];
        expected[r] = acc;
    }
}
"""

SOURCE = ("/* generated layout (contact3d_kernel.py) */\n" + _enum("R_", ROW) + _enum("P_", PARAMS)
          + _enum("WS_", WHEELSET) + _enum("S_", SIDE) + _enum("O_", POINT_OUT)
          + _enum("W_", WHEEL_OUT) + BODY)
_P = ctypes.c_void_p
SIGNATURES = {"contact3d_eval": [ctypes.c_int] + [_P] * 9,
              "contact3d_solve": [ctypes.c_int] + [_P] * 19}


def library():
    """The compiled library, or None (numpy path): compiled once per process."""
    return tti_ckernels.load("tti_contact3d", SOURCE, SIGNATURES)


class CompiledLaw:
    """The kernels bound to one table, with reused buffers whose addresses are taken once (an
    address through numpy's ctypes costs ~1 µs, as much as the call). The buffers are
    scratch: valid until the next call.

    Args:
        lib: the library (`library()`).
        rows, rigid, params: the table's arrays in the module's layouts.
    """

    def __init__(self, lib, rows: np.ndarray, rigid: np.ndarray, params: np.ndarray):
        # (contact3d_newton is called inside contact3d_solve only: not bound here)
        self._eval, self._solve = lib.contact3d_eval, lib.contact3d_solve
        self.rows, self.rigid, self.params = (np.ascontiguousarray(a, dtype=float)
                                              for a in (rows, rigid, params))
        self._table = tuple(tti_ckernels.ptr(a) for a in (self.rows, self.rigid, self.params))
        self.n = None
        self.owner = None  # the FlatContact whose inputs the buffers hold

    def __reduce__(self):
        """Pickled as its arrays (a ctypes library does not pickle): rebuilt with the
        receiving process's library, or None there (its numpy path)."""
        return _rebuild, (self.rows, self.rigid, self.params)

    def bind(self, n: int) -> None:
        """Buffers for n wheelsets (kept while n stays): inputs ws, side, resp (the law) and
        free, C, x (the solve); outputs out (g its tail), D, status; the solve's scratch."""
        if n == self.n:
            return
        self.n, self.owner = n, None
        self.ws = np.zeros((len(WHEELSET), n))
        self.side = np.zeros((len(SIDE), n, 2))
        self.resp, self.free, self.C = np.zeros(8 * n), np.zeros(8 * n), np.zeros((8 * n, 4 * n))
        self.x, self.R, self.dx, self.J = np.zeros(4 * n), np.zeros(4 * n), np.zeros(4 * n), np.zeros((4 * n, 4 * n))
        npt, nwh = 4 * n * len(POINT_OUT), 2 * n * len(WHEEL_OUT)
        self.out = np.zeros(npt + nwh + 5 * n + 4 * n)
        self.D = np.zeros((4 * n, 8 * n))
        self.norm, self.opts, self.info = np.zeros(2), np.zeros(2), np.zeros(3)
        self.work = np.zeros(16 * n)
        self.expected = self.work[8 * n:]  # the solve's predicted response at its loads
        self.status = np.zeros(1, dtype=np.intc)
        self.g = self.out[npt + nwh + 5 * n:]  # the rail loads (flat: rail, F|Fy, wheelset)
        p = tti_ckernels.ptr
        law = (p(self.ws), p(self.side))
        self._eval_args = (n, *self._table, *law, p(self.resp), p(self.out))
        self._solve_args = (n, *self._table, *law, *map(p, (
            self.free, self.C, self.x, self.resp, self.out, self.D, self.J, self.R, self.dx,
            self.norm, self.status, self.work, self.opts, self.info)))
        self._D, self._status = p(self.D), p(self.status)

    def run(self, derivatives: bool) -> int:
        """The law at the bound inputs (ws, side, resp); 0, or 1 + 2 i + s for a wheel off
        the table."""
        self._eval(*self._eval_args, self._D if derivatives else None, self._status)
        return int(self.status[0])

    def solve(self, tol: float, max_iterations: int) -> tuple[int, int, float]:
        """The contact solve from x (inputs ws, side, free, C): (status, iterations, last max
        |dx|), status 0 converged, as run's for a wheel off the table, -1 singular, -2 not
        converged; x, the law's outputs, D and `expected` (free + C g) at the answer."""
        self.opts[0], self.opts[1] = tol, max_iterations
        self._solve(*self._solve_args)
        status, k, dmax = self.info
        return int(status), int(k), float(dmax)

    def shifts(self) -> np.ndarray:
        """(n, 2) the last call's shifts (written before the table check)."""
        n = self.n
        start = 4 * n * len(POINT_OUT)
        return self.out[start:start + 2 * n].reshape(n, 2)

    def results(self) -> tuple:
        """A copy of the last call's outputs: per point (n, 2, 2, len(POINT_OUT)) (indices
        POINT), per wheel (len(WHEEL_OUT), n, 2) (indices WHEEL), the wrench (n, 5)."""
        n, out = self.n, self.out.copy()
        npt, nwh = 4 * n * len(POINT_OUT), 2 * n * len(WHEEL_OUT)
        return (out[:npt].reshape(n, 2, 2, len(POINT_OUT)),
                out[npt:npt + nwh].reshape(len(WHEEL_OUT), n, 2),
                out[npt + nwh:npt + nwh + 5 * n].reshape(n, 5))


def _rebuild(rows, rigid, params) -> CompiledLaw | None:
    lib = library()
    return None if lib is None else CompiledLaw(lib, rows, rigid, params)
