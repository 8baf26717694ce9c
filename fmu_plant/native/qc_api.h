/*
 * The FMI functions that every native quadcosim FMU implements alike, written once for FMI 2.0 and
 * FMI 3.0: version, debug logging, free, terminate, reset and the six FMU state functions (over
 * qc_instance.h). Included by fmi2_common.h (the plant's FMI 2.0 FMU and the controllers' FMUs) and by
 * planar_quadrotor_fmi3.c, after qc_instance.h and the FMI headers.
 *
 * The includer names its FMI version by defining:
 *   QC_PREFIX    fmi2 | fmi3           (QC_FMI(Reset) is then fmi2Reset | fmi3Reset, QC_FMI(OK) fmi2OK | ...)
 *   QC_INSTANCE  Component | Instance  (QC_FMI(QC_INSTANCE): the instance type)
 *   QC_FMUSTATE  FMUstate | FMUState   (the spelling in the state functions' and type's names)
 *   QC_DESERIALIZE  DeSerialize | Deserialize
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

const char *QC_FMI(GetVersion)(void) { return QC_FMI(Version); }

QC_FMI(Status) QC_FMI(SetDebugLogging)(QC_FMI(QC_INSTANCE) instance, QC_FMI(Boolean) loggingOn, size_t nCategories,
                                        const QC_FMI(String) categories[]) {
    QC_INST;
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return QC_FMI(OK);
}

void QC_FMI(FreeInstance)(QC_FMI(QC_INSTANCE) instance) { qc_free((qc_instance *)instance); }

QC_FMI(Status) QC_FMI(Terminate)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    c->m.phase = PHASE_TERMINATED;
    return QC_FMI(OK);
}

QC_FMI(Status) QC_FMI(Reset)(QC_FMI(QC_INSTANCE) instance) {
    QC_INST;
    qc_defaults(&c->m);
    return QC_FMI(OK);
}

/* ----------------------------------------------------------------- FMU state */
QC_FMI(Status) QC_STATE_FN(Get)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    return (QC_FMI(Status))qc_get_state(c, QC_STATE_FN_NAME(Get), state);
}

QC_FMI(Status) QC_STATE_FN(Set)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state) {
    QC_INST;
    return (QC_FMI(Status))qc_set_state(c, QC_STATE_FN_NAME(Set), state);
}

QC_FMI(Status) QC_STATE_FN(Free)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    qc_free_state(state);
    return QC_FMI(OK);
}

QC_FMI(Status) QC_STATE_SIZE_FN(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state, size_t *size) {
    QC_INST;
    (void)state;
    return (QC_FMI(Status))qc_serialized_size(c, QC_STATE_SIZE_FN_NAME, size);
}

QC_FMI(Status) QC_STATE_FN(Serialize)(QC_FMI(QC_INSTANCE) instance, QC_FMI(QC_FMUSTATE) state,
                                      QC_FMI(Byte) serializedState[], size_t size) {
    QC_INST;
    return (QC_FMI(Status))qc_serialize(c, QC_STATE_FN_NAME(Serialize), state, (unsigned char *)serializedState,
                                        size);
}

QC_FMI(Status) QC_STATE_FN(QC_DESERIALIZE)(QC_FMI(QC_INSTANCE) instance, const QC_FMI(Byte) serializedState[],
                                           size_t size, QC_FMI(QC_FMUSTATE) *state) {
    QC_INST;
    return (QC_FMI(Status))qc_deserialize(c, QC_STATE_FN_NAME(QC_DESERIALIZE),
                                          (const unsigned char *)serializedState, size, state);
}

#endif
