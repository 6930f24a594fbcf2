
#include <stdint.h>
#include <stddef.h>

/* Element of point xi on the rail nodes xn (n_el + 1): the first node > xi (searchsorted
   right) less one, clipped to [0, n_el - 1]. */
static int element_of(double xi, int n_el, const double *xn)
{
    int lo = 0, hi = n_el + 1;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (xn[mid] <= xi) lo = mid + 1; else hi = mid;
    }
    int e = lo - 1;
    return e < 0 ? 0 : (e > n_el - 1 ? n_el - 1 : e);
}


/* The Newmark step's right-hand side without loads: w = S X (2 x 3 times X (3, n) row-major,
   into the scratch w (2n)), r = [M C] w (+ f, if not NULL), [M C] in CSR (n rows, 2n columns,
   32-bit indices), each row summed in its stored order (as scipy's csr_matvec). */
void newmark_rhs(int n, const int32_t *indptr, const int32_t *indices, const double *data,
                 const double *S, const double *X, const double *f, double *w, double *r)
{
    const double *x0 = X, *x1 = X + n, *x2 = X + 2 * (size_t)n;
    for (int i = 0; i < n; i++) {
        w[i] = S[0] * x0[i] + S[1] * x1[i] + S[2] * x2[i];
        w[n + i] = S[3] * x0[i] + S[4] * x1[i] + S[5] * x2[i];
    }
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int32_t k = indptr[i]; k < indptr[i + 1]; k++)
            s += data[k] * w[indices[k]];
        r[i] = f ? s + f[i] : s;
    }
}

/* Y = P X^T (q, 3) for P in CSR (q rows) and the state X (3, n) row-major: the monitor probes
   applied to u, v and a, each row summed in its stored order (as scipy's csr_matvec). */
void csr_state(int q, int n, const int32_t *indptr, const int32_t *indices, const double *data,
               const double *X, double *Y)
{
    for (int i = 0; i < q; i++) {
        double s0 = 0.0, s1 = 0.0, s2 = 0.0;
        for (int32_t k = indptr[i]; k < indptr[i + 1]; k++) {
            const int32_t j = indices[k];
            s0 += data[k] * X[j];
            s1 += data[k] * X[n + j];
            s2 += data[k] * X[2 * (size_t)n + j];
        }
        Y[3 * i] = s0;
        Y[3 * i + 1] = s1;
        Y[3 * i + 2] = s2;
    }
}

/* L L^T x = b for nrhs columns of x (each of length n, ldx apart), in place. c: the lower band
   factor of LAPACK dpbtrf, c[d + j (kd + 1)] = L[j + d, j]; inv[j] = 1 / L[j, j]. */
void band_solve(int n, int kd, const double *c, const double *inv, double *x, int nrhs,
                int ldx)
{
    const int ld = kd + 1;
    for (int r = 0; r < nrhs; r++, x += ldx) {
        for (int j = 0; j < n; j++) {          /* L y = b, column by column */
            const double *col = c + (size_t)j * ld;
            const double y = x[j] * inv[j];
            const int m = n - 1 - j < kd ? n - 1 - j : kd;
            x[j] = y;
            for (int d = 1; d <= m; d++)
                x[j + d] -= col[d] * y;
        }
        /* L^T x = y, also column by column: once x_j is final its share leaves the rows
           above (strided reads of the factor, but no chain of dependent additions: 2x faster
           than the dot-product form) */
        for (int j = n - 1; j >= 0; j--) {
            const double y = x[j] * inv[j];
            const int m = j < kd ? j : kd;
            x[j] = y;
            for (int d = 1; d <= m; d++)
                x[j - d] -= c[d + (size_t)(j - d) * ld] * y;
        }
    }
}

/* Two doubles as one value of GCC's (and clang's) vector extension: each operation on it is
   the IEEE operation on each lane (x86-64: one SSE2 instruction), so a lane computes what the
   scalar code computes, bit for bit. */
typedef double v2d __attribute__((vector_size(16), aligned(8)));

