/*
 * One vector step of rl.vec_env.FMUVecEnv, compiled (rl/vec_env.py loads it with ctypes): the FMUs of N
 * environments, each an already instantiated and initialised native co-simulation FMU (FMI 2.0 or 3.0; the
 * set/do-step/get pointers and instance handles come from fmpy's loaded libraries), stepped with the same
 * calls, in the same order and on the same time grid as rl.fmu_env.FMUEnv.step steps one of them:
 *
 *   for each env i with mask[i] (NULL: every env):
 *     for j = 0 .. k - 1:  n = steps[i] + j;  t = t0 + n * h  (never t += h)
 *       Set(inputs[i]) (when n_in > 0); DoStep(t, h); Get(outputs[i])
 *     times[i] = t + h  (fmu_plant.runtime.FMUInstance.time after the last call)
 *
 * Nothing is formatted or raised here: the first call returning a status above warning stops the step
 * and qv_step returns the env's index (call: 0 set, 1 do step, 2 get; status; times[i] = the failed
 * call's t), so that the Python side raises the error FMUInstance.step raises. Returns -1 when every env
 * stepped. qv_loop repeats qv_step over every env for `vector_steps` steps, vector step s with the inputs
 * inputs[s % n_seq] (n_seq blocks of n_envs x n_in values; 1: fixed inputs): the plain C loop
 * benchmarks/vec_env.py measures the Python vector env against, with the inputs the vector env applied.
 *
 * qv_plain is a whole vector step of plain FMUEnvs (rl.vec_env.FMUVecEnv._advance_plain): the actions checked
 * (all of them before any FMU steps: -2 - i for the first env i whose action is not finite) and mapped to the
 * inputs as FMUEnv.action_to_inputs maps them (clipped to [-1, 1] and scaled when normalized, then clipped to
 * [low, high], operation for operation), the FMU calls of qv_step, the observations (the outputs rounded to
 * float32, as numpy's astype), the env's step and action counters, its time t0 + steps * h, the reward and
 * termination set to 0 and the truncation (actions >= max_actions; max_actions < 0: never). The Python side
 * adds a declarative reward and termination on the whole batch.
 * Compiled with -ffp-contract=off.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#define QV_EXPORT __attribute__((visibility("default")))

typedef int (*qv_set2_fn)(void *c, const unsigned int *vr, size_t n, const double *value);
typedef int (*qv_get2_fn)(void *c, const unsigned int *vr, size_t n, double *value);
typedef int (*qv_step2_fn)(void *c, double t, double h, int no_set_prior_state);
typedef int (*qv_set3_fn)(void *c, const unsigned int *vr, size_t n, const double *value, size_t nv);
typedef int (*qv_get3_fn)(void *c, const unsigned int *vr, size_t n, double *value, size_t nv);
typedef int (*qv_step3_fn)(void *c, double t, double h, bool no_set_prior_state, bool *event_needed,
                           bool *terminate, bool *early_return, double *last_time);

/* one env's FMU; the field order is rl/vec_env.py's _FMU */
typedef struct {
    void *set_real; /* fmi2SetReal / fmi3SetFloat64 */
    void *get_real; /* fmi2GetReal / fmi3GetFloat64 */
    void *do_step;  /* fmi2DoStep / fmi3DoStep */
    void *component;
    const unsigned int *in_vr;
    const unsigned int *out_vr;
} qv_fmu;

static int qv_calls(const qv_fmu *f, long fmi3, long n_in, long n_out, const double *in, double *out, double t,
                    double h, long *call) {
    int st;
    bool flags[3];
    double last;
    if (n_in > 0) {
        st = fmi3 ? ((qv_set3_fn)f->set_real)(f->component, f->in_vr, (size_t)n_in, in, (size_t)n_in)
                  : ((qv_set2_fn)f->set_real)(f->component, f->in_vr, (size_t)n_in, in);
        if (st > 1) { *call = 0; return st; }
    }
    st = fmi3 ? ((qv_step3_fn)f->do_step)(f->component, t, h, true, &flags[0], &flags[1], &flags[2], &last)
              : ((qv_step2_fn)f->do_step)(f->component, t, h, 1);
    if (st > 1) { *call = 1; return st; }
    st = fmi3 ? ((qv_get3_fn)f->get_real)(f->component, f->out_vr, (size_t)n_out, out, (size_t)n_out)
              : ((qv_get2_fn)f->get_real)(f->component, f->out_vr, (size_t)n_out, out);
    if (st > 1) { *call = 2; return st; }
    return 0;
}

