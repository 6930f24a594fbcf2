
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
