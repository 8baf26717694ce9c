/*
 * The sample clock of the sampled controller FMUs (pd_controller.c, policy_controller.c), a small library
 * over qc_model.h that needs nothing of its includer: the law runs in doStep at the instants
 * t0 + j * sample_period (j the sample counter) from the inputs set before the step; the outputs are held
 * in between. A communication point within QC_TIME_REL_TOL * sample_period of the next instant is that
 * instant (float-accumulated time); a step that starts after it or would end beyond it is refused with a
 * log message, never a silent freeze. Also the Real-table access both controllers have alike.
 */
#ifndef QUADCOSIM_SAMPLED_H
#define QUADCOSIM_SAMPLED_H

#include "qc_model.h"

/* Part of a controller's qc_model (so part of its FMU state). */
typedef struct {
    double t0;      /* start time */
    double samples; /* samples taken (a whole number) */
} qc_clock;

typedef int (*qc_sample_fn)(qc_instance *c, double t);
typedef int (*qc_set_one_fn)(qc_instance *c, const char *fn, unsigned int vr, double v);

static int qc_clock_start(qc_instance *c, const char *fn, qc_clock *k, double t0) {
    char val[48];
    if (!isfinite(t0)) {
        qc_repr(t0, val, sizeof val);
        return qc_error(c, "%s: start time %s is not finite", fn, val);
    }
    k->t0 = t0;
    return QC_OK;
}

/* 1 if a saved clock is one this FMU could have reached */
static int qc_clock_valid(const qc_clock *k) {
    return isfinite(k->t0) && k->samples >= 0.0 && isfinite(k->samples) && k->samples == floor(k->samples);
}

/* One communication step from t of h with the sample period ts: sample() at the instant it starts on. */
static int qc_clock_step(qc_instance *c, const char *fn, qc_clock *k, double ts, double t, double h,
                         qc_sample_fn sample) {
    double tol, t_next;
    char a[48], b[48], d[48];
    if (!(h > 0.0 && isfinite(h) && isfinite(t))) {
        qc_repr(t, a, sizeof a);
        qc_repr(h, b, sizeof b);
        return qc_error(c, "%s from t = %s: communication step size %s must be finite and > 0", fn, a, b);
    }
    tol = QC_TIME_REL_TOL * ts;
    t_next = k->t0 + k->samples * ts;
    if (fabs(t - t_next) <= tol) {
        if (sample(c, t) != QC_OK) return QC_ERROR;
        k->samples += 1.0;
        t_next = k->t0 + k->samples * ts;
    } else if (t > t_next + tol) {
        qc_repr(t_next, a, sizeof a);
        qc_repr(t, b, sizeof b);
        qc_repr(ts, d, sizeof d);
        return qc_error(c, "sample instant t = %s was skipped (step from t = %s); the communication step must "
                        "divide sample_period = %s", a, b, d);
    }
    if (t + h > t_next + tol) {
        qc_repr(t, a, sizeof a);
        qc_repr(h, b, sizeof b);
        qc_repr(t_next, d, sizeof d);
        return qc_error(c, "the step from t = %s of %s s jumps over the sample instant t = %s; use a "
                        "communication step that divides sample_period", a, b, d);
    }
    return QC_OK;
}

/* The Real variables r[0..nr-1] by value reference. */
static int qc_get_table(qc_instance *c, const char *fn, const double *r, unsigned int nr, const unsigned int vr[],
                        size_t n, double v[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] >= nr) return qc_error(c, "%s: no Real variable has value reference %u", fn, vr[i]);
        v[i] = r[vr[i]];
    }
    return QC_OK;
}

/* Set each value with set_one; refuse only the bad ones. */
static int qc_set_each(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const double v[],
                       qc_set_one_fn set_one) {
    int status = QC_OK;
    size_t i;
    for (i = 0; i < n; i++)
        if (set_one(c, fn, vr[i], v[i]) != QC_OK) status = QC_ERROR;
    return status;
}

#endif
