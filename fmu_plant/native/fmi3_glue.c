/*
 * Every FMI 3.0 function of a native quadcosim FMU (Co-Simulation, and Model Exchange where the model has
 * it), over qc_model.h: the model is the QC_MODEL its own C file defines, nothing here knows which.
 * Float64, Int32, Boolean and String variables as the model provides them (every other type is refused);
 * no events inside the FMI interface, no clocks: event mode is entered and left at once, scheduled
 * execution is not offered. The functions FMI 2.0 has alike are in qc_api.h, instances and the FMU state
 * in qc_glue.c.
 */
#include "fmi3Functions.h"
#include "qc_model.h"

#define QC_PREFIX fmi3
#define QC_INSTANCE Instance
#define QC_FMUSTATE FMUState
#define QC_DESERIALIZE Deserialize
#define QC_FLOAT Float64
#define QC_GET_DERIVATIVES GetContinuousStateDerivatives
#include "qc_api.h"

static void qc_emit3(qc_instance *c, int status, const char *category, const char *message) {
    ((fmi3LogMessageCallback)c->host_logger)(c->env, (fmi3Status)status, category, message);
}

#define QC_NULL(p, fn) \
    do { \
        if (!(p)) return (fmi3Status)qc_error(c, "%s: null pointer argument", fn); \
    } while (0)

/* tmp: the host's name, logger and logging flag, for the messages of the instantiate functions. */
static void qc_host3(qc_instance *tmp, fmi3String instanceName, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                     fmi3LogMessageCallback logMessage) {
    memset(tmp, 0, sizeof *tmp);
    tmp->name = (char *)(instanceName ? instanceName : "");
    tmp->host_logger = logMessage ? (qc_fnptr)logMessage : NULL;
    tmp->emit = logMessage ? qc_emit3 : NULL;
    tmp->env = env;
    tmp->logging_on = loggingOn ? 1 : 0;
    tmp->fmi3 = 1;
}

static fmi3Instance qc_instantiate3(const char *fn, int interface, fmi3String instanceName,
                                    fmi3String instantiationToken, fmi3Boolean loggingOn,
                                    fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage) {
    qc_instance tmp;
    qc_host3(&tmp, instanceName, loggingOn, env, logMessage);
    tmp.interface = interface;
    if (!instantiationToken || strcmp(instantiationToken, QC_MODEL.guid) != 0) {
        qc_log(&tmp, QC_ERROR, "logStatusError", "%s: instantiation token %s does not match %s's %s", fn,
               instantiationToken ? instantiationToken : "(null)", QC_MODEL.identifier, QC_MODEL.guid);
        return NULL;
    }
    return (fmi3Instance)qcg_new(&tmp, fn);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    qc_instance tmp;
    (void)resourcePath;
    (void)visible;
    if (!QC_MODEL.has_model_exchange) {
        qc_host3(&tmp, instanceName, loggingOn, instanceEnvironment, logMessage);
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi3InstantiateModelExchange: %s supports co-simulation only",
               QC_MODEL.identifier);
        return NULL;
    }
    return qc_instantiate3("fmi3InstantiateModelExchange", QC_ME, instanceName, instantiationToken, loggingOn,
                           instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    qc_instance tmp;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed || nRequiredIntermediateVariables) {
        qc_host3(&tmp, instanceName, loggingOn, instanceEnvironment, logMessage);
        qc_log(&tmp, QC_ERROR, "logStatusError", "fmi3InstantiateCoSimulation: %s has no event mode and no "
               "intermediate variables (hasEventMode=false)", QC_MODEL.identifier);
        return NULL;
    }
    return qc_instantiate3("fmi3InstantiateCoSimulation", QC_CS, instanceName, instantiationToken, loggingOn,
                           instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)instanceEnvironment; (void)logMessage; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: not provided (Co-Simulation and Model Exchange only)");
    return NULL;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    QC_INST;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (qcg_start(c, "fmi3EnterInitializationMode", startTime) != QC_OK) return fmi3Error;
    c->phase = PHASE_INITIALIZATION;
    return fmi3OK;
}

