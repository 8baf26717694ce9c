/*
 * The plant's FMI functions that are the same in FMI 2.0 (planar_quadrotor.c) and FMI 3.0
 * (planar_quadrotor_fmi3.c), over plant_core.h: leaving initialization and Model Exchange (no events,
 * no event indicators). Included after fmi2_common.h or, in the FMI 3.0 FMU, qc_api.h, with:
 *   QC_FLOAT            Real | Float64                       (QC_FMI(QC_FLOAT): the type of a real)
 *   QC_GET_DERIVATIVES  GetDerivatives | GetContinuousStateDerivatives
 */
#ifndef QUADCOSIM_PLANT_API_H
#define QUADCOSIM_PLANT_API_H

QC_FMI(Status) QC_FMI(ExitInitializationMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    qc_exit_initialization(c);
    return QC_FMI(OK);
}

/* ------------------------------------------------------------ model exchange */
QC_FMI(Status) QC_FMI(EnterEventMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    return (QC_FMI(Status))qc_me_check(c, QC_FMI_NAME(EnterEventMode), 1);
}

QC_FMI(Status) QC_FMI(EnterContinuousTimeMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    return (QC_FMI(Status))qc_me_check(c, QC_FMI_NAME(EnterContinuousTimeMode), 1);
}

QC_FMI(Status) QC_FMI(CompletedIntegratorStep)(QC_FMI(QC_INSTANCE) instance,
                                               QC_FMI(Boolean) noSetFMUStatePriorToCurrentPoint,
                                               QC_FMI(Boolean) *enterEventMode, QC_FMI(Boolean) *terminateSimulation) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return (QC_FMI(Status))qc_error(c, "%s: null pointer argument", QC_FMI_NAME(CompletedIntegratorStep));
    *enterEventMode = QC_FMI(False);
    *terminateSimulation = QC_FMI(False);
    return (QC_FMI(Status))qc_me_check(c, QC_FMI_NAME(CompletedIntegratorStep), 1);
}

QC_FMI(Status) QC_FMI(SetTime)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) time) {
    QC_INST;
    return (QC_FMI(Status))qc_set_time(c, QC_FMI_NAME(SetTime), time);
}

QC_FMI(Status) QC_FMI(SetContinuousStates)(QC_FMI(QC_INSTANCE) instance, const QC_FMI(QC_FLOAT) x[], size_t nx) {
    QC_INST;
    return (QC_FMI(Status))qc_set_states(c, QC_FMI_NAME(SetContinuousStates), x, nx);
}

QC_FMI(Status) QC_FMI(QC_GET_DERIVATIVES)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) derivatives[], size_t nx) {
    QC_INST;
    return (QC_FMI(Status))qc_get_derivatives(c, QC_FMI_NAME(QC_GET_DERIVATIVES), derivatives, nx);
}

QC_FMI(Status) QC_FMI(GetEventIndicators)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) eventIndicators[],
                                          size_t ni) {
    QC_INST;
    (void)eventIndicators;
    return (QC_FMI(Status))qc_event_indicators(c, QC_FMI_NAME(GetEventIndicators), ni);
}

QC_FMI(Status) QC_FMI(GetContinuousStates)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) x[], size_t nx) {
    QC_INST;
    return (QC_FMI(Status))qc_get_states(c, QC_FMI_NAME(GetContinuousStates), x, nx);
}

QC_FMI(Status) QC_FMI(GetNominalsOfContinuousStates)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) x_nominal[],
                                                     size_t nx) {
    QC_INST;
    return (QC_FMI(Status))qc_get_nominals(c, QC_FMI_NAME(GetNominalsOfContinuousStates), x_nominal, nx);
}

#endif
