

/* Points x (clipped onto [0, length]; NaN -> 0): element e (searchsorted right - 1, clipped),
   DOFs (m, 6) from el_dofs (n_el, 6) and W (m, 16) = [1 xi xi^2 xi^3] @ table[e] (4 x 16). */
void lat_weights(int m, const double *x, double length, int n_el, const double *xn,
                 const double *le, const double *table, const int64_t *el_dofs,
                 int64_t *e_out, int64_t *dofs, double *W)
{
    for (int i = 0; i < m; i++) {
        double xi = x[i];
        if (!(xi - xi == 0.0)) xi = 0.0;
        xi = xi < 0.0 ? 0.0 : (xi > length ? length : xi);
        int e = element_of(xi, n_el, xn);
        const double s = (xi - xn[e]) / le[e];
        const double p[4] = {1.0, s, s * s, s * s * s};
        const double *T = table + (size_t)e * 64;
        e_out[i] = e;
        for (int j = 0; j < 16; j++) {
            double w = 0.0;
            for (int k = 0; k < 4; k++)
                w += p[k] * T[16 * k + j];
            W[16 * i + j] = w;
        }
        for (int j = 0; j < 6; j++)
            dofs[6 * i + j] = el_dofs[6 * e + j];
    }
}

/* W (2, m, 6): the weights a and p of the points (0 for points off the track); dofs (m, 6).
   free (4, m) = y, roll, vy, vroll of u1 and v1 = Tv . X + gv u1 at the points (X (3, n)
   row-major); C (2, m, m, 2)[q, k, j, r] = W[q, k, :] Z_j[dofs[k, :], :] W[r, j, :] for the
   points j with Z[j] (n, 6 column-major) not NULL, else 0. */
void lat_predict(int m, int n, const double *W, const int64_t *dofs, const double *u1,
                 const double *X, const double *Tv, double gv, const double *const *Z,
                 double *free_out, double *C)
{
    const double *Wa = W, *Wp = W + 6 * (size_t)m;
    for (int k = 0; k < m; k++) {
        double y = 0, r = 0, vy = 0, vr = 0;
        for (int s = 0; s < 6; s++) {
            const int64_t d = dofs[6 * k + s];
            const double u = u1[d];
            const double v = Tv[0] * X[d] + Tv[1] * X[n + d] + Tv[2] * X[2 * (size_t)n + d] + gv * u;
            y += Wa[6 * k + s] * u; r += Wp[6 * k + s] * u;
            vy += Wa[6 * k + s] * v; vr += Wp[6 * k + s] * v;
        }
        free_out[k] = y; free_out[m + k] = r; free_out[2 * m + k] = vy; free_out[3 * m + k] = vr;
    }
    for (int j = 0; j < m; j++) {
        const double *Zj = Z[j];
        for (int k = 0; k < m; k++) {
            double c[4] = {0, 0, 0, 0};  /* (q, r) = (a, a), (a, p), (p, a), (p, p) */
            if (Zj)
                for (int s = 0; s < 6; s++) {
                    const int64_t d = dofs[6 * k + s];
                    double za = 0, zp = 0;  /* row d of Z_j times W[a|p, j, :] */
                    for (int t = 0; t < 6; t++) {
                        const double z = Zj[d + (size_t)t * n];
                        za += z * Wa[6 * j + t];
                        zp += z * Wp[6 * j + t];
                    }
                    c[0] += Wa[6 * k + s] * za; c[1] += Wa[6 * k + s] * zp;
                    c[2] += Wp[6 * k + s] * za; c[3] += Wp[6 * k + s] * zp;
                }
            const size_t a0 = ((size_t)k * m + j) * 2, p0 = (((size_t)m + k) * m + j) * 2;
            C[a0] = c[0]; C[a0 + 1] = c[1]; C[p0] = c[2]; C[p0 + 1] = c[3];
        }
    }
}

/* The validated lateral loads of m contact slots. Slot j is used when F_j or Fy_j != 0: then
   x_j must lie on [0, length] and F_j, Fy_j, F_j e_j be finite, else n_out[0] = -1 (the caller
   names the slot). Slot j is loaded when Fy_j != 0 or F_j e_j != 0 (e of a slot with F = 0 is
   ignored): idx[l] = j and w[l] (6) = a_j Fy_j + p_j F_j e_j with the weights a_j = W[16 j ..],
   p_j = W[16 j + 6 ..] (lat_weights' rows); n_out[0] = the number loaded. */
