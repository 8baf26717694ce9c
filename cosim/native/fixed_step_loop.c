/*
 * The master's fixed-step loop, compiled (cosim/native_loop.py loads it with ctypes): it steps
 * already instantiated and initialised co-simulation FMUs (FMI 2.0 or 3.0, native ones: their
 * SetReal/SetFloat64, DoStep, GetReal/GetFloat64 pointers and instance handles come from fmpy's loaded
 * libraries) and the C twins of the project's simple blocks, exactly as cosim.master.Master._run does,
 * so that its results are bit-for-bit those of the Python loop:
 *
 *   for n = n_begin .. n_end - 1 (n <= N):  t = t0 + n * h  (never t += h)
 *     each component c in the engine's order, when n % c.period == 0, reading sig as it is (Gauss-Seidel)
 *     or as it was when the grid point began (Jacobi):
 *       a block: inputs; its step (an FMU: Set, DoStep(t, c.step), Get; a twin: its law); sig <- outputs,
 *         or the outputs of its previous sample (a one-step delay, c.held);
 *       a stepped unit (not at n == N): the row of t_n is taken before the first one; inputs, each finite
 *         (as the master checks them); Set, DoStep(t, c.step), Get; outputs finite; sig <- outputs;
 *     record the row (n % record_every == 0 or n == N); stop at n == N.
 *
 * Components are connected by signal indices only (in_sig, out_sig): any number of FMUs of any model.
 * Twins (the Python block each one repeats operation for operation; tests/test_native_stepping_loop.py
 * compares them with the Python loop bit for bit):
 *   QC_STEPS   controllers.sources.SetpointSteps: par = (threshold, x, y) per step, the threshold being
 *              the step time less the block's tolerance, computed in Python; istate[0] = next step
 *   QC_LIMITS  controllers.actuator.MotorLimits: par = (L, f_min, f_max)
 *   QC_CONSTANT controllers.sources.Constant: par = (value)
 *   QC_STEP    controllers.sources.Step: par = (threshold, value, before), the threshold as for QC_STEPS
 *
 * Nothing is formatted or raised here: a non-OK status (> warning) or a non-finite value stops the
 * loop before anything else happens and returns where (qc_stop), and the Python side raises the error
 * the Python loop raises there. Compiled with -ffp-contract=off: t0 + n * h is not fused.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

typedef int (*qc_set_real_fn)(void *c, const unsigned int *vr, size_t n, const double *value);
typedef int (*qc_get_real_fn)(void *c, const unsigned int *vr, size_t n, double *value);
typedef int (*qc_do_step_fn)(void *c, double t, double h, int no_set_prior_state);
typedef int (*qc_set_f64_fn)(void *c, const unsigned int *vr, size_t n, const double *value, size_t nv);
typedef int (*qc_get_f64_fn)(void *c, const unsigned int *vr, size_t n, double *value, size_t nv);
typedef int (*qc_do_step3_fn)(void *c, double t, double h, bool no_set_prior_state, bool *event_needed,
                              bool *terminate, bool *early_return, double *last_time);

enum { QC_FMI2 = 0, QC_FMI3 = 1, QC_STEPS = 2, QC_LIMITS = 3, QC_CONSTANT = 4, QC_STEP = 5 };

/* one component; the field order is cosim/native_loop.py's _Component */
typedef struct {
    long kind;      /* QC_FMI2 .. QC_STEP */
    void *set_real; /* FMUs: fmi2SetReal / fmi3SetFloat64 */
    void *get_real; /* fmi2GetReal / fmi3GetFloat64 */
    void *do_step;  /* fmi2DoStep / fmi3DoStep */
    void *component;
    const unsigned int *in_vr;
    const long *in_sig; /* signal index of each input */
    long n_in;
    const unsigned int *out_vr;
    const long *out_sig; /* signal index of each output */
    long n_out;
    long period;  /* runs at the steps n with n % period == 0 */
    double step;  /* the step it takes (its sample period) */
    double *held; /* Jacobi: the outputs of its previous sample (NULL: Gauss-Seidel) */
    double *in_buf;
    double *out_buf;
    double time;      /* as fmikit.runtime.FMUInstance.time after the last call */
    const double *par; /* twins: their constants */
    long n_par;
    long *istate; /* twins: their integer state */
    long stepped; /* 1: a stepped unit (steps from t to t + step, not at N; inputs and outputs checked finite;
                     the row of t is taken before the first one steps); 0: a block (its outputs at t) */
} qc_component;

