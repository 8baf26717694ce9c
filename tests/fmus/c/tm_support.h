/*
 * The part the project's C test models (the C files of tests/fmus/c/) have alike, over the shared FMI glue
 * (fmu_plant/native/qc_model.h): variables held as doubles by value reference (tm_variables.h, generated
 * by tests/fmus/testmodels.py from each model's variable table, the same table its modelDescription is
 * written from), the checks of a set (no such variable, an output, a fixed parameter after
 * initialization, a non-finite Float64), fixed-step RK4 sub-steps and the model's QC_MODEL.
 *
 * A model is one C file that includes this header and defines the three functions declared below.
 * Value reference 0 is the FMI 3.0 independent variable time; variables are 1..TM_NV.
 */
#ifndef QUADCOSIM_TM_SUPPORT_H
#define QUADCOSIM_TM_SUPPORT_H

#include "qc_model.h"
#include "tm_variables.h"

/* The model's part of an FMU state. */
typedef struct {
    double v[TM_NV + 1]; /* every variable by value reference (Int32 and Boolean as exact doubles) */
    double aux[2];       /* a model's own memory (the bouncing ball: resting) */
} tm_model;

#define TM(c) ((tm_model *)(c)->model)

/* ---------------------------------------------- what each model file defines */
/* The initial values of the states from the parameters (during initialization and when leaving it). */
static void tm_init(tm_model *m);
/* The calculated outputs from the inputs and parameters (before every get: direct feedthrough). */
static void tm_calculate(tm_model *m);
/* One communication step of h s (c->time is its start); QC_OK or qc_error's QC_ERROR. */
static int tm_step(qc_instance *c, tm_model *m, double h);

/* ----------------------------------------------------------------- helpers */
static const char *const tm_type_name[3] = {"Float64", "Int32", "Boolean"};

static const char *tm_type_text(const qc_instance *c, int type) {
    if (c->fmi3) return tm_type_name[type];
    return type == TM_FLOAT64 ? "Real" : (type == TM_INT32 ? "Integer" : "Boolean");
}

/* sub-steps of at most TM_MAX_SUBSTEP in a step of h (as fmu_plant.core.integrators.substeps) */
static inline long tm_substeps(double h) {
    double n = ceil(h / TM_MAX_SUBSTEP * (1.0 - 1e-9));
    return n < 1.0 ? 1 : (long)n;
}

typedef void (*tm_rhs_fn)(const double *v, const double *x, double *dx);

