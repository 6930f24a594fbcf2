
/* One model (vertical or lateral) of one rail, as the kernels read it. */
typedef struct {
    int n, n_el;                 /* free DOFs, rail elements */
    double length;               /* [m] */
    const double *xn, *le;       /* rail nodes (n_el + 1), element lengths */
    const double *table;         /* vertical: shape_c (n_el, 4, 4); lateral: weight table (n_el, 4, 16) */
    const double *mask;          /* vertical: (n_el, 4) free-DOF mask; lateral: unused */
    const int64_t *el_dofs;      /* (n_el, 4 | 6) */
    const double *X, *u_free;    /* state (3, n) row-major, free solution of the next step */
    const double *T, *G;         /* Newmark update X1 = T X + G u */
    const int64_t *col, *lo, *hi; /* per element: K_eff^-1 columns' address (0: missing), rows */
} model_t;

typedef struct {
    model_t v, l;                /* vertical, lateral */
    const int64_t *v_el;         /* (n_el, 4): the vertical rail DOFs of each element, -1 pinned */
    const double *Tv;            /* lateral: row v of T (3) */
    double gv;                   /* lateral: G[1] */
} rail_t;

/* Report element e of model k (0 vertical, 1 lateral) of rail s missing (once per call). */
static int missing(int64_t *miss, int64_t *n_miss, int s, int k, int64_t e)
{
    for (int64_t i = 0; i < n_miss[0]; i++)
        if (miss[3 * i] == s && miss[3 * i + 1] == k && miss[3 * i + 2] == e) return 1;
    miss[3 * n_miss[0]] = s; miss[3 * n_miss[0] + 1] = k; miss[3 * n_miss[0] + 2] = e;
    n_miss[0]++;
    return 1;
}

/* Both rails' free solutions of one model kind, the two rails in the two lanes (v2d, see
   band_solve_rows) of (n, 2) arrays: r = [M C] (S X_s) (+ f) as newmark_rhs computes each (w:
   scratch (2n, 2)), then L L^T x = r as band_solve solves each column (band_solve_rows; c,
   inv: the lower band factor of dpbtrf and the reciprocals of its diagonal), x written out as
   u_a, u_b (n each). */
void free_pair(int n, const int32_t *indptr, const int32_t *indices, const double *data,
               const double *S, const double *Xa, const double *Xb, const double *f, int kd,
               const double *c, const double *inv, double *w_, double *r_, double *x_,
               double *ua, double *ub)
{
    v2d *w = (v2d *)w_, *r = (v2d *)r_, *x = (v2d *)x_;
    const double *a0 = Xa, *a1 = Xa + n, *a2 = Xa + 2 * (size_t)n;
    const double *b0 = Xb, *b1 = Xb + n, *b2 = Xb + 2 * (size_t)n;
    for (int i = 0; i < n; i++) {
        const v2d u = {a0[i], b0[i]}, v = {a1[i], b1[i]}, a = {a2[i], b2[i]};
        w[i] = S[0] * u + S[1] * v + S[2] * a;
        w[n + i] = S[3] * u + S[4] * v + S[5] * a;
    }
    for (int i = 0; i < n; i++) {
        v2d s = {0.0, 0.0};
        for (int32_t k = indptr[i]; k < indptr[i + 1]; k++)
            s += data[k] * w[indices[k]];
        if (f) s += f[i];
        r[i] = s;
        x[i] = s;
    }
    band_solve_rows(n, kd, c, inv, x_, 2);
    for (int i = 0; i < n; i++) {
        ua[i] = x[i][0];
        ub[i] = x[i][1];
    }
}

/* The prediction of nr rails at m contact points each: x, e (nr, m); out_f (4, nr, m) z_free,
   v_free, y_free, vy_free; out_c (4, nr, m, m) czz, czy, cyz, cyy (model3d.Rail3D.predict_into's
   compiled path). a1, a4, a5: v1 = a1 (u1 - u) - a4 v - a5 a. Missing columns: (rail, model,
   element) triples in miss (3 nr m 2 entries), their number in n_miss; then out is garbage. */