/* where the loop stopped; the field order is cosim/native_loop.py's _Stop */
typedef struct {
    long n;         /* the step */
    long component; /* index into the components */
    long what;      /* QC_SET_REAL .. QC_OUTPUT_NOT_FINITE */
    long status;    /* the FMI status of a failed call */
} qc_stop;

enum { QC_SET_REAL = 0, QC_DO_STEP = 1, QC_GET_REAL = 2, QC_INPUT_NOT_FINITE = 3, QC_OUTPUT_NOT_FINITE = 4 };

/* controllers.sources.SetpointSteps.step */
static void qc_steps(qc_component *f, double t) {
    long n = f->n_par / 3;
    while (f->istate[0] < n && t >= f->par[3 * f->istate[0]]) {
        f->out_buf[0] = f->par[3 * f->istate[0] + 1];
        f->out_buf[1] = f->par[3 * f->istate[0] + 2];
        f->istate[0] += 1;
    }
}

/* Python's min(max(v, lo), hi): max returns v unless lo > v, min returns it unless hi < it */
static double qc_clip(double v, double lo, double hi) {
    double a = lo > v ? lo : v;
    return hi < a ? hi : a;
}

/* controllers.actuator.MotorLimits.step (inputs_to_thrusts, clip, thrusts_to_inputs) */
static void qc_limits(qc_component *f) {
    double L = f->par[0], lo = f->par[1], hi = f->par[2];
    double half = 0.5 * f->in_buf[0];
    double d = f->in_buf[1] / L;
    double f1 = qc_clip(half + d, lo, hi), f2 = qc_clip(half - d, lo, hi);
    f->out_buf[0] = f1 + f2;
    f->out_buf[1] = 0.5 * L * (f1 - f2);
    f->out_buf[2] = f1;
    f->out_buf[3] = f2;
}

/* one step of one component; 0 or the failed call + 1 (status in *status) */
static long qc_step(qc_component *f, double t, double step, long *status) {
    int st;
    bool event = false, terminate = false, early = false;
    double last = 0.0;
    if (f->kind == QC_STEPS) {
        qc_steps(f, t);
        return 0;
    }
    if (f->kind == QC_LIMITS) {
        qc_limits(f);
        return 0;
    }
    if (f->kind == QC_CONSTANT) { /* controllers.sources.Constant.value */
        f->out_buf[0] = f->par[0];
        return 0;
    }
    if (f->kind == QC_STEP) { /* controllers.sources.Step.value: v if _reached(t, time) else before */
        f->out_buf[0] = t >= f->par[0] ? f->par[1] : f->par[2];
        return 0;
    }
    if (f->n_in) {
        st = f->kind == QC_FMI3
                 ? ((qc_set_f64_fn)f->set_real)(f->component, f->in_vr, (size_t)f->n_in, f->in_buf, (size_t)f->n_in)
                 : ((qc_set_real_fn)f->set_real)(f->component, f->in_vr, (size_t)f->n_in, f->in_buf);
        if (st > 1) {
            *status = st;
            return QC_SET_REAL + 1;
        }
    }
    f->time = t;
    st = f->kind == QC_FMI3
             ? ((qc_do_step3_fn)f->do_step)(f->component, t, step, true, &event, &terminate, &early, &last)
             : ((qc_do_step_fn)f->do_step)(f->component, t, step, 1);
    if (st > 1) {
        *status = st;
        return QC_DO_STEP + 1;
    }
    f->time = t + step;
    st = f->kind == QC_FMI3
             ? ((qc_get_f64_fn)f->get_real)(f->component, f->out_vr, (size_t)f->n_out, f->out_buf, (size_t)f->n_out)
             : ((qc_get_real_fn)f->get_real)(f->component, f->out_vr, (size_t)f->n_out, f->out_buf);
    if (st > 1) {
        *status = st;
        return QC_GET_REAL + 1;
    }
    return 0;
}

