/* Params (test model): y = a u + b; a is fixed (refused after initialization), b tunable. */
#include "tm_support.h"

static void tm_init(tm_model *m) { (void)m; }

static void tm_calculate(tm_model *m) { m->v[VR_Y] = m->v[VR_A] * m->v[VR_U] + m->v[VR_B]; }

static int tm_step(qc_instance *c, tm_model *m, double h) {
    (void)c; (void)m; (void)h;
    return QC_OK;
}
