/* The array passes of cosim/metrics.py's metrics in one loop each (cosim/native_metrics.py loads this file).
 *
 * Each function returns what the numpy expressions of cosim/metrics.py compute, operation for operation (no
 * fast-math, -ffp-contract=off): indices where they take np.nonzero/argmax, maxima with numpy's NaN rule (a NaN
 * anywhere gives NaN). The interpolations and everything else stay in Python, on the same doubles;
 * tests/test_sweep_metrics_native.py compares each with its numpy definition on random, NaN and infinite data.
 * Integrals (numpy's pairwise sums) are not here.
 */
#include <math.h>

/* _last_change: the last k with sp[k] - sp[k - 1] != 0 (np.nonzero(np.diff(sp) != 0)[0][-1] + 1), else 0 */
long qm_last_change(const double *sp, long n) {
    long k;
    for (k = n - 1; k >= 1; k--)
        if (sp[k] - sp[k - 1] != 0.0) return k;
    return 0;
}

/* step_metrics of v[0..n) with z = (v - v0) / d (normalized, d = r - v0 computed by the caller):
 * out[0] = z.max() (NaN if any z is NaN); idx[0], idx[1]: the first k with z >= 0.1, z >= 0.9 (-1: none);
 * idx[2], idx[3]: the last k with rint(z * 10) == 1, == 9 (np.rint(z * 10.0) == 1.0 and == 9.0; -1: none); idx[4]: the last k with
 * fabs(v - r) > band (settling_time's outside; -1: none). */
void qm_step(const double *v, long n, double v0, double d, double r, double band, double *out, long *idx) {
    long k;
    double zmax = -INFINITY;
    int nan = 0;
    idx[0] = idx[1] = idx[2] = idx[3] = idx[4] = -1;
    for (k = 0; k < n; k++) {
        double z = (v[k] - v0) / d;
        double w = z * 10.0;
        /* rint(w) == 1 exactly when 0.5 < w < 1.5, rint(w) == 9 when 8.5 < w < 9.5 (ties to even: rint(0.5) = 0,
         * rint(1.5) = 2, rint(8.5) = 8, rint(9.5) = 10; NaN compares false): no libm call per sample */
        if (z != z) nan = 1;
        else if (z > zmax) zmax = z;
        if (idx[0] < 0 && z >= 0.1) idx[0] = k;
        if (idx[1] < 0 && z >= 0.9) idx[1] = k;
        if (w > 0.5 && w < 1.5) idx[2] = k;
        if (w > 8.5 && w < 9.5) idx[3] = k;
        if (fabs(v[k] - r) > band) idx[4] = k;
    }
    out[0] = nan ? NAN : zmax;
}

/* staying_within for x, y, phi: the last k with |x - xd| > tx or |y - yd| > ty or |phi| > tp (-1: none);
 * xd, yd NULL: 0.0 (a scalar setpoint) */
long qm_outside(const double *x, const double *xd, const double *y, const double *yd, const double *phi, long n,
                double tx, double ty, double tp) {
    long k;
    for (k = n - 1; k >= 0; k--) {
        double ex = x[k] - (xd ? xd[k] : 0.0), ey = y[k] - (yd ? yd[k] : 0.0);
        if (fabs(ex) > tx || fabs(ey) > ty || fabs(phi[k]) > tp) return k;
    }
    return -1;
}

/* np.max(np.abs(v)) (NaN if any v is NaN) */
double qm_max_abs(const double *v, long n) {
    long k;
    double m = -INFINITY;
    for (k = 0; k < n; k++) {
        double a = fabs(v[k]);
        if (a != a) return NAN;
        if (a > m) m = a;
    }
    return m;
}

/* integral_square's terms: out[k] = ((t[k+1] - t[k]) * (y[k+1] + y[k])) / 2.0 with y = (u - off) * (u - off),
 * k < n - 1: np.trapezoid's elementwise expression (dt * (y[1:] + y[:-1]) / 2.0) in its order; the caller sums
 * them with numpy (the same pairwise sum as np.trapezoid's) */
void qm_trapezoid_terms(const double *t, const double *u, long n, double off, double *out) {
    long k;
    for (k = 0; k + 1 < n; k++) {
        double a = u[k + 1] - off, b = u[k] - off;
        out[k] = ((t[k + 1] - t[k]) * (a * a + b * b)) / 2.0;
    }
}
