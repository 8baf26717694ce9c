/*
 * The quadrotor task's arithmetic on a batch of envs (rl/vec_task.py loads it with ctypes; compiled with the
 * native FMUs' flags: -O3, no fast-math, -ffp-contract=off, so every operation below is the IEEE double
 * operation Python does, in the same order). Each function repeats, for every env i with mask[i] (NULL:
 * every env), the Python of one single env, operation for operation:
 *
 *   qt_inputs  PlanarQuadrotorEnv.action_to_inputs: np.clip(action, -1, 1), the finite check (returns -2 - i
 *              for the first env whose action is not finite, before anything is written), the previous
 *              action kept (env._prev), controllers.policy.action_to_thrusts, controllers.actuator.
 *              thrusts_to_inputs and the disturbance inputs (wind plus the gust value Python computed);
 *   qt_finish  Observer.record_action + Observer.observe (integral, error clip, features, the tracking
 *              features, float32 and the bound), PlanarQuadrotorEnv.is_terminated, FMUEnv's truncation,
 *              PlanarQuadrotorEnv.step_reward (overshoot term, crash penalty, success count) and end_info.
 *
 * The functions whose results libm and Python might not share bit for bit are not computed here: Python
 * passes hypot(ex, ey) (math.hypot is CPython's own), sin(phi), cos(phi) and exp(-d / precision_scale)
 * (math's), one value per env. Python's min(hi, max(lo, v)) is written out as it decides: max(lo, v) is v
 * only if v > lo, min(hi, w) is w only if w < hi.
 */
#include <math.h>
#include <stddef.h>

#define QT_EXPORT __attribute__((visibility("default")))

/* the settings (the EnvConfig and the ObservationSpec of the envs; rl/vec_task.py _Settings, same order) */
typedef struct {
    long n_envs, tracking, max_actions, success_steps, n_feat;
    double motor_max, arm, dt, r_int, i_lim, e_clip, v_scale, w_scale, bound, a_scale, a_lim;
    double flight_box, max_tilt, w_alive, w_dist, w_precision, w_tilt, w_rate, w_vel, w_effort, w_smooth;
    double w_overshoot, crash_penalty, reward_scale, success_radius, success_tilt;
} qt_settings;

/* the batch's arrays, one row per env (rl/vec_task.py _Arrays, same order) */
typedef struct {
    const double *actions; /* n x 2, as given (float64) */
    double *a;             /* n x 2, the clipped actions of the step */
    double *pa;            /* n x 2, the previous actions (env._prev) */
    double *prev_action;   /* n x 2, the observer's previous action */
    double *thrusts;       /* n x 2 */
    const double *dist;    /* n x 3, wind_fx, wind_fy, torque_dist of the episode */
    const double *gust;    /* n x 2, the gust's value at the step's start time */
    const unsigned char *has_gust;
    double *inputs;        /* n x 5, the FMU inputs */
    const double *out;     /* n x 6, the FMU outputs after the step */
    const double *goal, *ref_velocity;      /* n x 2, after the step */
    const double *d, *sin_phi, *cos_phi, *prec; /* n: hypot(ex, ey), sin, cos, exp(-d / precision_scale) */
    double *integral;      /* n x 2 */
    unsigned char *first;
    double *prev_ref;      /* n x 2 */
    unsigned char *has_prev_ref;
    long *recent_ok;
    const long *actions_taken;
    float *obs;            /* n x n_feat */
    double *rewards;
    unsigned char *term, *trunc, *success;
} qt_arrays;

static double qt_clamp(double v, double lo, double hi) {
    double w = v > lo ? v : lo;
    return w < hi ? w : hi;
}

QT_EXPORT long qt_inputs(const qt_settings *s, const qt_arrays *b, const unsigned char *mask) {
    long i, j;
    for (i = 0; i < s->n_envs; i++) { /* np.clip(x, -1, 1) is min(max(x, -1), 1), NaN kept */
        if (mask != NULL && !mask[i]) continue;
        for (j = 0; j < 2; j++) {
            double x = b->actions[2 * i + j];
            if (!isfinite(x)) return -2 - i;
        }
    }
    for (i = 0; i < s->n_envs; i++) {
        double f1, f2;
        if (mask != NULL && !mask[i]) continue;
        for (j = 0; j < 2; j++) {
            double x = b->actions[2 * i + j];
            x = x < -1.0 ? -1.0 : x;
            b->a[2 * i + j] = x > 1.0 ? 1.0 : x;
            b->pa[2 * i + j] = b->prev_action[2 * i + j];
        }
        f1 = 0.5 * s->motor_max * (b->a[2 * i] + 1.0);
        f2 = 0.5 * s->motor_max * (b->a[2 * i + 1] + 1.0);
        b->thrusts[2 * i] = f1;
        b->thrusts[2 * i + 1] = f2;
        b->inputs[5 * i] = f1 + f2;
        b->inputs[5 * i + 1] = 0.5 * s->arm * (f1 - f2);
        if (b->has_gust[i]) {
            b->inputs[5 * i + 2] = b->dist[3 * i] + b->gust[2 * i];
            b->inputs[5 * i + 3] = b->dist[3 * i + 1] + b->gust[2 * i + 1];
        } else {
            b->inputs[5 * i + 2] = b->dist[3 * i];
            b->inputs[5 * i + 3] = b->dist[3 * i + 1];
        }
        b->inputs[5 * i + 4] = b->dist[3 * i + 2];
    }
    return -1;
}

