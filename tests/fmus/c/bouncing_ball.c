/*
 * Bouncing ball (test model): free fall dh = v, dv = -g between bounces, which are events inside a
 * co-simulation step. Each sub-step (at most TM_MAX_SUBSTEP) follows the flight in closed form (exact for
 * constant acceleration, as RK4 would be); when h reaches 0 going down inside it, the crossing time is the
 * root of h + v t - g t^2 / 2 = 0 (solved without cancellation), the ball is put there with v := -e v and
 * the sub-step goes on from it. A bounce that leaves |v| < TM_REST_SPEED puts the ball at rest (h = 0,
 * v = 0, aux[0] = 1) for good: the Zeno point of infinitely many bounces is never integrated.
 */
#include "tm_support.h"

#define TM_REST_SPEED 1e-6

static void tm_init(tm_model *m) {
    m->v[VR_H] = m->v[VR_H_INIT];
    m->v[VR_V] = 0.0;
    m->aux[0] = 0.0;
}

static void tm_calculate(tm_model *m) { (void)m; }

/* time until h + v t - g t^2 / 2 = 0 going down (h >= 0, g > 0) */
static double tm_impact(double h, double v, double g) {
    double sq = sqrt(v * v + 2.0 * g * h);
    return v >= 0.0 ? (v + sq) / g : 2.0 * h / (sq - v);
}

static int tm_step(qc_instance *c, tm_model *m, double h) {
    double g = m->v[VR_G], e = m->v[VR_E], x = m->v[VR_H], v = m->v[VR_V], left, t_hit;
    long k, n = tm_substeps(h);
    char a[48];
    if (!(g > 0.0)) {
        qc_repr(g, a, sizeof a);
        return qc_error(c, "parameter g = %s must be > 0", a);
    }
    for (k = 0; k < n && !m->aux[0]; k++) {
        left = h / (double)n;
        while (left > 0.0 && !m->aux[0]) {
            t_hit = tm_impact(x > 0.0 ? x : 0.0, v, g);
            if (t_hit > left) {
                x = x + v * left - 0.5 * g * left * left;
                v = v - g * left;
                left = 0.0;
            } else {
                v = -e * (v - g * t_hit);
                x = 0.0;
                left -= t_hit;
                if (fabs(v) < TM_REST_SPEED) {
                    v = 0.0;
                    m->aux[0] = 1.0;
                }
            }
        }
    }
    m->v[VR_H] = x;
    m->v[VR_V] = v;
    return QC_OK;
}
