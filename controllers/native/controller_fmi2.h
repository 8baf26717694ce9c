/*
 * The FMI 2.0 functions the two sampled controller FMUs (pd_controller.c, policy_controller.c) implement
 * alike: instantiation for co-simulation only, the start time t0, the Real variables, the refused
 * derivatives, and fmi2DoStep's sampling. The law runs in fmi2DoStep at the instants
 * t0 + j * sample_period (j the sample counter) from the inputs set before the step; the outputs are held
 * in between. A communication point within QC_TIME_REL_TOL * sample_period of the next instant is that
 * instant (float-accumulated time); a step that starts after it or would end beyond it is fmi2Error with
 * a log message, never a silent freeze.
 *
 * Included after fmi2_common.h (fmu_plant/native/, shipped beside this file in the FMU's sources/). The
 * controller's qc_model has, besides what qc_instance.h needs, r[QC_NR] (the Real variables by value
 * reference), t0 and samples (a whole number); the controller defines:
 *   qc_set_real(c, vr, v)   set one Real variable or refuse it (QC_OK or qc_error's QC_ERROR);
 *   qc_law_reset(m)         the law's memory at the end of initialization;
 *   qc_sample_period(m)     the sample period;
 *   qc_sample(c, t)         run the law at the sample instant t and set the outputs, or refuse (the
 *                           outputs unchanged) with qc_error.
 */
#ifndef QUADCOSIM_CONTROLLER_FMI2_H
#define QUADCOSIM_CONTROLLER_FMI2_H

static int qc_set_real(qc_instance *c, fmi2ValueReference vr, double v);
static void qc_law_reset(qc_model *m);
static double qc_sample_period(const qc_model *m);
static int qc_sample(qc_instance *c, double t);

/* Co-Simulation only */
static int qc_interface2(qc_instance *tmp, fmi2Type fmuType) {
    if (fmuType != fmi2CoSimulation) {
        qc_log(tmp, QC_ERROR, "logStatusError", "fmi2Instantiate: %s supports co-simulation only",
               QC_MODEL_IDENTIFIER);
        return QC_ERROR;
    }
    return QC_OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component instance, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    char val[48];
    QC_INST;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!isfinite(startTime)) {
        qc_repr(startTime, val, sizeof val);
        return (fmi2Status)qc_error(c, "fmi2SetupExperiment: start time %s is not finite", val);
    }
    c->m.t0 = startTime;
    c->m.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component instance) {
    QC_INST;
    qc_law_reset(&c->m);
    c->m.samples = 0.0;
    c->m.phase = PHASE_STEPPING;
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */
fmi2Status fmi2GetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    QC_INST;
    if (nvr && (!vr || !value)) return (fmi2Status)qc_error(c, "fmi2GetReal: null pointer argument");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= QC_NR)
            return (fmi2Status)qc_error(c, "fmi2GetReal: no Real variable has value reference %u", (unsigned)vr[i]);
        value[i] = c->m.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    fmi2Status status = fmi2OK;
    size_t i;
    QC_INST;
    if (nvr && (!vr || !value)) return (fmi2Status)qc_error(c, "fmi2SetReal: null pointer argument");
    for (i = 0; i < nvr; i++)
        if (qc_set_real(c, vr[i], value[i]) != QC_OK) status = fmi2Error;
    return status;
}

/* ---------------------------------------------------------------- derivatives */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    QC_INST;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)qc_error(c, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative="
                                "false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    QC_INST;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)qc_error(c, "fmi2SetRealInputDerivatives: inputs are sampled (canInterpolateInputs=false)");
}

/* ------------------------------------------------------------- co-simulation */
fmi2Status fmi2DoStep(fmi2Component instance, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    double t = currentCommunicationPoint, h = communicationStepSize, ts, tol, t_next;
    char a[48], b[48], d[48];
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c->m.failed) {
        qc_repr(t, a, sizeof a);
        qc_log(c, QC_ERROR, "logStatusError",
               "step refused at t = %s: %s (the instance stays failed until fmi2Reset or fmi2SetFMUstate)", a,
               c->m.fail_msg);
        return fmi2Error;
    }
    if (c->m.phase != PHASE_STEPPING) {
        qc_repr(t, a, sizeof a);
        return (fmi2Status)qc_error(c, "fmi2DoStep at t = %s called outside step mode (call "
                                    "fmi2ExitInitializationMode first)", a);
    }
    if (!(h > 0.0 && isfinite(h) && isfinite(t))) {
        qc_repr(t, a, sizeof a);
        qc_repr(h, b, sizeof b);
        return (fmi2Status)qc_error(c, "fmi2DoStep from t = %s: communication step size %s must be finite and > 0",
                                    a, b);
    }
    ts = qc_sample_period(&c->m);
    tol = QC_TIME_REL_TOL * ts;
    t_next = c->m.t0 + c->m.samples * ts;
    if (fabs(t - t_next) <= tol) {
        if (qc_sample(c, t) != QC_OK) return fmi2Error;
        c->m.samples += 1.0;
        t_next = c->m.t0 + c->m.samples * ts;
    } else if (t > t_next + tol) {
        qc_repr(t_next, a, sizeof a);
        qc_repr(t, b, sizeof b);
        qc_repr(ts, d, sizeof d);
        return (fmi2Status)qc_error(c, "sample instant t = %s was skipped (step from t = %s); the communication "
                                    "step must divide sample_period = %s", a, b, d);
    }
    if (t + h > t_next + tol) {
        qc_repr(t, a, sizeof a);
        qc_repr(h, b, sizeof b);
        qc_repr(t_next, d, sizeof d);
        return (fmi2Status)qc_error(c, "the step from t = %s of %s s jumps over the sample instant t = %s; use a "
                                    "communication step that divides sample_period", a, b, d);
    }
    c->m.time = t + h;
    return fmi2OK;
}

#endif