QV_EXPORT long qv_step(const qv_fmu *fmus, long n_envs, long fmi3, long n_in, long n_out, long k,
                       const double *inputs, double *outputs, const long *steps, double t0, double h,
                       const unsigned char *mask, double *times, long *call, long *status) {
    long i, j;
    for (i = 0; i < n_envs; i++) {
        double t = t0;
        if (mask != NULL && !mask[i]) continue;
        for (j = 0; j < k; j++) {
            int st;
            t = t0 + (double)(steps[i] + j) * h;
            st = qv_calls(&fmus[i], fmi3, n_in, n_out, inputs + i * n_in, outputs + i * n_out, t, h, call);
            if (st) {
                *status = st;
                times[i] = t;
                return i;
            }
        }
        times[i] = t + h;
    }
    return -1;
}

QV_EXPORT long qv_loop(const qv_fmu *fmus, long n_envs, long fmi3, long n_in, long n_out, long k,
                       const double *inputs, long n_seq, double *outputs, long *steps, double t0, double h,
                       long vector_steps, double *times, long *call, long *status) {
    long s, i, failed;
    for (s = 0; s < vector_steps; s++) {
        const double *in = inputs + (s % n_seq) * n_envs * n_in;
        failed = qv_step(fmus, n_envs, fmi3, n_in, n_out, k, in, outputs, steps, t0, h, NULL, times, call,
                         status);
        if (failed >= 0) return failed;
        for (i = 0; i < n_envs; i++) steps[i] += k;
    }
    return -1;
}

/* the fixed arguments of qv_plain, set once by rl/vec_native.py (_PlainArgs: the same field order) */
typedef struct {
    const qv_fmu *fmus;
    long n_envs, fmi3, n_act, n_out, k, max_actions;
    double t0, h;
    const double *actions, *lo, *hi;
    const unsigned char *norm;
    double *inputs, *outputs;
    float *obs;
    long *steps, *actions_taken;
    double *rewards;
    unsigned char *term, *trunc;
    double *times;
    long *call, *status;
} qv_plain_args;

QV_EXPORT long qv_plain(const qv_plain_args *a, const unsigned char *mask) {
    const long n_act = a->n_act, n_out = a->n_out;
    long i, j, failed;
    for (i = 0; i < a->n_envs; i++) {
        if (mask != NULL && !mask[i]) continue;
        for (j = 0; j < n_act; j++) {
            double x = a->actions[i * n_act + j];
            const double lo = a->lo[j], hi = a->hi[j];
            if (!isfinite(x)) return -2 - i;
            if (a->norm[j]) x = lo + ((x < -1.0 ? -1.0 : x > 1.0 ? 1.0 : x) + 1.0) * 0.5 * (hi - lo);
            a->inputs[i * n_act + j] = x < lo ? lo : x > hi ? hi : x;
        }
    }
    failed = qv_step(a->fmus, a->n_envs, a->fmi3, n_act, n_out, a->k, a->inputs, a->outputs, a->steps, a->t0, a->h,
                     mask, a->times, a->call, a->status);
    if (failed >= 0) return failed;
    for (i = 0; i < a->n_envs; i++) {
        if (mask != NULL && !mask[i]) continue;
        for (j = 0; j < n_out; j++) a->obs[i * n_out + j] = (float)a->outputs[i * n_out + j];
        a->steps[i] += a->k;
        a->actions_taken[i] += 1;
        a->times[i] = a->t0 + (double)a->steps[i] * a->h;
        a->rewards[i] = 0.0;
        a->term[i] = 0;
        a->trunc[i] = a->max_actions >= 0 && a->actions_taken[i] >= a->max_actions;
    }
    return -1;
}
