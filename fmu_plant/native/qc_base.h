/*
 * What every native FMU of quadcosim shares before anything else (C99, libm only, no FMI types): the
 * status codes, the interfaces, the life-cycle phases and the message length. Included by qc_model.h,
 * the contract between the shared FMI glue and a model.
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

#endif
