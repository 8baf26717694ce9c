/* Feedthrough (test model): real_out = real_in, int_out = int_in, bool_out = bool_in, at every get. */
#include "tm_support.h"

static void tm_init(tm_model *m) { (void)m; }

static void tm_calculate(tm_model *m) {
    m->v[VR_REAL_OUT] = m->v[VR_REAL_IN];
    m->v[VR_INT_OUT] = m->v[VR_INT_IN];
    m->v[VR_BOOL_OUT] = m->v[VR_BOOL_IN];
}

static int tm_step(qc_instance *c, tm_model *m, double h) {
    (void)c; (void)m; (void)h;
    return QC_OK;
}
