/*
 * What every native FMU of quadcosim shares before its model is defined (C99, libm only, no FMI types):
 * the status codes, the life-cycle phases, the message length, number formatting and the checksum
 * of a serialized FMU state. Included by plant_core.h (the plant's FMI 2.0 and FMI 3.0 FMUs) and by
 * the controllers' FMUs (controllers/native/). Each includer then defines its qc_model (with at least
 * the fields phase, time, failed and fail_msg[QC_MSG_LEN]) and includes qc_instance.h.
 */
#ifndef QUADCOSIM_QC_BASE_H
#define QUADCOSIM_QC_BASE_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* No fused multiply-add: gcc needs -ffp-contract=off (or -std=c99), clang honours the pragma. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* The status codes of FMI 2.0 and FMI 3.0 have the same values. */
enum { QC_OK = 0, QC_WARNING = 1, QC_DISCARD = 2, QC_ERROR = 3, QC_FATAL = 4 };
/* The interface an instance was created for. */
enum { QC_CS = 0, QC_ME = 1 };

#define QC_MSG_LEN 512

enum { PHASE_INSTANTIATED = 0, PHASE_INITIALIZATION = 1, PHASE_STEPPING = 2, PHASE_TERMINATED = 3 };

/* Shortest round-trip text of a double, like Python's repr (-1.0, 0.18, nan, inf). */
static void qc_repr(double v, char *buf, size_t n) {
    int prec;
    if (isnan(v)) { snprintf(buf, n, "nan"); return; }
    if (isinf(v)) { snprintf(buf, n, v > 0 ? "inf" : "-inf"); return; }
    for (prec = 15; prec <= 17; prec++) {
        snprintf(buf, n, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) break;
    }
    if (!strpbrk(buf, ".,e")) strncat(buf, ".0", n - strlen(buf) - 1);
}

/* A serialized state is this header followed by the qc_model bytes. The checksum (32-bit FNV-1a of the
 * model bytes) refuses truncated or altered bytes; qc_check_model then refuses a well-formed state
 * that holds values the FMU would refuse (m = -1, a NaN state, ...), before the instance is touched. */
typedef struct {
    char magic[8];
    char guid[40];
    unsigned int size;
    unsigned int checksum;
} qc_state_header;

static unsigned int qc_checksum(const unsigned char *p, size_t n) {
    unsigned int h = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= 16777619u;
    }
    return h;
}

#endif
