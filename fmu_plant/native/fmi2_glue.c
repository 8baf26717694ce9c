/*
 * Every FMI 2.0 function of a native quadcosim FMU (Co-Simulation, and Model Exchange where the model has
 * it), over qc_model.h: the model is the QC_MODEL its own C file defines, nothing here knows which.
 * The functions FMI 3.0 has alike are in qc_api.h, instances and the FMU state in qc_glue.c.
 */
#include "fmi2Functions.h"
#include "qc_model.h"

#define QC_PREFIX fmi2
#define QC_INSTANCE Component
#define QC_FMUSTATE FMUstate
#define QC_DESERIALIZE DeSerialize
#define QC_FLOAT Real
#define QC_GET_DERIVATIVES GetDerivatives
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
    if (fmuType == fmi2ModelExchange && !QC_MODEL.has_model_exchange) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: %s supports co-simulation only",
               QC_MODEL.identifier);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    tmp.interface = fmuType == fmi2ModelExchange ? QC_ME : QC_CS;
    if (!fmuGUID || strcmp(fmuGUID, QC_MODEL.guid) != 0) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: GUID %s does not match %s's %s",
               fmuGUID ? fmuGUID : "(null)", QC_MODEL.identifier, QC_MODEL.guid);
        return NULL;
    }
    return (fmi2Component)qcg_new(&tmp, "fmi2Instantiate");
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

fmi2Status fmi2SetupExperiment(fmi2Component instance, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    QC_INST;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    QC_RET(qcg_start(c, "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component instance) {
    QC_INST;
    c->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */
fmi2Status fmi2GetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    QC_INST;
    if (qcg_null(c, "fmi2GetReal", nvr, vr, value) != QC_OK) return fmi2Error;
    QC_RET(QC_MODEL.get_float64(c, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    QC_INST;
    if (qcg_null(c, "fmi2SetReal", nvr, vr, value) != QC_OK) return fmi2Error;
    QC_RET(QC_MODEL.set_float64(c, "fmi2SetReal", vr, nvr, value));
}

/* A get or set of a type: refused if the model has no such variables (hook NULL). */
#define QC_ACCESS(fn, type, hook, vr, nvr, value)                                        \
    do {                                                                                 \
        QC_INST;                                                                         \
        if (!QC_MODEL.hook) QC_RET(qcg_no_such(c, fn, type, nvr, vr));                    \
        if (qcg_null(c, fn, nvr, vr, value) != QC_OK) return fmi2Error;                   \
        QC_RET(QC_MODEL.hook(c, fn, vr, nvr, value));                                    \
    } while (0)

fmi2Status fmi2GetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    QC_ACCESS("fmi2GetInteger", "Integer", get_int32, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    QC_ACCESS("fmi2SetInteger", "Integer", set_int32, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    QC_ACCESS("fmi2GetBoolean", "Boolean", get_boolean, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    QC_ACCESS("fmi2SetBoolean", "Boolean", set_boolean, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    QC_ACCESS("fmi2GetString", "String", get_string, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    QC_ACCESS("fmi2SetString", "String", set_string, vr, nvr, value);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    QC_INST;
    if (!QC_MODEL.directional)
        QC_RET(qc_error(c, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)"));
    QC_RET(QC_MODEL.directional(c, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                                dvKnown, dvUnknown, 0));
}

/* ------------------------------------------------------------- co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    QC_RET(qc_error(c, "fmi2SetRealInputDerivatives: inputs are %s (canInterpolateInputs=false)",
                    QC_MODEL.inputs_held));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    QC_RET(qc_error(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)"));
}

fmi2Status fmi2DoStep(fmi2Component instance, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    QC_RET(qcg_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component instance) {
    QC_INST;
    QC_RET(qc_error(c, "fmi2CancelStep: fmi2DoStep is synchronous, there is nothing to cancel"));
}

fmi2Status fmi2GetStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Status *value) {
    QC_INST;
    if (!value) QC_RET(qc_error(c, "fmi2GetStatus: null pointer argument"));
    if (s == fmi2DoStepStatus) {
        *value = c->failed ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Real *value) {
    QC_INST;
    if (!value) QC_RET(qc_error(c, "fmi2GetRealStatus: null pointer argument"));
    if (s == fmi2LastSuccessfulTime) {
        *value = c->time;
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

/* ------------------------------------------------------------ model exchange */
fmi2Status fmi2NewDiscreteStates(fmi2Component instance, fmi2EventInfo *info) {
    QC_INST;
    if (!info) QC_RET(qc_error(c, "fmi2NewDiscreteStates: null pointer argument"));
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    QC_RET(qcg_me_check(c, "fmi2NewDiscreteStates", 1));
}