/* ------------------------------------------------------------------ variables */
static int qc_n_values(qc_instance *c, const char *fn, size_t nvr, size_t nValues) {
    if (nValues != nvr)
        return qc_error(c, "%s: %lu values for %lu value references (every variable is a scalar)", fn,
                        (unsigned long)nValues, (unsigned long)nvr);
    return QC_OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    QC_INST;
    if (qc_n_values(c, "fmi3GetFloat64", nvr, nValues) != QC_OK) return fmi3Error;
    if (qcg_null(c, "fmi3GetFloat64", nvr, vr, values) != QC_OK) return fmi3Error;
    return (fmi3Status)QC_MODEL.get_float64(c, "fmi3GetFloat64", vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    QC_INST;
    if (qc_n_values(c, "fmi3SetFloat64", nvr, nValues) != QC_OK) return fmi3Error;
    if (qcg_null(c, "fmi3SetFloat64", nvr, vr, values) != QC_OK) return fmi3Error;
    return (fmi3Status)QC_MODEL.set_float64(c, "fmi3SetFloat64", vr, nvr, values);
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    QC_INST;
    if (!QC_MODEL.get_string) return (fmi3Status)qcg_no_such(c, "fmi3GetString", "String", nvr, vr);
    if (qc_n_values(c, "fmi3GetString", nvr, nValues) != QC_OK) return fmi3Error;
    if (qcg_null(c, "fmi3GetString", nvr, vr, values) != QC_OK) return fmi3Error;
    return (fmi3Status)QC_MODEL.get_string(c, "fmi3GetString", vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    QC_INST;
    if (!QC_MODEL.set_string) return (fmi3Status)qcg_no_such(c, "fmi3SetString", "String", nvr, vr);
    if (qc_n_values(c, "fmi3SetString", nvr, nValues) != QC_OK) return fmi3Error;
    if (qcg_null(c, "fmi3SetString", nvr, vr, values) != QC_OK) return fmi3Error;
    return (fmi3Status)QC_MODEL.set_string(c, "fmi3SetString", vr, nvr, values);
}

/* The variable types this FMU has none of. */
#define QC_NO_GET(T, CT)                                                                                  \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CT values[],  \
                          size_t nValues) {                                                              \
        (void)values; (void)nValues;                                                                     \
        return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3Get" #T, #T, nvr, vr);                \
    }                                                                                                    \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                          const CT values[], size_t nValues) {                                           \
        (void)values; (void)nValues;                                                                     \
        return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3Set" #T, #T, nvr, vr);                \
    }
QC_NO_GET(Float32, fmi3Float32)
QC_NO_GET(Int8, fmi3Int8)
QC_NO_GET(UInt8, fmi3UInt8)
QC_NO_GET(Int16, fmi3Int16)
QC_NO_GET(UInt16, fmi3UInt16)
QC_NO_GET(UInt32, fmi3UInt32)
QC_NO_GET(Int64, fmi3Int64)
QC_NO_GET(UInt64, fmi3UInt64)

/* Int32 and Boolean: one value at a time through the model's int (fmi3Boolean is a C bool). */
#define QC_INT_ACCESS(T, CT, type, get, set)                                                              \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CT values[],  \
                          size_t nValues) {                                                              \
        size_t i;                                                                                        \
        int v;                                                                                           \
        QC_INST;                                                                                         \
        if (!QC_MODEL.get) return (fmi3Status)qcg_no_such(c, "fmi3Get" #T, type, nvr, vr);                \
        if (qc_n_values(c, "fmi3Get" #T, nvr, nValues) != QC_OK) return fmi3Error;                      \
        if (qcg_null(c, "fmi3Get" #T, nvr, vr, values) != QC_OK) return fmi3Error;                       \
        for (i = 0; i < nvr; i++) {                                                                      \
            if (QC_MODEL.get(c, "fmi3Get" #T, &vr[i], 1, &v) != QC_OK) return fmi3Error;                 \
            values[i] = (CT)v;                                                                           \
        }                                                                                                \
        return fmi3OK;                                                                                   \
    }                                                                                                    \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                          const CT values[], size_t nValues) {                                           \
        size_t i;                                                                                        \
        int v, status = QC_OK;                                                                           \
        QC_INST;                                                                                         \
        if (!QC_MODEL.set) return (fmi3Status)qcg_no_such(c, "fmi3Set" #T, type, nvr, vr);                \
        if (qc_n_values(c, "fmi3Set" #T, nvr, nValues) != QC_OK) return fmi3Error;                      \
        if (qcg_null(c, "fmi3Set" #T, nvr, vr, values) != QC_OK) return fmi3Error;                       \
        for (i = 0; i < nvr; i++) {                                                                      \
            v = (int)values[i];                                                                          \
            if (QC_MODEL.set(c, "fmi3Set" #T, &vr[i], 1, &v) != QC_OK) status = QC_ERROR;                \
        }                                                                                                \
        return (fmi3Status)status;                                                                       \
    }
QC_INT_ACCESS(Int32, fmi3Int32, "Int32", get_int32, set_int32)
QC_INT_ACCESS(Boolean, fmi3Boolean, "Boolean", get_boolean, set_boolean)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetBinary", "Binary", nvr, vr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetBinary", "Binary", nvr, vr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetClock", "Clock", nvr, vr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetClock", "Clock", nvr, vr);
}

/* The dependencies are in the modelDescription (ModelStructure); not offered at run time. */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    QC_INST;
    (void)valueReference; (void)nDependencies;
    return (fmi3Status)qc_error(c, "fmi3GetNumberOfVariableDependencies: not provided (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    QC_INST;
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return (fmi3Status)qc_error(c, "fmi3GetVariableDependencies: not provided (see ModelStructure)");
}

/* ------------------------------------------------------- directional derivatives */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    QC_INST;
    if (!QC_MODEL.directional)
        return (fmi3Status)qc_error(c, "fmi3GetDirectionalDerivative: not provided "
                                    "(providesDirectionalDerivatives=false)");
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return (fmi3Status)qc_error(c, "fmi3GetDirectionalDerivative: nSeed must be nKnowns and nSensitivity "
                                    "nUnknowns (scalar variables)");
    return (fmi3Status)QC_MODEL.directional(c, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                                    sensitivity, 0);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    QC_INST;
    if (!QC_MODEL.directional)
        return (fmi3Status)qc_error(c, "fmi3GetAdjointDerivative: not provided (providesAdjointDerivatives=false)");
    if (nSeed != nUnknowns || nSensitivity != nKnowns)
        return (fmi3Status)qc_error(c, "fmi3GetAdjointDerivative: nSeed must be nUnknowns and nSensitivity "
                                    "nKnowns (scalar variables)");
    return (fmi3Status)QC_MODEL.directional(c, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                                    sensitivity, 1);
}

/* ------------------------------------------------ configuration mode and clocks */
#define QC_NOT_PROVIDED(fn, what) return (fmi3Status)qc_error(c, fn ": not provided (" what ")")

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    QC_INST;
    QC_NOT_PROVIDED("fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    QC_INST;
    QC_NOT_PROVIDED("fmi3ExitConfigurationMode", "no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)intervals; (void)qualifiers;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetIntervalDecimal", "Clock", nvr, vr);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters; (void)resolutions; (void)qualifiers;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetIntervalFraction", "Clock", nvr, vr);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)shifts;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetShiftDecimal", "Clock", nvr, vr);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3GetShiftFraction", "Clock", nvr, vr);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)intervals;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetIntervalDecimal", "Clock", nvr, vr);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetIntervalFraction", "Clock", nvr, vr);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)shifts;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetShiftDecimal", "Clock", nvr, vr);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters; (void)resolutions;
    return (fmi3Status)qcg_no_such((qc_instance *)instance, "fmi3SetShiftFraction", "Clock", nvr, vr);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    QC_INST;
    return fmi3OK; /* there are no discrete states */
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    QC_INST;
    QC_NULL(discreteStatesNeedUpdate && terminateSimulation && nominalsOfContinuousStatesChanged &&
            valuesOfContinuousStatesChanged && nextEventTimeDefined && nextEventTime, "fmi3UpdateDiscreteStates");
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return (fmi3Status)qcg_me_check(c, "fmi3UpdateDiscreteStates", 1);
}

/* ------------------------------------------------------------ model exchange */
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    QC_INST;
    QC_NULL(nEventIndicators, "fmi3GetNumberOfEventIndicators");
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    QC_INST;
    QC_NULL(nContinuousStates, "fmi3GetNumberOfContinuousStates");
    *nContinuousStates = QC_MODEL.nx;
    return fmi3OK;
}

/* ------------------------------------------------------------- co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    QC_INST;
    QC_NOT_PROVIDED("fmi3EnterStepMode", "hasEventMode=false: the FMU is in step mode after initialization");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    QC_INST;
    (void)vr; (void)orders; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    QC_NOT_PROVIDED("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    int st;
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    QC_NULL(eventHandlingNeeded && terminateSimulation && earlyReturn && lastSuccessfulTime, "fmi3DoStep");
    st = qcg_do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->time;
    return (fmi3Status)st;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    QC_INST;
    (void)clockReference; (void)activationTime;
    QC_NOT_PROVIDED("fmi3ActivateModelPartition", "no scheduled execution");
}