/* every value finite (the master's test: their sum is finite, else each one is) */
static int qc_finite(const double *v, long n) {
    double s = 0.0;
    long i;
    for (i = 0; i < n; i++) s += v[i];
    if (isfinite(s)) return 1;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* one row of the record: row[rec_sig[j]] into rec[j * rec_cap + *n_rows]; 1 if there is no room */
static int qc_record(const double *row, long n, const long *rec_sig, long n_rec, double *rec, long *rec_steps,
                     long rec_cap, long *n_rows) {
    long i;
    if (*n_rows >= rec_cap) return 1; /* cannot happen: the caller sizes rec */
    for (i = 0; i < n_rec; i++) rec[i * rec_cap + *n_rows] = row[rec_sig[i]];
    rec_steps[*n_rows] = n;
    *n_rows += 1;
    return 0;
}

/*
 * Steps n_begin .. n_end - 1 (n_end <= N + 1; at N the blocks run and the row is recorded, no stepped
 * unit steps). comps[0 .. n_comps - 1] in the engine's order. src: NULL (Gauss-Seidel: every unit reads
 * sig as it is) or a buffer of n_sig values (Jacobi: sig as it was when the grid point began). row: a
 * buffer of n_sig values, the row of t_n (taken just before the first stepped unit steps; the blocks after
 * it write into it too). Records row[rec_sig[j]] into rec[j * rec_cap + *n_rows] and the step into
 * rec_steps[*n_rows]. Returns 0 (done) or 1 (stopped: *stop says where; nothing after that point happened).
 */
long qc_run(qc_component *comps, long n_comps, double *sig, double *src, double *row, long n_sig, long n_begin,
            long n_end, long n_total, double t0, double h, long record_every, const long *rec_sig, long n_rec,
            double *rec, long *rec_steps, long rec_cap, long *n_rows, qc_stop *stop) {
    long n, b = 0, i, failed, status = 0;
    int taken = 0;
    for (n = n_begin; n < n_end; n++) {
        double t = t0 + (double)n * h;
        int record = n % record_every == 0 || n == n_total;
        const double *read = sig;
        taken = 0;
        if (src) {
            for (i = 0; i < n_sig; i++) src[i] = sig[i];
            read = src;
        }
        for (b = 0; b < n_comps; b++) {
            qc_component *f = &comps[b];
            if (n % f->period != 0) continue;
            if (f->stepped) {
                if (n == n_total) continue;
                if (record && !taken) {
                    for (i = 0; i < n_sig; i++) row[i] = sig[i];
                    taken = 1;
                }
                for (i = 0; i < f->n_in; i++) f->in_buf[i] = read[f->in_sig[i]];
                if (!qc_finite(f->in_buf, f->n_in)) {
                    failed = QC_INPUT_NOT_FINITE + 1;
                    goto stopped;
                }
                failed = qc_step(f, t, f->step, &status);
                if (failed) goto stopped;
                if (!qc_finite(f->out_buf, f->n_out)) {
                    failed = QC_OUTPUT_NOT_FINITE + 1;
                    goto stopped;
                }
                for (i = 0; i < f->n_out; i++) sig[f->out_sig[i]] = f->out_buf[i];
                continue;
            }
            for (i = 0; i < f->n_in; i++) f->in_buf[i] = read[f->in_sig[i]];
            failed = qc_step(f, t, f->step, &status);
            if (failed) goto stopped;
            for (i = 0; i < f->n_out; i++) {
                double v = f->out_buf[i];
                if (f->held) {
                    v = f->held[i];
                    f->held[i] = f->out_buf[i];
                }
                sig[f->out_sig[i]] = v;
                if (taken) row[f->out_sig[i]] = v;
            }
        }
        if (record && qc_record(taken ? row : sig, n, rec_sig, n_rec, rec, rec_steps, rec_cap, n_rows)) return 2;
        if (n == n_total) return 0;
    }
    return 0;
stopped:
    /* the row of t_n was taken before the unit that failed: it is part of the result (as in the Python loop) */
    if (taken && qc_record(row, n, rec_sig, n_rec, rec, rec_steps, rec_cap, n_rows)) return 2;
    stop->n = n;
    stop->component = b;
    stop->what = failed - 1;
    stop->status = status;
    return 1;
}