/* The sweeps of band_solve_rows for h pairs of columns (h a constant where it is inlined:
   the loop over the pairs unrolled). */
static inline __attribute__((always_inline))
void band_pairs(int n, int kd, const double *c, const double *inv, double *x, int k,
                const int h)
{
    const int ld = kd + 1;
    for (int j = 0; j < n; j++) {
        const double *col = c + (size_t)j * ld;
        v2d *yj = (v2d *)(x + (size_t)j * k);
        for (int p = 0; p < h; p++) yj[p] = yj[p] * inv[j];
        const int m = n - 1 - j < kd ? n - 1 - j : kd;
        for (int d = 1; d <= m; d++) {
            v2d *yd = (v2d *)(x + (size_t)(j + d) * k);
            for (int p = 0; p < h; p++) yd[p] -= col[d] * yj[p];
        }
    }
    for (int j = n - 1; j >= 0; j--) {
        v2d *yj = (v2d *)(x + (size_t)j * k);
        for (int p = 0; p < h; p++) yj[p] = yj[p] * inv[j];
        const int m = j < kd ? j : kd;
        for (int d = 1; d <= m; d++) {
            v2d *yd = (v2d *)(x + (size_t)(j - d) * k);
            const double f = c[d + (size_t)(j - d) * ld];
            for (int p = 0; p < h; p++) yd[p] -= f * yj[p];
        }
    }
}

/* band_solve of k right-hand sides held as the rows of x (n, k) row-major (column r of the
   system in x[i k + r]): the same arithmetic per column, pairs of columns in the two lanes of
   a v2d, one sweep of the factor for all (2 to 3x faster than column by column). An odd last
   column is solved on its own (band_solve's loop). */
void band_solve_rows(int n, int kd, const double *c, const double *inv, double *x, int k)
{
    const int h = k / 2;
    if (h == 1) band_pairs(n, kd, c, inv, x, k, 1);       /* two rails' free solutions */
    else if (h == 2) band_pairs(n, kd, c, inv, x, k, 2);  /* a vertical element's columns */
    else if (h == 3) band_pairs(n, kd, c, inv, x, k, 3);  /* a lateral element's columns */
    else if (h > 0) band_pairs(n, kd, c, inv, x, k, h);
    if (k & 1) {  /* the last column, strided by k: band_solve's loop on it */
        const int ld = kd + 1;
        double *xl = x + k - 1;
        for (int j = 0; j < n; j++) {
            const double y = xl[(size_t)j * k] * inv[j];
            const int m = n - 1 - j < kd ? n - 1 - j : kd;
            xl[(size_t)j * k] = y;
            for (int d = 1; d <= m; d++)
                xl[(size_t)(j + d) * k] -= c[(size_t)j * ld + d] * y;
        }
        for (int j = n - 1; j >= 0; j--) {
            const double y = xl[(size_t)j * k] * inv[j];
            const int m = j < kd ? j : kd;
            xl[(size_t)j * k] = y;
            for (int d = 1; d <= m; d++)
                xl[(size_t)(j - d) * k] -= c[d + (size_t)(j - d) * ld] * y;
        }
    }
}

/* Element e, Hermite weights N (m, 4) and free DOFs (m, 4) of rail points x. clip = 1: points
   off the track (or not finite) go to its nearest end (0 for NaN, inf), as TrackModel._locate;
   clip = 2: such points get zero weights instead, and e = -1 marks every point whose weights
   are all zero (off the track, or at a pinned end): no load acts there. */
