/* Mass-spring-damper (test model): dx = v, dv = (F - k x - c v) / m; RK4 sub-steps. */
#include "tm_support.h"

static const unsigned int tm_x[2] = {VR_X, VR_V};

static void rhs(const double *v, const double *x, double *dx) {
    dx[0] = x[1];
    dx[1] = (v[VR_F] - v[VR_K] * x[0] - v[VR_C] * x[1]) / v[VR_M];
}

static void tm_init(tm_model *m) {
    m->v[VR_X] = m->v[VR_X_INIT];
    m->v[VR_V] = m->v[VR_V_INIT];
}

static void tm_calculate(tm_model *m) { (void)m; }

static int tm_step(qc_instance *c, tm_model *m, double h) { return tm_rk4(c, m, tm_x, 2, h, rhs); }