void lat_loads(int m, const double *x, const double *e, const double *F, const double *Fy,
               double length, const double *W, int64_t *idx, double *w, int64_t *n_out)
{
    int64_t l = 0;
    for (int j = 0; j < m; j++) {
        const double M = F[j] != 0.0 ? F[j] * e[j] : 0.0;
        if (F[j] != 0.0 || Fy[j] != 0.0) {
            if (!(M - M == 0.0 && Fy[j] - Fy[j] == 0.0 && F[j] - F[j] == 0.0
                  && x[j] >= 0.0 && x[j] <= length)) {
                n_out[0] = -1;
                return;
            }
        }
        if (Fy[j] != 0.0 || M != 0.0) {
            const double *a = W + 16 * (size_t)j, *p = a + 6;
            for (int t = 0; t < 6; t++)
                w[6 * l + t] = a[t] * Fy[j] + p[t] * M;
            idx[l++] = j;
        }
    }
    n_out[0] = l;
}

/* lat_predict, then a rail's 3D prediction at the m contact points (model3d.Rail3D.predict):
   e (m) the contact offsets (non-finite -> 0); zv (m), Cv (m, m) the vertical prediction;
   z0, v0 (m) the vertical rail now; its acceleration from va (vertical state a) with the
   Hermite functions N (m, 4) at the vertical DOFs vd (m, 4; -1 pinned: 0); a1, a4, a5 the
   Newmark coefficients of v1 = a1 (u1 - u) - a4 v - a5 a. Writes out_f + q*fs (m each: z_free,
   v_free, y_free, vy_free) and out_c + q*cs ((m, m) each: czz, czy, cyz, cyy). */
void rail3d_predict(int m, int n, const double *W, const int64_t *dofs, const double *u1,
                    const double *X, const double *Tv, double gv, const double *const *Z,
                    const double *e_in, const double *zv, const double *Cv, const double *z0,
                    const double *v0, const double *N, const int64_t *vd, const double *va,
                    double a1, double a4, double a5, double *out_f, int64_t fs, double *out_c,
                    int64_t cs)
{
    double *lf = malloc(sizeof(double) * ((size_t)4 * m + (size_t)4 * m * m + m));
    if (!lf) return;  /* (out of memory: the outputs stay as they were) */
    double *lc = lf + 4 * (size_t)m, *e = lc + 4 * (size_t)m * m;
    lat_predict(m, n, W, dofs, u1, X, Tv, gv, Z, lf, lc);
    for (int k = 0; k < m; k++)
        e[k] = (e_in[k] - e_in[k] == 0.0) ? e_in[k] : 0.0;
    for (int k = 0; k < m; k++) {
        double acc = 0.0;
        for (int s = 0; s < 4; s++) {
            const int64_t d = vd[4 * k + s];
            acc += N[4 * k + s] * (d >= 0 ? va[d] : 0.0);
        }
        const double vv = a1 * (zv[k] - z0[k]) - a4 * v0[k] - a5 * acc;
        out_f[k] = zv[k] + e[k] * lf[m + k];
        out_f[fs + k] = vv + e[k] * lf[3 * m + k];
        out_f[2 * fs + k] = lf[k];
        out_f[3 * fs + k] = lf[2 * m + k];
    }
    for (int k = 0; k < m; k++)
        for (int j = 0; j < m; j++) {
            const size_t a0 = ((size_t)k * m + j) * 2, p0 = (((size_t)m + k) * m + j) * 2;
            const size_t o = (size_t)k * m + j;
            out_c[o] = Cv[o] + e[k] * lc[p0 + 1] * e[j];
            out_c[cs + o] = e[k] * lc[p0];
            out_c[2 * cs + o] = lc[a0 + 1] * e[j];
            out_c[3 * cs + o] = lc[a0];
        }
    free(lf);
}

/* u = u0 + sum_j Z_j w_j (Z_j (n, 6) column-major, w_j 6 weights, rows lo_j <= i < hi_j only,
   outside which Z_j is below 1e-20 of its largest entry) and X1 = T X + G u (X, X1 (3, n)
   row-major, T (3, 3), G (3)). */
void lat_superpose_step(int n, int nl, const double *const *Z, const int64_t *lo,
                        const int64_t *hi, const double *w, const double *u0, const double *X,
                        const double *T, const double *G, double *u, double *X1)
{
    const double *x0 = X, *x1 = X + n, *x2 = X + 2 * (size_t)n;
    for (int i = 0; i < n; i++)
        u[i] = u0[i];
    for (int j = 0; j < nl; j++) {
        const double *Zj = Z[j], *wj = w + 6 * j;
        for (int64_t i = lo[j]; i < hi[j]; i++) {
            double s = 0.0;
            for (int t = 0; t < 6; t++)
                s += Zj[i + (size_t)t * n] * wj[t];
            u[i] += s;
        }
    }
    for (int r = 0; r < 3; r++) {
        const double t0 = T[3 * r], t1 = T[3 * r + 1], t2 = T[3 * r + 2], g = G[r];
        double *out = X1 + r * (size_t)n;
        for (int i = 0; i < n; i++)
            out[i] = t0 * x0[i] + t1 * x1[i] + t2 * x2[i] + g * u[i];
    }
}