void hermite(int m, const double *x, int clip, double length, int n_el, const double *xn,
             const double *le, const double *shape_c, const double *mask,
             const int64_t *el_dofs, int64_t *e_out, int64_t *dofs, double *N)
{
    for (int i = 0; i < m; i++) {
        double xi = x[i];
        int off = 0;
        if (clip) {
            off = !(xi - xi == 0.0) || xi < 0.0 || xi > length;
            if (!(xi - xi == 0.0)) xi = 0.0;   /* NaN or inf */
            xi = xi < 0.0 ? 0.0 : (xi > length ? length : xi);
        }
        int e = element_of(xi, n_el, xn);
        const double s = (xi - xn[e]) / le[e];
        const double p[4] = {1.0, s, s * s, s * s * s};
        const double *C = shape_c + (size_t)e * 16;
        int any = 0;
        for (int j = 0; j < 4; j++) {
            double w = 0.0;
            for (int k = 0; k < 4; k++)
                w += p[k] * C[4 * k + j];
            w *= mask[4 * e + j];
            if (clip == 2 && off) w = 0.0;
            N[4 * i + j] = w;
            any |= w != 0.0;
            dofs[4 * i + j] = el_dofs[4 * e + j];
        }
        e_out[i] = (clip == 2 && !any) ? -1 : e;
    }
}

/* The rail at m points: z[i] = sum_k N[i, k] u[dofs[i, k]] and the compliance
   C[i, j] = sum_kl N[i, k] Z_j[dofs[i, k], l] N[j, l] (m, m), Z_j = K_eff^-1 columns (n, 4,
   column-major) of the element of point j, NULL for a point without load (zero column). */
void contact_response(int m, int n, const double *N, const int64_t *dofs, const double *const *Z,
                      const double *u, double *z, double *C)
{
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int k = 0; k < 4; k++)
            s += N[4 * i + k] * u[dofs[4 * i + k]];
        z[i] = s;
    }
    for (int j = 0; j < m; j++) {
        const double *Zj = Z[j];
        for (int i = 0; i < m; i++) {
            double s = 0.0;
            if (Zj)
                for (int k = 0; k < 4; k++) {
                    const int64_t r = dofs[4 * i + k];
                    double t = 0.0;
                    for (int l = 0; l < 4; l++)
                        t += Zj[r + (size_t)l * n] * N[4 * j + l];
                    s += N[4 * i + k] * t;
                }
            C[i * m + j] = s;
        }
    }
}

/* u = u0 + sum_j Z_j w_j (nl loads, Z_j (n, 4) column-major, w_j = N_j dF_j, added over the
   rows lo_j <= i < hi_j only, outside which Z_j is below 1e-20 of its largest entry: K_eff^-1
   decays fast, the mass term a0 M dominating it) and the Newmark update X1 = T X + G u
   (X, X1 (3, n) row-major, T (3, 3), G (3)). */
void superpose_step(int n, int nl, const double *const *Z, const int64_t *lo, const int64_t *hi,
                    const double *N, const double *dF, const double *u0, const double *X,
                    const double *T, const double *G, double *u, double *X1)
{
    const double *x0 = X, *x1 = X + n, *x2 = X + 2 * (size_t)n;
    for (int i = 0; i < n; i++)
        u[i] = u0[i];
    for (int j = 0; j < nl; j++) {
        const double *Zj = Z[j];
        const double wj[4] = {N[4 * j] * dF[j], N[4 * j + 1] * dF[j], N[4 * j + 2] * dF[j],
                              N[4 * j + 3] * dF[j]};
        for (int64_t i = lo[j]; i < hi[j]; i++)
            u[i] += Zj[i] * wj[0] + Zj[i + (size_t)n] * wj[1] + Zj[i + 2 * (size_t)n] * wj[2]
                    + Zj[i + 3 * (size_t)n] * wj[3];
    }
    double *y0 = X1, *y1 = X1 + n, *y2 = X1 + 2 * (size_t)n;
    for (int i = 0; i < n; i++) {  /* one pass, the three rows of T X + G u together */
        const double a = x0[i], b = x1[i], c = x2[i], d = u[i];
        y0[i] = T[0] * a + T[1] * b + T[2] * c + G[0] * d;
        y1[i] = T[3] * a + T[4] * b + T[5] * c + G[1] * d;
        y2[i] = T[6] * a + T[7] * b + T[8] * c + G[2] * d;
    }
}
