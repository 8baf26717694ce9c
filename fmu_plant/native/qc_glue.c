/*
 * The FMI-version-free half of quadcosim's shared FMI glue (C99, libm only): logging, refusing (the
 * instance fails, its first message is kept), creating, resetting and freeing instances, the checks every
 * FMI call makes before it reaches the model (qc_model.h), and the FMU state: get, set, serialise with a
 * checksum, refuse altered or invalid bytes before the instance is touched. fmi2_glue.c and fmi3_glue.c
 * are the FMI 2.0 and FMI 3.0 functions over it; a model is one file defining QC_MODEL.
 */
#include "qc_model.h"

/* -------------------------------------------------------------------- text */
void qc_repr(double v, char *buf, size_t n) {
    int prec;
    if (isnan(v)) { snprintf(buf, n, "nan"); return; }
    if (isinf(v)) { snprintf(buf, n, v > 0 ? "inf" : "-inf"); return; }
    for (prec = 15; prec <= 17; prec++) {
        snprintf(buf, n, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) break;
    }
    if (!strpbrk(buf, ".,e")) strncat(buf, ".0", n - strlen(buf) - 1);
}

static const char *qc_v(const qc_instance *c) { return c->fmi3 ? "3" : "2"; }

/* -------------------------------------------------------------------- logging */
static void qc_vlog(qc_instance *c, int status, const char *category, const char *fmt, va_list ap) {
    char msg[QC_MSG_LEN];
    if (!c || !c->emit) return;
    if (status == QC_OK && !c->logging_on) return; /* errors are always reported */
    vsnprintf(msg, sizeof msg, fmt, ap);
    c->emit(c, status, category, msg);
}

void qc_log(qc_instance *c, int status, const char *category, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    qc_vlog(c, status, category, fmt, ap);
    va_end(ap);
}

int qc_error(qc_instance *c, const char *fmt, ...) {
    char msg[QC_MSG_LEN];
    va_list ap;
    memset(msg, 0, sizeof msg); /* fail_msg is part of the FMU state: no stack bytes after the text */
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    qc_log(c, QC_ERROR, "logStatusError", "%s", msg);
    if (!c->failed) {
        c->failed = 1;
        memcpy(c->fail_msg, msg, sizeof msg);
    }
    return QC_ERROR;
}

/* ------------------------------------------------------------------ instances */
void qcg_reset(qc_instance *c) {
    c->phase = PHASE_INSTANTIATED;
    c->failed = 0;
    c->time = 0.0;
    memset(c->fail_msg, 0, sizeof c->fail_msg);
    QC_MODEL.defaults(c->model);
}

/* A new instance (NULL if out of memory: logged through tmp, which holds the host's logger). */
qc_instance *qcg_new(qc_instance *tmp, const char *fn) {
    qc_instance *c = (qc_instance *)calloc(1, sizeof *c);
    if (c) c->name = (char *)malloc(strlen(tmp->name) + 1);
    if (c && c->name) c->model = calloc(1, QC_MODEL.model_size);
    if (!c || !c->name || !c->model) {
        if (c) free(c->name);
        free(c);
        qc_log(tmp, QC_ERROR, "logStatusError", "%s: out of memory", fn);
        return NULL;
    }
    strcpy(c->name, tmp->name);
    c->interface = tmp->interface;
    c->fmi3 = tmp->fmi3;
    c->emit = tmp->emit;
    c->host_logger = tmp->host_logger;
    c->env = tmp->env;
    c->logging_on = tmp->logging_on;
    qcg_reset(c);
    return c;
}

void qcg_free(qc_instance *c) {
    if (!c) return;
    free(c->model);
    free(c->name);
    free(c);
}

/* A call for a variable type this FMU has none of. */
int qcg_no_such(qc_instance *c, const char *fn, const char *type, size_t nvr, const unsigned int vr[]) {
    if (!c) return QC_ERROR;
    if (nvr == 0) return QC_OK;
    return qc_error(c, "%s: no %s variable has value reference %u", fn, type, vr ? vr[0] : 0u);
}

/* n values at a and b: both must be there */
int qcg_null(qc_instance *c, const char *fn, size_t n, const void *a, const void *b) {
    if (n && (!a || !b)) return qc_error(c, "%s: null pointer argument", fn);
    return QC_OK;
}

/* ------------------------------------------------------------- life cycle */
int qcg_start(qc_instance *c, const char *fn, double t0) {
    if (QC_MODEL.start && QC_MODEL.start(c, fn, t0) != QC_OK) return QC_ERROR;
    c->time = t0;
    return QC_OK;
}