/* The states x = v[vr[0..nx-1]] over a step of h: RK4 sub-steps of h / tm_substeps(h). */
static inline int tm_rk4(qc_instance *c, tm_model *m, const unsigned int *vr, int nx, double h, tm_rhs_fn f) {
    double x[8], k1[8], k2[8], k3[8], k4[8], t[8], hs, h2, h6;
    char a[48], b[48];
    long k, n = tm_substeps(h);
    int i;
    for (i = 0; i < nx; i++) x[i] = m->v[vr[i]];
    hs = h / (double)n;
    h2 = 0.5 * hs;
    h6 = hs / 6.0;
    for (k = 0; k < n; k++) {
        f(m->v, x, k1);
        for (i = 0; i < nx; i++) t[i] = x[i] + h2 * k1[i];
        f(m->v, t, k2);
        for (i = 0; i < nx; i++) t[i] = x[i] + h2 * k2[i];
        f(m->v, t, k3);
        for (i = 0; i < nx; i++) t[i] = x[i] + hs * k3[i];
        f(m->v, t, k4);
        for (i = 0; i < nx; i++) x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for (i = 0; i < nx; i++)
        if (!isfinite(x[i])) {
            qc_repr(x[i], a, sizeof a);
            qc_repr(c->time, b, sizeof b);
            return qc_error(c, "state %s became non-finite (%s) in the step from t = %s", tm_name[vr[i]], a, b);
        }
    for (i = 0; i < nx; i++) m->v[vr[i]] = x[i];
    return QC_OK;
}

/* ------------------------------------------------------------ the glue's hooks */
static void tm_defaults(void *model) {
    tm_model *m = (tm_model *)model;
    int i;
    memset(m, 0, sizeof *m);
    for (i = 0; i <= TM_NV; i++) m->v[i] = tm_start[i];
    tm_init(m);
}

static int tm_check(const void *model, char *why, size_t n) {
    const tm_model *m = (const tm_model *)model;
    int i;
    for (i = 1; i <= TM_NV; i++)
        if (!isfinite(m->v[i]) || (tm_type[i] == TM_BOOLEAN && m->v[i] != 0.0 && m->v[i] != 1.0) ||
            (tm_type[i] == TM_INT32 && m->v[i] != floor(m->v[i]))) {
            snprintf(why, n, "corrupt state (%s)", tm_name[i]);
            return 1;
        }
    return 0;
}

static int tm_exit_init(qc_instance *c) {
    tm_init(TM(c));
    tm_calculate(TM(c));
    return QC_OK;
}

static int tm_do_step(qc_instance *c, const char *fn, double t, double h) {
    char a[48];
    (void)t;
    if (!(h > 0.0 && isfinite(h))) {
        qc_repr(h, a, sizeof a);
        return qc_error(c, "%s: communication step size = %s must be finite and > 0", fn, a);
    }
    if (tm_step(c, TM(c), h) != QC_OK) return QC_ERROR;
    tm_calculate(TM(c));
    return QC_OK;
}

static int tm_get(qc_instance *c, const char *fn, int type, const unsigned int vr[], size_t n, double out[]) {
    size_t i;
    if (c->phase < PHASE_STEPPING) tm_init(TM(c));
    tm_calculate(TM(c));
    for (i = 0; i < n; i++) {
        if (vr[i] == 0 && c->fmi3 && type == TM_FLOAT64) {
            out[i] = c->time;
            continue;
        }
        if (vr[i] < 1 || vr[i] > TM_NV || tm_type[vr[i]] != type)
            return qc_error(c, "%s: no %s variable has value reference %u", fn, tm_type_text(c, type), vr[i]);
        out[i] = TM(c)->v[vr[i]];
    }
    return QC_OK;
}

static int tm_set_one(qc_instance *c, const char *fn, int type, unsigned int vr, double x) {
    char val[48];
    if (vr < 1 || vr > TM_NV || tm_type[vr] != type) {
        if (vr == 0 && c->fmi3 && type == TM_FLOAT64)
            return qc_error(c, "%s: the independent variable time cannot be set", fn);
        return qc_error(c, "%s: no %s variable has value reference %u", fn, tm_type_text(c, type), vr);
    }
    qc_repr(x, val, sizeof val);
    if (tm_kind[vr] == TM_OUTPUT) return qc_error(c, "output %s cannot be set (value %s refused)", tm_name[vr], val);
    if (tm_kind[vr] == TM_FIXED && c->phase >= PHASE_STEPPING)
        return qc_error(c, "parameter %s is fixed and cannot be set after initialization (value %s refused)",
                        tm_name[vr], val);
    if (!isfinite(x)) return qc_error(c, "%s = %s is not finite; value refused", tm_name[vr], val);
    TM(c)->v[vr] = x;
    return QC_OK;
}

static int tm_get_f64(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, double v[]) {
    return tm_get(c, fn, TM_FLOAT64, vr, n, v);
}

static int tm_set_f64(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const double v[]) {
    int st = QC_OK;
    size_t i;
    for (i = 0; i < n; i++)
        if (tm_set_one(c, fn, TM_FLOAT64, vr[i], v[i]) != QC_OK) st = QC_ERROR;
    return st;
}

#if TM_HAS_INT32 || TM_HAS_BOOLEAN
/* Int32 and Boolean through int */
static int tm_get_ints(qc_instance *c, const char *fn, int type, const unsigned int vr[], size_t n, int v[]) {
    double x = 0.0; /* (set by tm_get before it is read; -O3 cannot see that: maybe-uninitialized) */
    size_t i;
    for (i = 0; i < n; i++) {
        if (tm_get(c, fn, type, &vr[i], 1, &x) != QC_OK) return QC_ERROR;
        v[i] = (int)x;
    }
    return QC_OK;
}

static int tm_set_ints(qc_instance *c, const char *fn, int type, const unsigned int vr[], size_t n, const int v[]) {
    int st = QC_OK;
    size_t i;
    for (i = 0; i < n; i++)
        if (tm_set_one(c, fn, type, vr[i], type == TM_BOOLEAN ? (v[i] != 0) : (double)v[i]) != QC_OK)
            st = QC_ERROR;
    return st;
}

#endif

#if TM_HAS_INT32
static int tm_get_i32(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, int v[]) {
    return tm_get_ints(c, fn, TM_INT32, vr, n, v);
}
static int tm_set_i32(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const int v[]) {
    return tm_set_ints(c, fn, TM_INT32, vr, n, v);
}
#endif

#if TM_HAS_BOOLEAN
static int tm_get_bool(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, int v[]) {
    return tm_get_ints(c, fn, TM_BOOLEAN, vr, n, v);
}
static int tm_set_bool(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const int v[]) {
    return tm_set_ints(c, fn, TM_BOOLEAN, vr, n, v);
}
#endif

const qc_model_def QC_MODEL = {
    QC_MODEL_IDENTIFIER, QC_GUID, "QCTESTM1", sizeof(tm_model), 0, 0, "held over each step",
    tm_defaults, tm_check, NULL, tm_exit_init, tm_do_step,
    tm_get_f64, tm_set_f64,
#if TM_HAS_INT32
    tm_get_i32, tm_set_i32,
#else
    NULL, NULL,
#endif
#if TM_HAS_BOOLEAN
    tm_get_bool, tm_set_bool,
#else
    NULL, NULL,
#endif
    NULL, NULL,
    NULL, NULL, NULL, NULL,
};

#endif
