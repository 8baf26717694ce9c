/*
 * What the project's plain C FMI 2.0 hosts share (fmu_plant/native/example_host.c,
 * controllers/native/closed_loop_host.c, the hosts of tests/test_cross_*.py): the loader (host_loader.h)
 * and the logger that prints the FMU's messages (a printf format) to stderr.
 */
#ifndef QUADCOSIM_FMI2_HOST_H
#define QUADCOSIM_FMI2_HOST_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"
#include "host_loader.h"

static void qh_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                      fmi2String message, ...) {
    va_list ap;
    (void)env;
    va_start(ap, message);
    fprintf(stderr, "[%s status=%d %s] ", name, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#endif