int qcg_exit_initialization(qc_instance *c) {
    if (QC_MODEL.exit_initialization && QC_MODEL.exit_initialization(c) != QC_OK) return QC_ERROR;
    c->phase = PHASE_STEPPING;
    return QC_OK;
}

int qcg_do_step(qc_instance *c, const char *fn, double t, double h) {
    char a[48];
    if (c->interface != QC_CS) return qc_error(c, "%s: the instance was instantiated for Model Exchange", fn);
    if (c->failed) {
        qc_repr(t, a, sizeof a);
        qc_log(c, QC_ERROR, "logStatusError",
               "step refused at t = %s: %s (the instance stays failed until fmi%sReset or fmi%sSetFMU%state)", a,
               c->fail_msg, qc_v(c), qc_v(c), c->fmi3 ? "S" : "s");
        return QC_ERROR;
    }
    if (c->phase != PHASE_STEPPING) {
        qc_repr(t, a, sizeof a);
        return qc_error(c, "%s at t = %s called outside step mode (call fmi%sExitInitializationMode first)", fn, a,
                        qc_v(c));
    }
    if (QC_MODEL.do_step(c, fn, t, h) != QC_OK) return QC_ERROR;
    c->time = t + h;
    return QC_OK;
}

/* ------------------------------------------------------------ model exchange */
/* ME calls on a CS instance, a failed instance or before initialization are refused. */
int qcg_me_check(qc_instance *c, const char *fn, int need_init) {
    if (c->interface != QC_ME) return qc_error(c, "%s: the instance was instantiated for Co-Simulation", fn);
    if (c->failed) {
        qc_log(c, QC_ERROR, "logStatusError", "%s refused: %s (the instance stays failed until fmi%sReset or "
               "fmi%sSetFMU%state)", fn, c->fail_msg, qc_v(c), qc_v(c), c->fmi3 ? "S" : "s");
        return QC_ERROR;
    }
    if (need_init && c->phase != PHASE_STEPPING)
        return qc_error(c, "%s called outside event and continuous-time mode (call fmi%sExitInitializationMode "
                        "first)", fn, qc_v(c));
    return QC_OK;
}

int qcg_me_count(qc_instance *c, const char *fn, size_t n, size_t expected, const char *what) {
    if (n != expected)
        return qc_error(c, "%s: %s has %lu %s, not %lu", fn, QC_MODEL.identifier, (unsigned long)expected, what,
                        (unsigned long)n);
    return QC_OK;
}

/* ----------------------------------------------------------------- FMU state */
/* What an FMU state holds: the instance's common part, then the model's bytes. */
typedef struct {
    int phase;
    int failed;
    double time;
    char fail_msg[QC_MSG_LEN];
} qc_saved;

#define QC_STATE_BYTES (sizeof(qc_saved) + QC_MODEL.model_size)
#define QC_SAVED_MODEL(p) ((unsigned char *)(p) + sizeof(qc_saved))

/* A serialized state is this header followed by the state bytes. The checksum (32-bit FNV-1a of the state
 * bytes) refuses truncated or altered bytes; qc_check then refuses a well-formed state that holds values
 * the FMU would refuse (m = -1, a NaN state, ...), before the instance is touched. */
typedef struct {
    char magic[8];
    char guid[40];
    unsigned int size;
    unsigned int checksum;
} qc_state_header;

static unsigned int qc_checksum(const unsigned char *p, size_t n) {
    unsigned int h = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= 16777619u;
    }
    return h;
}

/* 0 if the state holds only values this FMU accepts; otherwise 1 with the reason in why. */
static int qc_check(const void *state, char *why, size_t n) {
    qc_saved s;
    char val[48];
    memcpy(&s, state, sizeof s);
    if (s.phase < 0 || s.phase > PHASE_TERMINATED || (s.failed != 0 && s.failed != 1) ||
        memchr(s.fail_msg, '\0', sizeof s.fail_msg) == NULL) {
        snprintf(why, n, "corrupt state (phase %d, failed %d)", s.phase, s.failed);
        return 1;
    }
    if (!isfinite(s.time)) {
        qc_repr(s.time, val, sizeof val);
        snprintf(why, n, "corrupt state (time %s)", val);
        return 1;
    }
    return QC_MODEL.check(QC_SAVED_MODEL(state), why, n);
}

