
#include <math.h>
#include <stdint.h>

/* One step of Zhai's method for M = diag(m):
     A = g - (M^-1 K) X - (M^-1 C) V + Q,   Q = M^-1 Q_ext (n, or NULL), and on the wheel rows
     A[wheel[i]] -= F[i] / m_wheel[i] (nw wheels);
     X += dt V + c_x A - c_xp A_prev;   V += c_v A - c_vp A_prev
   (MinvK, MinvC row-major n x n; c_x = (1/2 + psi) dt^2, c_xp = psi dt^2, c_v = (1 + phi) dt,
   c_vp = phi dt, the terms with c_xp, c_vp = 0 skipped as numpy does). A is written (the next
   step's A_prev), and A_free (if not NULL): g - (M^-1 K) X - (M^-1 C) V of the new state (the
   body accelerations reported at its end). Returns 1 if X and V stayed finite, else 0. */
/* out = g - (M^-1 K) X - (M^-1 C) V (the free accelerations of a state) */
static void free_accel(int n, const double *MinvK, const double *MinvC, const double *g,
                       const double *X, const double *V, double *out)
{
    for (int i = 0; i < n; i++) {
        const double *k = MinvK + (int64_t)i * n, *c = MinvC + (int64_t)i * n;
        double sk = 0.0, sc = 0.0;
        for (int j = 0; j < n; j++) {
            sk += k[j] * X[j];
            sc += c[j] * V[j];
        }
        out[i] = (g[i] - sk) - sc;
    }
}

int zhai_step(int n, const double *MinvK, const double *MinvC, const double *g,
              const double *Q, int nw, const int64_t *wheel, const double *inv_mw,
              const double *F, double dt, double c_x, double c_xp, double c_v, double c_vp,
              double *X, double *V, const double *A_prev, double *A, double *A_free)
{
    free_accel(n, MinvK, MinvC, g, X, V, A);
    if (Q)
        for (int i = 0; i < n; i++)
            A[i] += Q[i];
    for (int i = 0; i < nw; i++)
        A[wheel[i]] -= F[i] * inv_mw[i];
    double total = 0.0;
    for (int i = 0; i < n; i++) {
        double x = X[i] + dt * V[i];
        x += c_x * A[i];
        double v = V[i] + c_v * A[i];
        if (c_xp != 0.0) x -= c_xp * A_prev[i];
        if (c_vp != 0.0) v -= c_vp * A_prev[i];
        X[i] = x;
        V[i] = v;
        total += x + v;
    }
    if (A_free)
        free_accel(n, MinvK, MinvC, g, X, V, A_free);
    return isfinite(total) ? 1 : 0;
}
