/*
 * The instance of a native quadcosim FMU, free of any FMI version's types: logging, refusing (the
 * instance fails, the first message is kept), creating and freeing, and the FMU state (get, set,
 * serialise with a checksum, refuse altered or invalid bytes). Shared by the plant's FMI 2.0 and
 * FMI 3.0 FMUs (through plant_core.h) and by the controllers' FMI 2.0 FMUs.
 *
 * Before including it, the includer has included qc_base.h, defined its qc_model (fields phase, time,
 * failed and fail_msg[QC_MSG_LEN] at least) and the macros QC_MODEL_IDENTIFIER, QC_GUID and
 * QC_STATE_MAGIC (8 characters); it defines qc_defaults (a model's values after instantiation and
 * reset) and qc_check_model (0 if a state holds only values the FMU accepts, else 1 and the reason).
 */
#ifndef QUADCOSIM_QC_INSTANCE_H
#define QUADCOSIM_QC_INSTANCE_H

#include "qc_base.h"

struct qc_instance;
/* Hands one finished message (plain text) to the host's logger. */
typedef void (*qc_emit_fn)(struct qc_instance *c, int status, const char *category, const char *message);
typedef void (*qc_fnptr)(void);

typedef struct qc_instance {
    qc_model m;
    char *name;
    int interface;             /* QC_CS or QC_ME */
    int fmi3;                  /* 1 in an FMI 3.0 FMU (the plant's knows the variable time) */
    qc_emit_fn emit;           /* NULL: no logger */
    qc_fnptr host_logger;      /* the host's callback, called by emit */
    void *env;
    int logging_on;
} qc_instance;

static void qc_defaults(qc_model *m);
static int qc_check_model(const qc_model *m, char *why, size_t n);

/* -------------------------------------------------------------------- logging */
static void qc_log(qc_instance *c, int status, const char *category, const char *fmt, ...) {
    char msg[QC_MSG_LEN];
    va_list ap;
    if (!c || !c->emit) return;
    if (status == QC_OK && !c->logging_on) return; /* errors are always reported */
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->emit(c, status, category, msg);
}

/* Refuse: log with status error, mark the instance failed (first message kept), return QC_ERROR. */
static int qc_error(qc_instance *c, const char *fmt, ...) {
    char msg[QC_MSG_LEN];
    va_list ap;
    memset(msg, 0, sizeof msg); /* fail_msg is part of the FMU state: no stack bytes after the text */
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    qc_log(c, QC_ERROR, "logStatusError", "%s", msg);
    if (!c->m.failed) {
        c->m.failed = 1;
        memcpy(c->m.fail_msg, msg, sizeof msg);
    }
    return QC_ERROR;
}

/* ------------------------------------------------------------------ instances */
/* A new instance (NULL if out of memory: logged through tmp, which holds the host's logger). */
static qc_instance *qc_new(qc_instance *tmp, const char *fn) {
    qc_instance *c = (qc_instance *)calloc(1, sizeof *c);
    if (c) c->name = (char *)malloc(strlen(tmp->name) + 1);
    if (!c || !c->name) {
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
    qc_defaults(&c->m);
    return c;
}

static void qc_free(qc_instance *c) {
    if (!c) return;
    free(c->name);
    free(c);
}

/* A call for a variable type this FMU has none of. */
static int qc_no_such(qc_instance *c, const char *fn, const char *type, size_t nvr, const unsigned int vr[]) {
    if (!c) return QC_ERROR;
    if (nvr == 0) return QC_OK;
    return qc_error(c, "%s: no %s variable has value reference %u", fn, type, vr ? vr[0] : 0u);
}

/* ----------------------------------------------------------------- FMU state */
static int qc_get_state(qc_instance *c, const char *fn, void **state) {
    if (!state) return qc_error(c, "%s: null pointer argument", fn);
    if (!*state) {
        *state = calloc(1, sizeof(qc_model));
        if (!*state) return qc_error(c, "%s: out of memory", fn);
    }
    memcpy(*state, &c->m, sizeof(qc_model));
    return QC_OK;
}

static int qc_set_state(qc_instance *c, const char *fn, const void *state) {
    char why[QC_MSG_LEN / 2];
    if (!state) return qc_error(c, "%s: null FMU state", fn);
    if (qc_check_model((const qc_model *)state, why, sizeof why))
        return qc_error(c, "%s: %s; state refused, the instance is unchanged", fn, why);
    memcpy(&c->m, state, sizeof(qc_model));
    return QC_OK;
}

static void qc_free_state(void **state) {
    if (state) {
        free(*state);
        *state = NULL;
    }
}

static int qc_serialized_size(qc_instance *c, const char *fn, size_t *size) {
    if (!size) return qc_error(c, "%s: null pointer argument", fn);
    *size = sizeof(qc_state_header) + sizeof(qc_model);
    return QC_OK;
}

static int qc_serialize(qc_instance *c, const char *fn, const void *state, unsigned char *out, size_t size) {
    qc_state_header h;
    if (!state || !out) return qc_error(c, "%s: null pointer argument", fn);
    if (size < sizeof h + sizeof(qc_model))
        return qc_error(c, "%s: buffer of %lu bytes is too small (%lu needed)", fn, (unsigned long)size,
                        (unsigned long)(sizeof h + sizeof(qc_model)));
    memset(&h, 0, sizeof h);
    memcpy(h.magic, QC_STATE_MAGIC, sizeof h.magic);
    strncpy(h.guid, QC_GUID, sizeof h.guid - 1);
    h.size = (unsigned int)sizeof(qc_model);
    h.checksum = qc_checksum((const unsigned char *)state, sizeof(qc_model));
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, state, sizeof(qc_model));
    return QC_OK;
}

static int qc_deserialize(qc_instance *c, const char *fn, const unsigned char *in, size_t size, void **state) {
    qc_state_header h;
    qc_model m;
    char why[QC_MSG_LEN / 2];
    if (!in || !state) return qc_error(c, "%s: null pointer argument", fn);
    if (size != sizeof h + sizeof(qc_model))
        return qc_error(c, "%s: %lu bytes is not a serialized %s state (%lu bytes)", fn, (unsigned long)size,
                        QC_MODEL_IDENTIFIER, (unsigned long)(sizeof h + sizeof(qc_model)));
    memcpy(&h, in, sizeof h);
    h.guid[sizeof h.guid - 1] = '\0';
    if (memcmp(h.magic, QC_STATE_MAGIC, sizeof h.magic) != 0 || strcmp(h.guid, QC_GUID) != 0 ||
        h.size != sizeof(qc_model))
        return qc_error(c, "%s: the bytes are not a state of this FMU (GUID %s)", fn, QC_GUID);
    if (qc_checksum(in + sizeof h, sizeof m) != h.checksum)
        return qc_error(c, "%s: checksum mismatch, the state bytes were altered or cut", fn);
    memcpy(&m, in + sizeof h, sizeof m);
    if (qc_check_model(&m, why, sizeof why)) return qc_error(c, "%s: %s; state refused", fn, why);
    if (!*state) {
        *state = calloc(1, sizeof(qc_model));
        if (!*state) return qc_error(c, "%s: out of memory", fn);
    }
    memcpy(*state, &m, sizeof m);
    return QC_OK;
}

#endif
