/*
 * A minimal FMI 2.0 co-simulation host in plain C (no Python in the process): loads an FMU's
 * binary (fmi2_host.h, shared with controllers/native/closed_loop_host.c), instantiates it, steps it with inputs read from a file and writes the
 * outputs to a file. Used by the tests (the native plant FMU in a Python-free host) and by
 * benchmarks/fmu_step.py (the step cost as a C host sees it); also an example for users.
 *
 *   cc -O2 -I <FMI 2.0 headers> -o example_host example_host.c -ldl
 *   example_host LIB GUID RESOURCE_URI IN OUT N H VR_IN*5 VR_OUT*6
 *
 * IN holds N x 5 little-endian doubles (the inputs held over step k), OUT receives N x 6 (the
 * outputs after step k). Prints the wall time of the N steps (setReal + doStep + getReal).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2_host.h"

#define NIN 5
#define NOUT 6

#define LOAD(T, f) T *f = (T *)qh_need(lib, #f);

int main(int argc, char **argv) {
    fmi2ValueReference vin[NIN], vout[NOUT];
    double *u, *y, h, seconds;
    long n, k;
    int i;
    FILE *f;
    qh_lib lib;
    fmi2Component c;
    struct timespec t0, t1;
    fmi2CallbackFunctions cb = {qh_logger, calloc, free, NULL, NULL};
    if (argc != 8 + NIN + NOUT) {
        fprintf(stderr, "usage: %s LIB GUID RESOURCE_URI IN OUT N H VR_IN*%d VR_OUT*%d\n", argv[0], NIN, NOUT);
        return 2;
    }
    lib = qh_load(argv[1]);
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2TerminateTYPE, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    n = atol(argv[6]);
    h = atof(argv[7]);
    for (i = 0; i < NIN; i++) vin[i] = (fmi2ValueReference)atoi(argv[8 + i]);
    for (i = 0; i < NOUT; i++) vout[i] = (fmi2ValueReference)atoi(argv[8 + NIN + i]);
    u = (double *)malloc(sizeof(double) * NIN * (size_t)n);
    y = (double *)malloc(sizeof(double) * NOUT * (size_t)n);
    if (n <= 0 || !u || !y) {
        fprintf(stderr, "bad step count %ld or out of memory\n", n);
        return 5;
    }
    f = fopen(argv[4], "rb");
    if (!f || fread(u, sizeof(double) * NIN, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "cannot read %ld x %d inputs from %s\n", n, NIN, argv[4]);
        return 5;
    }
    fclose(f);
    c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 6;
    }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "initialization failed\n");
        return 7;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n; k++) {
        if (fmi2SetReal(c, vin, NIN, u + NIN * k) != fmi2OK) {
            fprintf(stderr, "fmi2SetReal failed at step %ld\n", k);
            return 9;
        }
        if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) {
            fprintf(stderr, "fmi2DoStep failed at step %ld\n", k);
            return 10;
        }
        if (fmi2GetReal(c, vout, NOUT, y + NOUT * k) != fmi2OK) {
            fprintf(stderr, "fmi2GetReal failed at step %ld\n", k);
            return 11;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    qh_close(lib);
    f = fopen(argv[5], "wb");
    if (!f || fwrite(y, sizeof(double) * NOUT, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "cannot write the outputs to %s\n", argv[5]);
        return 12;
    }
    fclose(f);
    free(u);
    free(y);
    printf("stepped %ld steps of %g s in %.9f s\n", n, h, seconds);
    return 0;
}