void pair_predict(const rail_t *r, int nr, int m, const double *x, const double *e, double a1,
                  double a4, double a5, double *out_f, double *out_c, int64_t *miss,
                  int64_t *n_miss)
{
    n_miss[0] = 0;
    const size_t mm = (size_t)m * m;
    double *buf = malloc(sizeof(double) * (4 * mm + 2 * 4 * (size_t)m + 16 * (size_t)m
                                           + 12 * (size_t)m + 4 * (size_t)m + 4 * (size_t)m));
    int64_t *ibuf = malloc(sizeof(int64_t) * (3 * (size_t)m + 4 * 2 * (size_t)m + 6 * (size_t)m
                                              + 4 * (size_t)m));
    const double **Z = malloc(sizeof(double *) * 2 * (size_t)m);
    if (!buf || !ibuf || !Z) { n_miss[0] = -1; free(buf); free(ibuf); free(Z); return; }
    double *Cv = buf, *Cd = Cv + mm, *vN = Cd + mm, *N1 = vN + 4 * (size_t)m;
    double *W16 = N1 + 4 * (size_t)m, *W = W16 + 16 * (size_t)m, *N = W + 12 * (size_t)m;
    double *zv = N + 4 * (size_t)m, *z0 = zv + m, *v0 = z0 + m, *Cl = v0 + m;
    (void)Cl;
    int64_t *ve = ibuf, *e1 = ve + m, *le = e1 + m, *vdofs = le + m, *dofs1 = vdofs + 4 * (size_t)m;
    int64_t *ldofs = dofs1 + 4 * (size_t)m, *vd = ldofs + 6 * (size_t)m;
    const double **Zl = Z + m;
    for (int s = 0; s < nr; s++) {
        const rail_t *R = r + s;
        const model_t *V = &R->v, *L = &R->l;
        const double *xs = x + (size_t)s * m, *es = e + (size_t)s * m;
        /* vertical: as TrackModel._predict_compiled (off the track: no weight, no column) */
        hermite(m, xs, 2, V->length, V->n_el, V->xn, V->le, V->table, V->mask, V->el_dofs, ve,
                vdofs, vN);
        for (int j = 0; j < m; j++) {
            Z[j] = NULL;
            if (ve[j] >= 0) {
                Z[j] = (const double *)(intptr_t)V->col[ve[j]];
                if (!Z[j]) missing(miss, n_miss, s, 0, ve[j]);
            }
        }
        /* the rail now: as TrackModel._rail_compiled (points clipped onto the track) */
        hermite(m, xs, 1, V->length, V->n_el, V->xn, V->le, V->table, V->mask, V->el_dofs, e1,
                dofs1, N1);
        /* lateral: as LateralRail.predict_kernel_args (weights 0 off the track) */
        lat_weights(m, xs, L->length, L->n_el, L->xn, L->le, L->table, L->el_dofs, le, ldofs,
                    W16);
        for (int j = 0; j < m; j++) {
            const double xj = xs[j];
            const int on = (xj - xj == 0.0) && xj >= 0.0 && xj <= L->length;
            int any = 0;
            for (int t = 0; t < 6; t++) {
                const double a = W16[16 * j + t] * (double)on, p = W16[16 * j + 6 + t] * (double)on;
                W[6 * j + t] = a;
                W[6 * (size_t)m + 6 * j + t] = p;
                any |= a != 0.0 || p != 0.0;
            }
            for (int t = 0; t < 4; t++) {
                N[4 * j + t] = W16[16 * j + 12 + t];
                vd[4 * j + t] = R->v_el[4 * le[j] + t];
            }
            Zl[j] = NULL;
            if (any) {
                Zl[j] = (const double *)(intptr_t)L->col[le[j]];
                if (!Zl[j]) missing(miss, n_miss, s, 1, le[j]);
            }
        }
        if (n_miss[0]) continue;
        contact_response(m, V->n, vN, vdofs, Z, V->u_free, zv, Cv);
        for (int j = 0; j < m; j++) Z[j] = NULL;
        contact_response(m, V->n, N1, dofs1, Z, V->X, z0, Cd);
        contact_response(m, V->n, N1, dofs1, Z, V->X + V->n, v0, Cd);
        rail3d_predict(m, L->n, W, ldofs, L->u_free, L->X, R->Tv, R->gv, Zl, es, zv, Cv, z0, v0,
                       N, vd, V->X + 2 * (size_t)V->n, a1, a4, a5, out_f + (size_t)s * m,
                       (int64_t)nr * m, out_c + (size_t)s * mm, (int64_t)nr * mm);
    }
    free(buf); free(ibuf); free(Z);
}

