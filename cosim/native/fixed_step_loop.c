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
 *   QC_GUST    controllers.sources.Gust: par = (start threshold, end threshold, value, start, end, shape: 0 rect,
 *              1 one_minus_cosine)
 *   QC_SUM     controllers.sources.Sum of Constant, Step and Gust sources: par = 7 numbers per part, in its order
 *              (the part's kind QC_CONSTANT, QC_STEP or QC_GUST, its par, zeros); added left to right from 0.0
 *   QC_PID     controllers.pid.CascadedPID (its PD law controllers.pd_law.PDLaw): par = see qc_pid;
 *              dstate = (I_x, I_y, the law's previous phi_des), istate[0] = samples with an integral frozen
 *   QC_LQR     controllers.lqr.LQR: par = see qc_lqr; dstate = (I_x, I_y)
 * and QC_PYTHON, a Python block in the loop: when it is due, qc_run_at stops (returns 3, *stop says at which
 * step and component, and whether the row of the step was taken), the caller runs the block on sig (writing
 * its outputs into sig and, when taken, into row) and calls qc_run_at again from the next component: the
 * loop is the same, the plant is stepped here in between (sample-and-hold blocks, e.g. an MPC at 50 Hz).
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

enum { QC_FMI2 = 0, QC_FMI3 = 1, QC_STEPS = 2, QC_LIMITS = 3, QC_CONSTANT = 4, QC_STEP = 5, QC_PYTHON = 6,
       QC_GUST = 7, QC_PID = 8, QC_LQR = 9, QC_SUM = 10 };

/* one component; the field order is cosim/native_loop.py's _Component */
typedef struct {
    long kind;      /* QC_FMI2 .. QC_SUM */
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
    double *dstate; /* twins: their floating-point state (QC_PID, QC_LQR) */
} qc_component;

/* where the loop stopped; the field order is cosim/native_loop.py's _Stop */
typedef struct {
    long n;         /* the step */
    long component; /* index into the components */
    long what;      /* QC_SET_REAL .. QC_OUTPUT_NOT_FINITE */
    long status;    /* the FMI status of a failed call */
} qc_stop;

enum { QC_SET_REAL = 0, QC_DO_STEP = 1, QC_GET_REAL = 2, QC_INPUT_NOT_FINITE = 3, QC_OUTPUT_NOT_FINITE = 4,
       QC_PYTHON_DUE = 5 };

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

/* controllers.sources.Gust.value: 0 outside [start, end) (the thresholds of _reached), else the window */
static double qc_gust(const double *p, double t) {
    if (!(t >= p[0]) || t >= p[1]) return 0.0;
    if (p[5] == 0.0) return p[2];
    return 0.5 * p[2] * (1.0 - cos(2.0 * 3.141592653589793 * (t - p[3]) / (p[4] - p[3])));
}

/* controllers.sources.Constant.value, Step.value (v if _reached(t, time) else before) and Gust.value */
static double qc_source(long kind, const double *p, double t) {
    if (kind == QC_CONSTANT) return p[0];
    if (kind == QC_STEP) return t >= p[0] ? p[1] : p[2];
    return qc_gust(p, t);
}

/* controllers.sources.Sum.value: s = 0.0, then s += each part's value, in order */
static double qc_sum(const qc_component *f, double t) {
    double s = 0.0;
    long i;
    for (i = 0; i + 7 <= f->n_par; i += 7) s += qc_source((long)f->par[i], f->par + i + 1, t);
    return s;
}

/* controllers.pid.CascadedPID.step with its law controllers.pd_law.PDLaw.__call__, operation for operation.
 * par = (kp1, kd1, kp2, kd2, kp3, kd3, m, g, T, s (x-loop sign), analytic (0/1), ki_x, ki_y, i_max_x, i_max_y,
 *        integral_radius, limits (0/1), f_min, f_max, L, feed_forward (0/1)); in: x_des, y_des, x, y, phi, vx,
 *        vy, omega [, vx_des, vy_des]; out: u1, u2 */
static void qc_pid(qc_component *f) {
    const double *p = f->par, *u = f->in_buf;
    double *d = f->dstate;
    double kp1 = p[0], kd1 = p[1], kp2 = p[2], kd2 = p[3], kp3 = p[4], kd3 = p[5], m = p[6], g = p[7], T = p[8];
    double x_des = u[0], y_des = u[1], x = u[2], y = u[3], phi = u[4], vx = u[5], vy = u[6], omega = u[7];
    double xs = x_des + p[11] * d[0] / kp2, ys = y_des + p[12] * d[1] / kp1;
    double u1, u2, phi_des, phidot_des, ex, ey;
    int hold_x, hold_y;
    if (p[20] != 0.0) {
        xs += kd2 * u[8] / kp2;
        ys += kd1 * u[9] / kp1;
    }
    /* PDLaw.__call__(xs, ys, x, y, phi, vx, vy, omega) */
    u1 = m * g + kp1 * (ys - y) - kd1 * vy;
    phi_des = p[9] * (kd2 * vx - kp2 * (xs - x));
    if (p[10] != 0.0) {
        double ax = -u1 * sin(phi) / m;
        phidot_des = p[9] * (kp2 * vx + kd2 * ax);
    } else {
        phidot_des = (phi_des - d[2]) / T;
    }
    d[2] = phi_des;
    u2 = kp3 * (phi_des - phi) + kd3 * (phidot_des - omega);
    /* the integrals: conditional integration and the clamping anti-windup */
    ex = x_des - x;
    ey = y_des - y;
    hold_x = fabs(ex) >= p[15];
    hold_y = fabs(ey) >= p[15];
    if (p[16] != 0.0) { /* _achieved: inputs_to_thrusts, clip, thrusts_to_inputs */
        double L = p[19], half = 0.5 * u1, dd = u2 / L;
        double f1 = qc_clip(half + dd, p[17], p[18]), f2 = qc_clip(half - dd, p[17], p[18]);
        double a1 = f1 + f2, a2 = 0.5 * L * (f1 - f2);
        hold_y = hold_y || (ey > 0.0 && a1 < u1) || (ey < 0.0 && a1 > u1);
        hold_x = hold_x || (ex > 0.0 && a2 > u2) || (ex < 0.0 && a2 < u2);
    }
    if (!hold_x) d[0] = qc_clip(d[0] + T * ex, -p[13], p[13]);
    if (!hold_y) d[1] = qc_clip(d[1] + T * ey, -p[14], p[14]);
    f->istate[0] += hold_x || hold_y;
    f->out_buf[0] = u1;
    f->out_buf[1] = u2;
}

/* controllers.lqr.LQR.step, operation for operation (the sums left to right from 0, as the block's).
 * par = (u_hover1, u_hover2, T, integral_radius, integral (0/1), feed_forward (0/1), n, K row 1 (n), K row 2 (n));
 * in: x_des, y_des, x, y, phi, vx, vy, omega [, vx_des, vy_des]; out: u1, u2 */
static void qc_lqr(qc_component *f) {
    const double *p = f->par, *u = f->in_buf, *k1, *k2;
    double *d = f->dstate;
    double z[8], s1 = 0.0, s2 = 0.0, vxd = 0.0, vyd = 0.0;
    long n = (long)p[6], i;
    if (p[5] != 0.0) {
        vxd = u[8];
        vyd = u[9];
    }
    z[0] = u[2] - u[0];
    z[1] = u[3] - u[1];
    z[2] = u[4];
    z[3] = u[5] - vxd;
    z[4] = u[6] - vyd;
    z[5] = u[7];
    if (p[4] != 0.0) {
        z[6] = d[0];
        z[7] = d[1];
        if (fabs(z[0]) < p[3]) d[0] += p[2] * z[0];
        if (fabs(z[1]) < p[3]) d[1] += p[2] * z[1];
    }
    k1 = p + 7;
    k2 = p + 7 + n;
    for (i = 0; i < n; i++) s1 += k1[i] * z[i];
    for (i = 0; i < n; i++) s2 += k2[i] * z[i];
    f->out_buf[0] = p[0] - s1;
    f->out_buf[1] = p[1] - s2;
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
    if (f->kind == QC_CONSTANT || f->kind == QC_STEP || f->kind == QC_GUST) {
        f->out_buf[0] = qc_source(f->kind, f->par, t);
        return 0;
    }
    if (f->kind == QC_SUM) {
        f->out_buf[0] = qc_sum(f, t);
        return 0;
    }
    if (f->kind == QC_PID) {
        qc_pid(f);
        return 0;
    }
    if (f->kind == QC_LQR) {
        qc_lqr(f);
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
 * rec_steps[*n_rows]. Returns 0 (done), 1 (stopped: *stop says where; nothing after that point happened) or
 * 3 (a QC_PYTHON component is due: *stop holds its step n, its index and in status whether the row of n was
 * taken; the caller runs it and resumes with qc_run_at(..., n, index + 1, taken, ...)).
 * qc_run_at starts at the component b_begin of the step n_begin, with the row of n_begin taken or not
 * (taken_begin; at b_begin > 0 the step's Jacobi copy src is the one made when the step began).
 */
long qc_run_at(qc_component *comps, long n_comps, double *sig, double *src, double *row, long n_sig, long n_begin,
               long b_begin, long taken_begin, long n_end, long n_total, double t0, double h, long record_every,
               const long *rec_sig, long n_rec, double *rec, long *rec_steps, long rec_cap, long *n_rows,
               qc_stop *stop) {
    long n, b = 0, i, failed, status = 0;
    int taken = 0;
    for (n = n_begin; n < n_end; n++) {
        double t = t0 + (double)n * h;
        int record = n % record_every == 0 || n == n_total;
        int resumed = n == n_begin && b_begin > 0;
        const double *read = src ? src : sig;
        taken = resumed ? (int)taken_begin : 0;
        if (src && !resumed)
            for (i = 0; i < n_sig; i++) src[i] = sig[i];
        for (b = resumed ? b_begin : 0; b < n_comps; b++) {
            qc_component *f = &comps[b];
            if (n % f->period != 0) continue;
            if (f->kind == QC_PYTHON) {
                stop->n = n;
                stop->component = b;
                stop->what = QC_PYTHON_DUE;
                stop->status = taken;
                return 3;
            }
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

/* qc_run_at from the first component of n_begin (the compiled loop without Python blocks) */
long qc_run(qc_component *comps, long n_comps, double *sig, double *src, double *row, long n_sig, long n_begin,
            long n_end, long n_total, double t0, double h, long record_every, const long *rec_sig, long n_rec,
            double *rec, long *rec_steps, long rec_cap, long *n_rows, qc_stop *stop) {
    return qc_run_at(comps, n_comps, sig, src, row, n_sig, n_begin, 0, 0, n_end, n_total, t0, h, record_every,
                     rec_sig, n_rec, rec, rec_steps, rec_cap, n_rows, stop);
}

/* one step of the twin comps[0] at t from its in_buf into its out_buf (the tests compare it with its block) */
long qc_twin_step(qc_component *f, double t) {
    long status = 0;
    return qc_step(f, t, f->step, &status);
}

/* the layout of the structures Python fills (cosim/native_loop.py's _Component and _Stop mirror them): checked
   when the library is loaded, so a library and a Python side that disagree give a message, not a crash */
long qc_layout(void) {
    return (long)(sizeof(qc_component) * 1000000 + offsetof(qc_component, dstate) * 1000 + sizeof(qc_stop));
}
