/* Van der Pol oscillator (test model): dx0 = x1, dx1 = mu (1 - x0^2) x1 - x0 + u; RK4 sub-steps. */
#include "tm_support.h"

static const unsigned int tm_x[2] = {VR_X0, VR_X1};

static void rhs(const double *v, const double *x, double *dx) {
    dx[0] = x[1];
    dx[1] = v[VR_MU] * (1.0 - x[0] * x[0]) * x[1] - x[0] + v[VR_U];
}

static void tm_init(tm_model *m) {
    m->v[VR_X0] = m->v[VR_X0_INIT];
    m->v[VR_X1] = m->v[VR_X1_INIT];
}

static void tm_calculate(tm_model *m) { (void)m; }

static int tm_step(qc_instance *c, tm_model *m, double h) { return tm_rk4(c, m, tm_x, 2, h, rhs); }
