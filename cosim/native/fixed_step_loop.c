/*
 * The master's fixed-step loop, compiled (cosim/native_loop.py loads it with ctypes): it steps
 * already instantiated and initialised FMI 2.0 co-simulation FMUs (native ones: their fmi2DoStep,
 * fmi2SetReal, fmi2GetReal pointers and fmi2Component handles come from fmpy's loaded libraries)
 * exactly as cosim.master.Master._run does, so that its results are bit-for-bit those of the Python loop:
 *
 *   for n = n_begin .. n_end - 1 (n <= N):  t = t0 + n * h  (never t += h)
 *     each block b in order, when n % b.period == 0: inputs <- sig; SetReal, DoStep(t, b.step), GetReal;
 *       sig <- outputs (Gauss-Seidel) or sig <- the outputs of its previous sample (Jacobi, b.held);
 *     record (n % record_every == 0 or n == N); stop at n == N;
 *     plant (the last component): inputs <- sig, each finite (as the master checks them);
 *       SetReal, DoStep(t, h), GetReal; outputs finite; sig <- outputs.
 *
 * Nothing is formatted or raised here: a non-OK status (> fmi2Warning) or a non-finite value stops the
 * loop before anything else happens and returns where (qc_stop), and the Python side raises the error
 * the Python loop raises there. Compiled with -ffp-contract=off: t0 + n * h is not fused.
 */
#include <math.h>
#include <stddef.h>

typedef int (*qc_set_real_fn)(void *c, const unsigned int *vr, size_t n, const double *value);
typedef int (*qc_get_real_fn)(void *c, const unsigned int *vr, size_t n, double *value);
typedef int (*qc_do_step_fn)(void *c, double t, double h, int no_set_prior_state);

/* one FMU; the field order is cosim/native_loop.py's _Component */
typedef struct {
    qc_set_real_fn set_real;
    qc_get_real_fn get_real;
    qc_do_step_fn do_step;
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
    double time; /* as fmu_plant.runtime.FMUInstance.time after the last call */
} qc_component;

/* where the loop stopped; the field order is cosim/native_loop.py's _Stop */
typedef struct {
    long n;         /* the step */
    long component; /* index into the components */
    long what;      /* QC_SET_REAL .. QC_OUTPUT_NOT_FINITE */
    long status;    /* the FMI status of a failed call */
} qc_stop;

enum { QC_SET_REAL = 0, QC_DO_STEP = 1, QC_GET_REAL = 2, QC_INPUT_NOT_FINITE = 3, QC_OUTPUT_NOT_FINITE = 4 };

/* SetReal, DoStep(t, step), GetReal of one component; 0 or the failed call + 1 (status in *status) */
static long qc_step(qc_component *f, double t, double step, long *status) {
    int st;
    if (f->n_in) {
        st = f->set_real(f->component, f->in_vr, (size_t)f->n_in, f->in_buf);
        if (st > 1) {
            *status = st;
            return QC_SET_REAL + 1;
        }
    }
    f->time = t;
    st = f->do_step(f->component, t, step, 1);
    if (st > 1) {
        *status = st;
        return QC_DO_STEP + 1;
    }
    f->time = t + step;
    st = f->get_real(f->component, f->out_vr, (size_t)f->n_out, f->out_buf);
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

/*
 * Steps n_begin .. n_end - 1 (n_end <= N + 1; the blocks and the recording at N, the plant not).
 * comps[0 .. n_comps - 2] are the blocks in evaluation order, comps[n_comps - 1] the plant.
 * Records sig[rec_sig[j]] into rec[j * rec_cap + *n_rows] and the step into rec_steps[*n_rows].
 * Returns 0 (done) or 1 (stopped: *stop says where; nothing after that point happened).
 */
long qc_run(qc_component *comps, long n_comps, double *sig, long n_begin, long n_end, long n_total, double t0,
            double h, long record_every, const long *rec_sig, long n_rec, double *rec, long *rec_steps,
            long rec_cap, long *n_rows, qc_stop *stop) {
    qc_component *plant = &comps[n_comps - 1];
    long n, b, i, failed, status = 0;
    for (n = n_begin; n < n_end; n++) {
        double t = t0 + (double)n * h;
        for (b = 0; b < n_comps - 1; b++) {
            qc_component *f = &comps[b];
            if (n % f->period != 0) continue;
            for (i = 0; i < f->n_in; i++) f->in_buf[i] = sig[f->in_sig[i]];
            failed = qc_step(f, t, f->step, &status);
            if (failed) goto stopped;
            if (f->held) {
                for (i = 0; i < f->n_out; i++) {
                    sig[f->out_sig[i]] = f->held[i];
                    f->held[i] = f->out_buf[i];
                }
            } else {
                for (i = 0; i < f->n_out; i++) sig[f->out_sig[i]] = f->out_buf[i];
            }
        }
        if (n % record_every == 0 || n == n_total) {
            if (*n_rows >= rec_cap) return 2; /* cannot happen: the caller sizes rec */
            for (i = 0; i < n_rec; i++) rec[i * rec_cap + *n_rows] = sig[rec_sig[i]];
            rec_steps[*n_rows] = n;
            *n_rows += 1;
        }
        if (n == n_total) return 0;
        b = n_comps - 1;
        for (i = 0; i < plant->n_in; i++) plant->in_buf[i] = sig[plant->in_sig[i]];
        if (!qc_finite(plant->in_buf, plant->n_in)) {
            failed = QC_INPUT_NOT_FINITE + 1;
            goto stopped;
        }
        failed = qc_step(plant, t, h, &status);
        if (failed) goto stopped;
        if (!qc_finite(plant->out_buf, plant->n_out)) {
            failed = QC_OUTPUT_NOT_FINITE + 1;
            goto stopped;
        }
        for (i = 0; i < plant->n_out; i++) sig[plant->out_sig[i]] = plant->out_buf[i];
    }
    return 0;
stopped:
    stop->n = n;
    stop->component = b;
    stop->what = failed - 1;
    stop->status = status;
    return 1;
}
