/*
 * The FMI functions that are the same in FMI 2.0 and FMI 3.0 but for their names and types, written once
 * over qc_model.h: version, debug logging, free, terminate, reset, leaving initialization, the six FMU state
 * functions and Model Exchange (no events, no event indicators). Included by fmi2_glue.c and fmi3_glue.c
 * after the FMI headers, which name their FMI version by defining:
 *   QC_PREFIX    fmi2 | fmi3           (QC_FMI(Reset) is then fmi2Reset | fmi3Reset, QC_FMI(OK) fmi2OK | ...)
 *   QC_INSTANCE  Component | Instance  (QC_FMI(QC_INSTANCE): the instance type)
 *   QC_FMUSTATE  FMUstate | FMUState   (the spelling in the state functions' and type's names)
 *   QC_DESERIALIZE  DeSerialize | Deserialize
 *   QC_FLOAT     Real | Float64        (QC_FMI(QC_FLOAT): the type of a real)
 *   QC_GET_DERIVATIVES  GetDerivatives | GetContinuousStateDerivatives
 * The name in a message is QC_FMI_NAME(Reset) = "fmi2" "Reset": text, never a macro expansion, so a
 * function prefix (FMI2_FUNCTION_PREFIX, FMI3_FUNCTION_PREFIX) changes the symbols, not the messages.
 */
#ifndef QUADCOSIM_QC_API_H
#define QUADCOSIM_QC_API_H

#define QC_PASTE_(a, b) a##b
#define QC_PASTE(a, b) QC_PASTE_(a, b)
#define QC_STR_(x) #x
#define QC_STR(x) QC_STR_(x)
#define QC_FMI(name) QC_PASTE(QC_PREFIX, name)
#define QC_FMI_NAME(name) QC_STR(QC_PREFIX) QC_STR(name)
/* fmi2GetFMUstate | fmi3GetFMUState, and its name */
#define QC_STATE_FN(verb) QC_FMI(QC_PASTE(verb, QC_FMUSTATE))
#define QC_STATE_FN_NAME(verb) QC_FMI_NAME(QC_PASTE(verb, QC_FMUSTATE))
#define QC_STATE_SIZE_FN QC_FMI(QC_PASTE(QC_PASTE(Serialized, QC_FMUSTATE), Size))
#define QC_STATE_SIZE_FN_NAME QC_FMI_NAME(QC_PASTE(QC_PASTE(Serialized, QC_FMUSTATE), Size))

/* Every call on a null instance is an error (there is nobody to log to). */
#define QC_CHECK(c) \
    do { \
        if (!(c)) return QC_FMI(Error); \
    } while (0)
#define QC_INST qc_instance *c = (qc_instance *)instance; QC_CHECK(c)
#define QC_RET(expr) return (QC_FMI(Status))(expr)

const char *QC_FMI(GetVersion)(void) { return QC_FMI(Version); }

QC_FMI(Status) QC_FMI(SetDebugLogging)(QC_FMI(QC_INSTANCE) instance, QC_FMI(Boolean) loggingOn, size_t nCategories,
                                        const QC_FMI(String) categories[]) {
    QC_INST;
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return QC_FMI(OK);
}

void QC_FMI(FreeInstance)(QC_FMI(QC_INSTANCE) instance) { qcg_free((qc_instance *)instance); }

QC_FMI(Status) QC_FMI(Terminate)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    c->phase = PHASE_TERMINATED;
    return QC_FMI(OK);
}

QC_FMI(Status) QC_FMI(Reset)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    qcg_reset(c);
    return QC_FMI(OK);
}

QC_FMI(Status) QC_FMI(ExitInitializationMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    QC_RET(qcg_exit_initialization(c));
}

/* ----------------------------------------------------------------- FMU state */
QC_FMI(Status) QC_STATE_FN(Get)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    QC_RET(qcg_get_state(c, QC_STATE_FN_NAME(Get), state));
}

QC_FMI(Status) QC_STATE_FN(Set)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state) {
    QC_INST;
    QC_RET(qcg_set_state(c, QC_STATE_FN_NAME(Set), state));
}

QC_FMI(Status) QC_STATE_FN(Free)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    qcg_free_state(state);
    return QC_FMI(OK);
}

QC_FMI(Status) QC_STATE_SIZE_FN(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state, size_t *size) {
    QC_INST;
    (void)state;
    QC_RET(qcg_serialized_size(c, QC_STATE_SIZE_FN_NAME, size));
}

QC_FMI(Status) QC_STATE_FN(Serialize)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state,
                                      QC_FMI(Byte) serializedState[], size_t size) {
    QC_INST;
    QC_RET(qcg_serialize(c, QC_STATE_FN_NAME(Serialize), state, (unsigned char *)serializedState, size));
}

