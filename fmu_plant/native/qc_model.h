/*
 * The contract between quadcosim's shared FMI glue and a model, in the way of the Modelica Reference-FMUs:
 * the glue (qc_glue.c: instances, logging, FMU state; fmi2_glue.c: every FMI 2.0 function; fmi3_glue.c:
 * every FMI 3.0 function) is compiled unchanged into every native FMU, and a model is one C file that
 * defines its own state (qc_model, private to that file) and the one table the glue declares here:
 *
 *     const qc_model_def QC_MODEL = { "Identifier", QC_GUID, "MAGIC8CH", sizeof(qc_model), ... };
 *
 * The glue keeps what every model has (the life-cycle phase, the time, the failure flag and its first
 * message) in the instance and the model's bytes beside it (c->model); the FMU state is both. It checks the
 * FMI arguments (null pointers, phases, a failed instance, array sizes) before it calls the model, so a
 * model function sees valid pointers. A hook left NULL is a feature the model does not have: the glue
 * refuses the call with a log message (a variable type it has none of, directional derivatives, ...).
 *
 * Include order, no cycle: qc_base.h <- qc_model.h <- {qc_glue.c, fmi2_glue.c, fmi3_glue.c, the model}.
 * Compiled with -fvisibility=hidden: only the FMI functions (FMI2_Export / FMI3_Export) leave the binary.
 */
#ifndef QUADCOSIM_QC_MODEL_H
#define QUADCOSIM_QC_MODEL_H

#include "qc_base.h"

typedef void (*qc_fnptr)(void);
struct qc_instance;
/* Hands one finished message (plain text) to the host's logger. */
typedef void (*qc_emit_fn)(struct qc_instance *c, int status, const char *category, const char *message);

typedef struct qc_instance {
    /* what every model has; part of the FMU state */
    int phase;                 /* PHASE_* */
    int failed;                /* set by any refused value or failed step; cleared by reset */
    double time;               /* last communication point reached (CS) or the time set (ME) */
    char fail_msg[QC_MSG_LEN]; /* the first refusal, zero-filled after its text */
    /* the model's own state (QC_MODEL.model_size bytes); part of the FMU state */
    void *model;
    /* the host's */
    char *name;
    int interface; /* QC_CS or QC_ME */
    int fmi3;      /* 1 in an FMI 3.0 FMU */
    qc_emit_fn emit;
    qc_fnptr host_logger;
    void *env;
    int logging_on;
} qc_instance;

typedef int (*qc_get_f64_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, double v[]);
typedef int (*qc_set_f64_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const double v[]);
typedef int (*qc_get_int_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, int v[]);
typedef int (*qc_set_int_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const int v[]);
typedef int (*qc_get_str_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n, const char *v[]);
typedef int (*qc_set_str_fn)(qc_instance *c, const char *fn, const unsigned int vr[], size_t n,
                             const char *const v[]);

/* What a model is: names, sizes and the functions the glue calls (NULL: not provided). Every int-returning
 * hook returns QC_OK, or QC_ERROR after qc_error (the instance fails with the message). */
typedef struct {
    const char *identifier;    /* the modelIdentifier (messages, file names) */
    const char *guid;          /* the GUID (FMI 2.0) / instantiation token (FMI 3.0) */
    const char *state_magic;   /* 8 characters at the start of a serialized state */
    size_t model_size;         /* sizeof the model's qc_model */
    int has_model_exchange;    /* 1: the ME functions work (nx continuous states), 0: Co-Simulation only */
    size_t nx;
    const char *inputs_held;   /* why input derivatives are refused: "held over each step", "sampled" */

    void (*defaults)(void *model);                                 /* after instantiation and reset */
    int (*check)(const void *model, char *why, size_t n);          /* 0 if a state holds valid values */
    int (*start)(qc_instance *c, const char *fn, double t0);       /* start time (before c->time = t0) */
    int (*exit_initialization)(qc_instance *c);                    /* before phase = stepping */
    int (*do_step)(qc_instance *c, const char *fn, double t, double h); /* c->time = t + h after QC_OK */

    qc_get_f64_fn get_float64;
    qc_set_f64_fn set_float64;
    qc_get_int_fn get_int32;
    qc_set_int_fn set_int32;
    qc_get_int_fn get_boolean;
    qc_set_int_fn set_boolean;
    qc_get_str_fn get_string;
    qc_set_str_fn set_string;

    /* Model Exchange (has_model_exchange): the glue checks the interface, phase and sizes */
    int (*set_states)(qc_instance *c, const char *fn, const double x[]);
    void (*get_states)(const qc_instance *c, double x[]);
    int (*get_derivatives)(qc_instance *c, const char *fn, double dx[]);
    /* directional (adjoint = 0) and adjoint (adjoint = 1) derivatives */
    int (*directional)(qc_instance *c, const char *fn, const unsigned int unknowns[], size_t nu,
                       const unsigned int knowns[], size_t nk, const double seed[], double out[], int adjoint);
} qc_model_def;

/* The model file defines it. */
extern const qc_model_def QC_MODEL;

/* ------------------------------------------------- the glue's services to models (qc_glue.c) */
/* Log (status QC_OK only when logging is on; errors always). */
void qc_log(qc_instance *c, int status, const char *category, const char *fmt, ...);
/* Refuse: log with status error, mark the instance failed (first message kept), return QC_ERROR. */
int qc_error(qc_instance *c, const char *fmt, ...);
/* Shortest round-trip text of a double, like Python's repr (-1.0, 0.18, nan, inf). */
void qc_repr(double v, char *buf, size_t n);

/* -------------------------------------------- used by fmi2_glue.c and fmi3_glue.c (qc_glue.c) */
qc_instance *qcg_new(qc_instance *tmp, const char *fn);
void qcg_free(qc_instance *c);
void qcg_reset(qc_instance *c);
int qcg_no_such(qc_instance *c, const char *fn, const char *type, size_t nvr, const unsigned int vr[]);
int qcg_null(qc_instance *c, const char *fn, size_t n, const void *a, const void *b);
int qcg_start(qc_instance *c, const char *fn, double t0);
int qcg_exit_initialization(qc_instance *c);
int qcg_do_step(qc_instance *c, const char *fn, double t, double h);
int qcg_me_check(qc_instance *c, const char *fn, int need_init);
int qcg_me_count(qc_instance *c, const char *fn, size_t n, size_t expected, const char *what);
int qcg_get_state(qc_instance *c, const char *fn, void **state);
int qcg_set_state(qc_instance *c, const char *fn, const void *state);
void qcg_free_state(void **state);
int qcg_serialized_size(qc_instance *c, const char *fn, size_t *size);
int qcg_serialize(qc_instance *c, const char *fn, const void *state, unsigned char *out, size_t size);
int qcg_deserialize(qc_instance *c, const char *fn, const unsigned char *in, size_t size, void **state);

#endif
