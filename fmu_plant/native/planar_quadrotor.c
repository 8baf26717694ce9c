/*
 * Planar quadrotor: native FMI 2.0 FMU, Co-Simulation and Model Exchange (C99, libm only).
 *
 * This file is only the FMI 2.0 API over plant_core.h (the model, its fixed-step integrators, value
 * checks, FMU state and directional derivatives, shared with the FMI 3.0 FMU planar_quadrotor_fmi3.c).
 * Co-Simulation: fmi2DoStep integrates with the integrator chosen by the parameter integrator, bit-identical
 * to the pythonfmu FMU. Model Exchange: the host integrates der(x) = qc_rhs (no events, no event
 * indicators). fmi2GetDirectionalDerivative in both comes from the generated Jacobians. The functions
 * every native FMI 2.0 FMU has alike are in fmi2_common.h, those the FMI 3.0 FMU has alike in plant_api.h.
 */
#include "plant_core.h"
#include "fmi2_common.h"

#define QC_FLOAT Real
#define QC_GET_DERIVATIVES GetDerivatives
#include "plant_api.h"

/* Co-Simulation and Model Exchange */
static int qc_interface2(qc_instance *tmp, fmi2Type fmuType) {
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        qc_log(tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return QC_ERROR;
    }
    tmp->interface = fmuType == fmi2ModelExchange ? QC_ME : QC_CS;
    return QC_OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component instance, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    QC_INST;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    c->m.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    QC_INST;
    return (fmi2Status)qc_get_reals(c, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    QC_INST;
    return (fmi2Status)qc_set_reals(c, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    QC_INST;
    return (fmi2Status)qc_get_strings(c, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    QC_INST;
    return (fmi2Status)qc_set_strings(c, "fmi2SetString", vr, nvr, value);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    QC_INST;
    return (fmi2Status)qc_dir_deriv(c, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref,
                                    nKnown, dvKnown, dvUnknown, 0);
}

/* ------------------------------------------------------------- co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)qc_error(c, "fmi2SetRealInputDerivatives: inputs are held over each step "
                                "(canInterpolateInputs=false)");
}

fmi2Status fmi2DoStep(fmi2Component instance, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)qc_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

/* ------------------------------------------------------------ model exchange */
fmi2Status fmi2NewDiscreteStates(fmi2Component instance, fmi2EventInfo *info) {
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