int qcg_get_state(qc_instance *c, const char *fn, void **state) {
    qc_saved s;
    if (!state) return qc_error(c, "%s: null pointer argument", fn);
    if (!*state) {
        *state = calloc(1, QC_STATE_BYTES);
        if (!*state) return qc_error(c, "%s: out of memory", fn);
    }
    memset(&s, 0, sizeof s);
    s.phase = c->phase;
    s.failed = c->failed;
    s.time = c->time;
    memcpy(s.fail_msg, c->fail_msg, sizeof s.fail_msg);
    memcpy(*state, &s, sizeof s);
    memcpy(QC_SAVED_MODEL(*state), c->model, QC_MODEL.model_size);
    return QC_OK;
}

int qcg_set_state(qc_instance *c, const char *fn, const void *state) {
    char why[QC_MSG_LEN / 2];
    qc_saved s;
    if (!state) return qc_error(c, "%s: null FMU state", fn);
    if (qc_check(state, why, sizeof why))
        return qc_error(c, "%s: %s; state refused, the instance is unchanged", fn, why);
    memcpy(&s, state, sizeof s);
    c->phase = s.phase;
    c->failed = s.failed;
    c->time = s.time;
    memcpy(c->fail_msg, s.fail_msg, sizeof c->fail_msg);
    memcpy(c->model, QC_SAVED_MODEL(state), QC_MODEL.model_size);
    return QC_OK;
}

void qcg_free_state(void **state) {
    if (state) {
        free(*state);
        *state = NULL;
    }
}

int qcg_serialized_size(qc_instance *c, const char *fn, size_t *size) {
    if (!size) return qc_error(c, "%s: null pointer argument", fn);
    *size = sizeof(qc_state_header) + QC_STATE_BYTES;
    return QC_OK;
}

int qcg_serialize(qc_instance *c, const char *fn, const void *state, unsigned char *out, size_t size) {
    qc_state_header h;
    if (!state || !out) return qc_error(c, "%s: null pointer argument", fn);
    if (size < sizeof h + QC_STATE_BYTES)
        return qc_error(c, "%s: buffer of %lu bytes is too small (%lu needed)", fn, (unsigned long)size,
                        (unsigned long)(sizeof h + QC_STATE_BYTES));
    memset(&h, 0, sizeof h);
    memcpy(h.magic, QC_MODEL.state_magic, sizeof h.magic);
    strncpy(h.guid, QC_MODEL.guid, sizeof h.guid - 1);
    h.size = (unsigned int)QC_STATE_BYTES;
    h.checksum = qc_checksum((const unsigned char *)state, QC_STATE_BYTES);
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, state, QC_STATE_BYTES);
    return QC_OK;
}

int qcg_deserialize(qc_instance *c, const char *fn, const unsigned char *in, size_t size, void **state) {
    qc_state_header h;
    char why[QC_MSG_LEN / 2];
    void *tmp;
    if (!in || !state) return qc_error(c, "%s: null pointer argument", fn);
    if (size != sizeof h + QC_STATE_BYTES)
        return qc_error(c, "%s: %lu bytes is not a serialized %s state (%lu bytes)", fn, (unsigned long)size,
                        QC_MODEL.identifier, (unsigned long)(sizeof h + QC_STATE_BYTES));
    memcpy(&h, in, sizeof h);
    h.guid[sizeof h.guid - 1] = '\0';
    if (memcmp(h.magic, QC_MODEL.state_magic, sizeof h.magic) != 0 || strcmp(h.guid, QC_MODEL.guid) != 0 ||
        h.size != QC_STATE_BYTES)
        return qc_error(c, "%s: the bytes are not a state of this FMU (GUID %s)", fn, QC_MODEL.guid);
    if (qc_checksum(in + sizeof h, QC_STATE_BYTES) != h.checksum)
        return qc_error(c, "%s: checksum mismatch, the state bytes were altered or cut", fn);
    /* in + sizeof h may be unaligned for the model's doubles: check an aligned copy */
    tmp = malloc(QC_STATE_BYTES);
    if (!tmp) return qc_error(c, "%s: out of memory", fn);
    memcpy(tmp, in + sizeof h, QC_STATE_BYTES);
    if (qc_check(tmp, why, sizeof why)) {
        free(tmp);
        return qc_error(c, "%s: %s; state refused", fn, why);
    }
    if (*state) {
        memcpy(*state, tmp, QC_STATE_BYTES);
        free(tmp);
    } else {
        *state = tmp;
    }
    return QC_OK;
}
