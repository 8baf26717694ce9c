/*
 * Planar quadrotor: native FMI 2.0 FMU, Co-Simulation and Model Exchange (C99, libm only).
 *
 * This file is only the FMI 2.0 API over plant_core.h (the model, its fixed-step integrators, value
 * checks, FMU state and directional derivatives, shared with the FMI 3.0 FMU planar_quadrotor_fmi3.c).
 * Co-Simulation: fmi2DoStep integrates with the integrator chosen by the parameter integrator, bit-identical
 * to the pythonfmu FMU. Model Exchange: the host integrates der(x) = qc_rhs (no events, no event
 * indicators). fmi2GetDirectionalDerivative in both comes from the generated Jacobians.
 */
#include "fmi2Functions.h"
#include "plant_core.h"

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

/* Every call on a null instance is an error (there is nobody to log to). */
#define QC_CHECK(c) \
    do { \
        if (!(c)) return fmi2Error; \
    } while (0)
#define QC_INST qc_instance *c = (qc_instance *)comp; QC_CHECK(c)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    QC_INST;
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    qc_instance tmp;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    tmp.name = (char *)(instanceName ? instanceName : "");
    tmp.host_logger = (functions && functions->logger) ? (qc_fnptr)functions->logger : NULL;
    tmp.emit = tmp.host_logger ? qc_emit2 : NULL;
    tmp.env = functions ? functions->componentEnvironment : NULL;
    tmp.logging_on = loggingOn ? 1 : 0;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    tmp.interface = fmuType == fmi2ModelExchange ? QC_ME : QC_CS;
    if (!fmuGUID || strcmp(fmuGUID, QC_GUID) != 0) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: GUID %s does not match %s's %s",
               fmuGUID ? fmuGUID : "(null)", QC_MODEL_IDENTIFIER, QC_GUID);
        return NULL;
    }
    return (fmi2Component)qc_new(&tmp, "fmi2Instantiate");
}

void fmi2FreeInstance(fmi2Component comp) { qc_free((qc_instance *)comp); }

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    QC_INST;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    c->m.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    QC_INST;
    c->m.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    QC_INST;
    qc_exit_initialization(c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    QC_INST;
    c->m.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    QC_INST;
    qc_defaults(&c->m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    QC_INST;
    return (fmi2Status)qc_get_reals(c, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    QC_INST;
    return (fmi2Status)qc_set_reals(c, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)comp, "fmi2GetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)comp, "fmi2SetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)comp, "fmi2GetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    return (fmi2Status)qc_no_such((qc_instance *)comp, "fmi2SetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    QC_INST;
    return (fmi2Status)qc_get_strings(c, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    QC_INST;
    return (fmi2Status)qc_set_strings(c, "fmi2SetString", vr, nvr, value);
}

/* ----------------------------------------------------------------- FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    QC_INST;
    return (fmi2Status)qc_get_state(c, "fmi2GetFMUstate", state);
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    QC_INST;
    return (fmi2Status)qc_set_state(c, "fmi2SetFMUstate", state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    QC_INST;
    qc_free_state(state);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    QC_INST;
    (void)state;
    return (fmi2Status)qc_serialized_size(c, "fmi2SerializedFMUstateSize", size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte serializedState[],
                                 size_t size) {
    QC_INST;
    return (fmi2Status)qc_serialize(c, "fmi2SerializeFMUstate", state, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state) {
    QC_INST;
    return (fmi2Status)qc_deserialize(c, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                      state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    QC_INST;
    return (fmi2Status)qc_dir_deriv(c, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref,
                                    nKnown, dvKnown, dvUnknown, 0);
}

/* ------------------------------------------------------------- co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)qc_error(c, "fmi2SetRealInputDerivatives: inputs are held over each step "
                                "(canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)qc_error(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)qc_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    QC_INST;
    return (fmi2Status)qc_error(c, "fmi2CancelStep: fmi2DoStep is synchronous, there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    QC_INST;
    if (!value) return (fmi2Status)qc_error(c, "fmi2GetStatus: null pointer argument");
    if (s == fmi2DoStepStatus) {
        *value = c->m.failed ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    QC_INST;
    if (!value) return (fmi2Status)qc_error(c, "fmi2GetRealStatus: null pointer argument");
    if (s == fmi2LastSuccessfulTime) {
        *value = c->m.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return comp ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    QC_INST;
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return comp ? fmi2Discard : fmi2Error;
}

/* ------------------------------------------------------------ model exchange */
fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    QC_INST;
    return (fmi2Status)qc_me_check(c, "fmi2EnterEventMode", 1);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    QC_INST;
    if (!info) return (fmi2Status)qc_error(c, "fmi2NewDiscreteStates: null pointer argument");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return (fmi2Status)qc_me_check(c, "fmi2NewDiscreteStates", 1);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    QC_INST;
    return (fmi2Status)qc_me_check(c, "fmi2EnterContinuousTimeMode", 1);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return (fmi2Status)qc_error(c, "fmi2CompletedIntegratorStep: null pointer argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return (fmi2Status)qc_me_check(c, "fmi2CompletedIntegratorStep", 1);
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    QC_INST;
    return (fmi2Status)qc_set_time(c, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    QC_INST;
    return (fmi2Status)qc_set_states(c, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    QC_INST;
    return (fmi2Status)qc_get_derivatives(c, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    QC_INST;
    (void)eventIndicators;
    return (fmi2Status)qc_event_indicators(c, "fmi2GetEventIndicators", ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    QC_INST;
    return (fmi2Status)qc_get_states(c, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx) {
    QC_INST;
    return (fmi2Status)qc_get_nominals(c, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}
