/*
 * The FMI 2.0 functions that the three native FMI 2.0 FMUs implement alike: the plant's
 * (planar_quadrotor.c) and the controllers' (controllers/native/pd_controller.c, policy_controller.c).
 * Instantiation (the includer defines qc_interface2: which fmuType it takes), types platform,
 * initialization mode, the Integer and Boolean calls (there are no such variables), output derivatives
 * (none), cancel step and the status queries; with qc_api.h, also the version, debug logging, free,
 * terminate, reset and the FMU state functions. Included after qc_instance.h (or plant_core.h).
 */
#ifndef QUADCOSIM_FMI2_COMMON_H
#define QUADCOSIM_FMI2_COMMON_H

#include "fmi2Functions.h"

#define QC_PREFIX fmi2
#define QC_INSTANCE Component
#define QC_FMUSTATE FMUstate
#define QC_DESERIALIZE DeSerialize
#include "qc_api.h"

/* The logger's message is a printf format: write '%' as "%%". */
static void qc_escape(const char *src, char *dst, size_t n) {
    size_t j = 0;
    for (; *src && j + 2 < n; src++) {
        if (*src == '%') dst[j++] = '%';
        dst[j++] = *src;
    }
    dst[j] = '\0';
}

static void qc_emit2(qc_instance *c, int status, const char *category, const char *message) {
    char esc[2 * QC_MSG_LEN];
    qc_escape(message, esc, sizeof esc);
    ((fmi2CallbackLogger)c->host_logger)(c->env, c->name ? c->name : "", (fmi2Status)status, category, esc);
}

/* ------------------------------------------------------------------ instances */
/* The includer's answer to fmuType: QC_OK with tmp->interface set, or the refusal logged through tmp. */
static int qc_interface2(qc_instance *tmp, fmi2Type fmuType);

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    qc_instance tmp; /* the host's name, logger and logging flag, for the messages of fmi2Instantiate */
    (void)fmuResourceLocation;
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    tmp.name = (char *)(instanceName ? instanceName : "");
    tmp.host_logger = (functions && functions->logger) ? (qc_fnptr)functions->logger : NULL;
    tmp.emit = tmp.host_logger ? qc_emit2 : NULL;
    tmp.env = functions ? functions->componentEnvironment : NULL;
    tmp.logging_on = loggingOn ? 1 : 0;
    if (qc_interface2(&tmp, fmuType) != QC_OK) return NULL;
    if (!fmuGUID || strcmp(fmuGUID, QC_GUID) != 0) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: GUID %s does not match %s's %s",
               fmuGUID ? fmuGUID : "(null)", QC_MODEL_IDENTIFIER, QC_GUID);
        return NULL;
    }
    return (fmi2Component)qc_new(&tmp, "fmi2Instantiate");
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

fmi2Status fmi2EnterInitializationMode(fmi2Component instance) {
    QC_INST;
    c->m.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */
fmi2Status fmi2GetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)instance, "fmi2GetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2SetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)instance, "fmi2SetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2GetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)instance, "fmi2GetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)instance, "fmi2SetBoolean", "Boolean", nvr, vr);
}

/* ------------------------------------------------------------- co-simulation */
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)qc_error(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2CancelStep(fmi2Component instance) {
    QC_INST;
    return (fmi2Status)qc_error(c, "fmi2CancelStep: fmi2DoStep is synchronous, there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Status *value) {
    QC_INST;
    if (!value) return (fmi2Status)qc_error(c, "fmi2GetStatus: null pointer argument");
    if (s == fmi2DoStepStatus) {
        *value = c->m.failed ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Real *value) {
    QC_INST;
    if (!value) return (fmi2Status)qc_error(c, "fmi2GetRealStatus: null pointer argument");
    if (s == fmi2LastSuccessfulTime) {
        *value = c->m.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return instance ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Boolean *value) {
    QC_INST;
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component instance, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return instance ? fmi2Discard : fmi2Error;
}

#endif