/* One step of nr rails with m contact slots each (x, e, F, Fy (nr, m)), the loads superposed
   on the free solutions (the prediction's): per rail s the vertical u* (n) and X1 (3, n) into
   vu + s (4 n_v) (u* then X1), the lateral u1, X1 into lu + s (4 n_l). status: 0 done;
   -1 a bad load (the caller's numpy path names it); 1 missing columns (miss, n_miss). */
void pair_step(const rail_t *r, int nr, int m, const double *x, const double *e, const double *F,
               const double *Fy, double *vu, double *lu, int64_t *miss, int64_t *n_miss,
               int64_t *status)
{
    n_miss[0] = 0;
    status[0] = 0;
    double *buf = malloc(sizeof(double) * (16 * (size_t)m + 6 * (size_t)m + 4 * (size_t)m
                                           + 2 * (size_t)m));
    int64_t *ibuf = malloc(sizeof(int64_t) * (m + 6 * (size_t)m + m + m + 4 * (size_t)m
                                              + 4 * (size_t)m + 1));
    const double **Z = malloc(sizeof(double *) * 2 * (size_t)m);
    if (!buf || !ibuf || !Z) { status[0] = -2; free(buf); free(ibuf); free(Z); return; }
    double *W16 = buf, *w = W16 + 16 * (size_t)m, *vN = w + 6 * (size_t)m, *xl = vN + 4 * (size_t)m;
    double *dF = xl + m;
    int64_t *le = ibuf, *ldofs = le + m, *idx = ldofs + 6 * (size_t)m, *ve = idx + m;
    int64_t *vdofs = ve + m, *lohi = vdofs + 4 * (size_t)m, *nl = lohi + 4 * (size_t)m;
    int64_t *vlo = lohi, *vhi = lohi + m, *llo = lohi + 2 * (size_t)m, *lhi = lohi + 3 * (size_t)m;
    const double **Zl = Z + m;
    for (int s = 0; s < nr && !status[0]; s++) {
        const rail_t *R = r + s;
        const model_t *V = &R->v, *L = &R->l;
        const size_t o = (size_t)s * m;
        lat_weights(m, x + o, L->length, L->n_el, L->xn, L->le, L->table, L->el_dofs, le, ldofs,
                    W16);
        lat_loads(m, x + o, e + o, F + o, Fy + o, L->length, W16, idx, w, nl);
        if (nl[0] < 0) { status[0] = -1; break; }
        for (int64_t l = 0; l < nl[0]; l++) {
            const int64_t el = le[idx[l]];
            Zl[l] = (const double *)(intptr_t)L->col[el];
            llo[l] = L->lo[el]; lhi[l] = L->hi[el];
            if (!Zl[l]) missing(miss, n_miss, s, 1, el);
        }
        int nv = 0;  /* the vertical loads: the slots with F != 0, in order (TrackModel._loaded) */
        for (int j = 0; j < m; j++)
            if (F[o + j] != 0.0) { xl[nv] = x[o + j]; dF[nv] = F[o + j]; nv++; }
        hermite(nv, xl, 0, V->length, V->n_el, V->xn, V->le, V->table, V->mask, V->el_dofs, ve,
                vdofs, vN);
        for (int j = 0; j < nv; j++) {
            Z[j] = (const double *)(intptr_t)V->col[ve[j]];
            vlo[j] = V->lo[ve[j]]; vhi[j] = V->hi[ve[j]];
            if (!Z[j]) missing(miss, n_miss, s, 0, ve[j]);
        }
        if (n_miss[0]) continue;
        double *vb = vu + (size_t)s * 4 * V->n, *lb = lu + (size_t)s * 4 * L->n;
        superpose_step(V->n, nv, Z, vlo, vhi, vN, dF, V->u_free, V->X, V->T, V->G, vb, vb + V->n);
        lat_superpose_step(L->n, (int)nl[0], Zl, llo, lhi, w, L->u_free, L->X, L->T, L->G, lb,
                           lb + L->n);
    }
    if (!status[0] && n_miss[0]) status[0] = 1;
    free(buf); free(ibuf); free(Z);
}