QC_FMI(Status) QC_STATE_FN(QC_DESERIALIZE)(QC_FMI(QC_INSTANCE) instance, const QC_FMI(Byte) serializedState[],
                                           size_t size, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    QC_RET(qcg_deserialize(c, QC_STATE_FN_NAME(QC_DESERIALIZE), (const unsigned char *)serializedState, size,
                          state));
}

/* ------------------------------------------------------------ model exchange */
QC_FMI(Status) QC_FMI(EnterEventMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    QC_RET(qcg_me_check(c, QC_FMI_NAME(EnterEventMode), 1));
}

QC_FMI(Status) QC_FMI(EnterContinuousTimeMode)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    QC_RET(qcg_me_check(c, QC_FMI_NAME(EnterContinuousTimeMode), 1));
}

QC_FMI(Status) QC_FMI(CompletedIntegratorStep)(QC_FMI(QC_INSTANCE) instance,
                                               QC_FMI(Boolean) noSetFMUStatePriorToCurrentPoint,
                                               QC_FMI(Boolean) *enterEventMode, QC_FMI(Boolean) *terminateSimulation) {
    QC_INST;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        QC_RET(qc_error(c, "%s: null pointer argument", QC_FMI_NAME(CompletedIntegratorStep)));
    *enterEventMode = QC_FMI(False);
    *terminateSimulation = QC_FMI(False);
    QC_RET(qcg_me_check(c, QC_FMI_NAME(CompletedIntegratorStep), 1));
}

QC_FMI(Status) QC_FMI(SetTime)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) time) {
    char val[48];
    QC_INST;
    if (qcg_me_check(c, QC_FMI_NAME(SetTime), 0) != QC_OK) return QC_FMI(Error);
    if (!isfinite(time)) {
        qc_repr(time, val, sizeof val);
        QC_RET(qc_error(c, "%s: time = %s is not finite; value refused", QC_FMI_NAME(SetTime), val));
    }
    c->time = time;
    return QC_FMI(OK);
}

/* The checks of the state vector calls: the interface, phase (need_init), size and pointer. */
static int qc_me_vector(qc_instance *c, const char *fn, int need_init, const void *x, size_t nx) {
    if (qcg_me_check(c, fn, need_init) != QC_OK) return QC_ERROR;
    if (qcg_me_count(c, fn, nx, QC_MODEL.nx, "continuous states") != QC_OK) return QC_ERROR;
    if (!x) return qc_error(c, "%s: null pointer argument", fn);
    return QC_OK;
}

QC_FMI(Status) QC_FMI(SetContinuousStates)(QC_FMI(QC_INSTANCE) instance, const QC_FMI(QC_FLOAT) x[], size_t nx) {
    const char *fn = QC_FMI_NAME(SetContinuousStates);
    QC_INST;
    if (qc_me_vector(c, fn, 1, x, nx) != QC_OK) return QC_FMI(Error);
    QC_RET(QC_MODEL.set_states(c, fn, x));
}

QC_FMI(Status) QC_FMI(QC_GET_DERIVATIVES)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) derivatives[], size_t nx) {
    const char *fn = QC_FMI_NAME(QC_GET_DERIVATIVES);
    QC_INST;
    if (qc_me_vector(c, fn, 0, derivatives, nx) != QC_OK) return QC_FMI(Error);
    QC_RET(QC_MODEL.get_derivatives(c, fn, derivatives));
}

QC_FMI(Status) QC_FMI(GetEventIndicators)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) eventIndicators[],
                                          size_t ni) {
    const char *fn = QC_FMI_NAME(GetEventIndicators);
    QC_INST;
    (void)eventIndicators;
    if (qcg_me_check(c, fn, 0) != QC_OK) return QC_FMI(Error);
    QC_RET(qcg_me_count(c, fn, ni, 0, "event indicators"));
}

QC_FMI(Status) QC_FMI(GetContinuousStates)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) x[], size_t nx) {
    QC_INST;
    if (qc_me_vector(c, QC_FMI_NAME(GetContinuousStates), 0, x, nx) != QC_OK) return QC_FMI(Error);
    QC_MODEL.get_states(c, x);
    return QC_FMI(OK);
}

QC_FMI(Status) QC_FMI(GetNominalsOfContinuousStates)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FLOAT) x_nominal[],
                                                     size_t nx) {
    size_t i;
    QC_INST;
    if (qc_me_vector(c, QC_FMI_NAME(GetNominalsOfContinuousStates), 0, x_nominal, nx) != QC_OK)
        return QC_FMI(Error);
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return QC_FMI(OK);
}

#endif