QT_EXPORT void qt_finish(const qt_settings *s, const qt_arrays *b, const unsigned char *mask) {
    long i, k;
    for (i = 0; i < s->n_envs; i++) {
        const double *o = b->out + 6 * i, *a = b->a + 2 * i, *pa = b->pa + 2 * i;
        const double x = o[0], y = o[1], phi = o[2], vx = o[3], vy = o[4], omega = o[5];
        const double gx = b->goal[2 * i], gy = b->goal[2 * i + 1];
        const double rvx = b->ref_velocity[2 * i], rvy = b->ref_velocity[2 * i + 1], d = b->d[i];
        double ex, ey, oex, oey, f[15] = {0.0}, r, evx, evy, da0, da1;
        int terminated, truncated, ok;
        if (mask != NULL && !mask[i]) continue;
        /* Observer.record_action (a is clipped) and Observer.observe */
        b->prev_action[2 * i] = a[0];
        b->prev_action[2 * i + 1] = a[1];
        ex = gx - x;
        ey = gy - y;
        if (b->first[i]) {
            b->first[i] = 0;
        } else if (d < s->r_int) {
            b->integral[2 * i] = qt_clamp(b->integral[2 * i] + ex * s->dt, -s->i_lim, s->i_lim);
            b->integral[2 * i + 1] = qt_clamp(b->integral[2 * i + 1] + ey * s->dt, -s->i_lim, s->i_lim);
        }
        oex = ex;
        oey = ey;
        if (d > s->e_clip) {
            oex = ex * (s->e_clip / d);
            oey = ey * (s->e_clip / d);
        }
        f[0] = oex;
        f[1] = oey;
        f[2] = vx * s->v_scale;
        f[3] = vy * s->v_scale;
        f[4] = b->sin_phi[i];
        f[5] = b->cos_phi[i];
        f[6] = omega * s->w_scale;
        f[7] = b->integral[2 * i] / s->i_lim;
        f[8] = b->integral[2 * i + 1] / s->i_lim;
        f[9] = a[0];
        f[10] = a[1];
        if (s->tracking) {
            double ax = 0.0, ay = 0.0;
            if (b->has_prev_ref[i]) {
                ax = qt_clamp((rvx - b->prev_ref[2 * i]) / s->dt, -s->a_lim, s->a_lim);
                ay = qt_clamp((rvy - b->prev_ref[2 * i + 1]) / s->dt, -s->a_lim, s->a_lim);
            }
            b->prev_ref[2 * i] = rvx;
            b->prev_ref[2 * i + 1] = rvy;
            b->has_prev_ref[i] = 1;
            f[11] = rvx * s->v_scale;
            f[12] = rvy * s->v_scale;
            f[13] = ax * s->a_scale;
            f[14] = ay * s->a_scale;
        }
        for (k = 0; k < s->n_feat; k++) { /* float32, then np.clip(obs, -bound, bound) in float32 */
            float v = (float)f[k], lo = (float)-s->bound, hi = (float)s->bound;
            v = v > lo ? v : lo;
            b->obs[s->n_feat * i + k] = v < hi ? v : hi;
        }
        /* PlanarQuadrotorEnv.is_terminated; FMUEnv.end_step's truncation */
        terminated = fabs(x) > s->flight_box || fabs(y) > s->flight_box || fabs(phi) > s->max_tilt;
        truncated = !terminated && s->max_actions >= 0 && b->actions_taken[i] >= s->max_actions;
        /* PlanarQuadrotorEnv.step_reward */
        da0 = a[0] - pa[0];
        da1 = a[1] - pa[1];
        evx = vx - rvx;
        evy = vy - rvy;
        r = (s->w_alive - s->w_dist * d + s->w_precision * b->prec[i] - s->w_tilt * phi * phi - s->w_rate * omega * omega -
             s->w_vel * (evx * evx + evy * evy) - s->w_effort * (a[0] * a[0] + a[1] * a[1]) -
             s->w_smooth * (da0 * da0 + da1 * da1));
        if (s->w_overshoot != 0.0) {
            double vox = ex > 0 ? -evx : evx, voy = ey > 0 ? -evy : evy, ox, oy;
            ox = ex != 0.0 ? (vox > 0.0 ? vox : 0.0) : 0.0;
            oy = ey != 0.0 ? (voy > 0.0 ? voy : 0.0) : 0.0;
            r -= s->w_overshoot * (ox * ox + oy * oy);
        }
        if (terminated) r -= s->crash_penalty;
        ok = d < s->success_radius && fabs(phi) < s->success_tilt;
        b->recent_ok[i] = ok ? b->recent_ok[i] + 1 : 0;
        b->rewards[i] = r * s->reward_scale;
        b->term[i] = (unsigned char)terminated;
        b->trunc[i] = (unsigned char)truncated;
        b->success[i] = (unsigned char)(truncated && b->recent_ok[i] >= s->success_steps);
    }
}