/* The running surface of nr rails at m points each (x, e (nr, m)): out (6, nr, m) z, v, y, vy,
   roll, vroll (model3d.Rail3D.response_into: z = e roll + z_rail, v likewise); status 0, or
   -2 out of memory (out not written). */
void pair_response(const rail_t *r, int nr, int m, const double *x, const double *e, double *out,
                   int64_t *status)
{
    status[0] = -2;
    double *buf = malloc(sizeof(double) * (4 * (size_t)m + 16 * (size_t)m + 2 * (size_t)m
                                           + (size_t)m * m));
    int64_t *ibuf = malloc(sizeof(int64_t) * (m + 4 * (size_t)m + m + 6 * (size_t)m));
    const double **Z = malloc(sizeof(double *) * (size_t)m);
    if (!buf || !ibuf || !Z) { free(buf); free(ibuf); free(Z); return; }
    status[0] = 0;
    double *N1 = buf, *W16 = N1 + 4 * (size_t)m, *z = W16 + 16 * (size_t)m, *v = z + m, *Cd = v + m;
    int64_t *e1 = ibuf, *dofs1 = e1 + m, *le = dofs1 + 4 * (size_t)m, *ldofs = le + m;
    const size_t q = (size_t)nr * m;
    for (int j = 0; j < m; j++) Z[j] = NULL;  /* no compliance: the rail's z and v only */
    for (int s = 0; s < nr; s++) {
        const rail_t *R = r + s;
        const model_t *V = &R->v, *L = &R->l;
        const size_t o = (size_t)s * m;
        /* as TrackModel._rail_compiled (points clipped onto the track) */
        hermite(m, x + o, 1, V->length, V->n_el, V->xn, V->le, V->table, V->mask, V->el_dofs,
                e1, dofs1, N1);
        contact_response(m, V->n, N1, dofs1, Z, V->X, z, Cd);
        contact_response(m, V->n, N1, dofs1, Z, V->X + V->n, v, Cd);
        lat_weights(m, x + o, L->length, L->n_el, L->xn, L->le, L->table, L->el_dofs, le, ldofs,
                    W16);
        const double *lu = L->X, *lv = L->X + L->n;
        for (int k = 0; k < m; k++) {
            const double *a = W16 + 16 * k, *p = a + 6;
            const int64_t *d = ldofs + 6 * k;
            double y = 0.0, vy = 0.0, roll = 0.0, vroll = 0.0;
            for (int t = 0; t < 6; t++) {
                y += a[t] * lu[d[t]]; vy += a[t] * lv[d[t]];
                roll += p[t] * lu[d[t]]; vroll += p[t] * lv[d[t]];
            }
            const double ek = e[o + k];
            out[o + k] = ek * roll + z[k];
            out[q + o + k] = ek * vroll + v[k];
            out[2 * q + o + k] = y;
            out[3 * q + o + k] = vy;
            out[4 * q + o + k] = roll;
            out[5 * q + o + k] = vroll;
        }
    }
    free(buf); free(ibuf); free(Z);
}
