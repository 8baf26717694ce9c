/*
 * A plain FMI 2.0 co-simulation host (C, no Python anywhere): the closed loop of a plant FMU and a
 * controller FMU, Gauss-Seidel with the controller first, as the project's master does:
 *
 *   at t_k: controller inputs <- plant outputs; controller fmi2DoStep(t_k, h);
 *           plant inputs <- controller outputs; plant fmi2DoStep(t_k, h)
 *
 * Time is t_k = k * h (integer counter) or, with ACCUM = 1, t += h accumulated in floats (as fmpy's
 * simulate_ssp and ecos do). Built and run by controllers/native_host.py.
 *
 * usage: closed_loop_host PLANT_SO PLANT_GUID PLANT_RES CTRL_SO CTRL_GUID CTRL_RES STEPS H ACCUM OUT
 *        PLANT_IN PLANT_OUT CTRL_IN CTRL_OUT PLANT_REALS CTRL_REALS PLANT_STRINGS CTRL_STRINGS
 *   PLANT_IN/CTRL_OUT: value references, comma separated, in the same order (u1,u2);
 *   PLANT_OUT/CTRL_IN: likewise (the measured state);
 *   *_REALS: vr=value,... set before initialization ("-" for none); *_STRINGS: vr=text,...
 *   OUT: binary little-endian doubles, one row per step: t_{k+1}, plant outputs, controller outputs.
 * Prints "stepped N steps in S s" (the stepping loop only). Exit 0 on success.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2_host.h" /* fmu_plant/native/: the loader and logger shared with example_host.c */

#define MAXV 32

typedef struct {
    qh_lib lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetStringTYPE *set_string;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} fmu;

static void load(fmu *f, const char *so, const char *name, const char *guid, const char *res,
                 const fmi2CallbackFunctions *cb) {
    f->lib = qh_load(so);
    f->instantiate = (fmi2InstantiateTYPE *)qh_need(f->lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)qh_need(f->lib, "fmi2SetupExperiment");
    f->enter = (fmi2EnterInitializationModeTYPE *)qh_need(f->lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)qh_need(f->lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)qh_need(f->lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)qh_need(f->lib, "fmi2GetReal");
    f->set_string = (fmi2SetStringTYPE *)qh_need(f->lib, "fmi2SetString");
    f->do_step = (fmi2DoStepTYPE *)qh_need(f->lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)qh_need(f->lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)qh_need(f->lib, "fmi2FreeInstance");
    f->c = f->instantiate(name, fmi2CoSimulation, guid, res, cb, fmi2False, fmi2False);
    if (!f->c) {
        fprintf(stderr, "fmi2Instantiate of %s failed\n", so);
        exit(4);
    }
}

static size_t parse_vrs(const char *text, fmi2ValueReference *vr) {
    size_t n = 0;
    const char *p = text;
    char *end;
    while (*p && n < MAXV) {
        vr[n++] = (fmi2ValueReference)strtoul(p, &end, 10);
        if (*end != ',') break;
        p = end + 1;
    }
    return n;
}

/* "vr=value,vr=value" -> set each Real (or String when strings is set) */
static int apply(fmu *f, char *text, int strings) {
    char *tok;
    if (strcmp(text, "-") == 0) return 0;
    for (tok = strtok(text, ","); tok; tok = strtok(NULL, ",")) {
        char *eq = strchr(tok, '=');
        fmi2ValueReference vr;
        if (!eq) return 1;
        *eq = '\0';
        vr = (fmi2ValueReference)strtoul(tok, NULL, 10);
        if (strings) {
            fmi2String s = eq + 1;
            if (f->set_string(f->c, &vr, 1, &s) != fmi2OK) return 1;
        } else {
            double v = strtod(eq + 1, NULL);
            if (f->set_real(f->c, &vr, 1, &v) != fmi2OK) return 1;
        }
    }
    return 0;
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {qh_logger, calloc, free, NULL, NULL};
    fmu plant, ctrl;
    fmi2ValueReference p_in[MAXV], p_out[MAXV], c_in[MAXV], c_out[MAXV];
    double y[MAXV], u[MAXV], h, t = 0.0;
    size_t n_pin, n_pout, n_cin, n_cout;
    long steps, k;
    int accum;
    FILE *out;
    struct timespec t0, t1;
    if (argc != 19) {
        fprintf(stderr, "usage: closed_loop_host PLANT_SO PLANT_GUID PLANT_RES CTRL_SO CTRL_GUID CTRL_RES STEPS H "
                        "ACCUM OUT PLANT_IN PLANT_OUT CTRL_IN CTRL_OUT PLANT_REALS CTRL_REALS PLANT_STRINGS "
                        "CTRL_STRINGS\n");
        return 1;
    }
    steps = atol(argv[7]);
    h = strtod(argv[8], NULL);
    accum = atoi(argv[9]);
    n_pin = parse_vrs(argv[11], p_in);
    n_pout = parse_vrs(argv[12], p_out);
    n_cin = parse_vrs(argv[13], c_in);
    n_cout = parse_vrs(argv[14], c_out);
    if (n_pin != n_cout || n_pout != n_cin) {
        fprintf(stderr, "connection lists differ in length\n");
        return 1;
    }
    load(&plant, argv[1], "plant", argv[2], argv[3], &cb);
    load(&ctrl, argv[4], "controller", argv[5], argv[6], &cb);
    if (apply(&plant, argv[15], 0) || apply(&ctrl, argv[16], 0) || apply(&plant, argv[17], 1) ||
        apply(&ctrl, argv[18], 1)) {
        fprintf(stderr, "setting a parameter failed\n");
        return 5;
    }
    if (plant.setup(plant.c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || plant.enter(plant.c) ||
        plant.exit_init(plant.c) || ctrl.setup(ctrl.c, fmi2False, 0.0, 0.0, fmi2False, 0.0) ||
        ctrl.enter(ctrl.c) || ctrl.exit_init(ctrl.c)) {
        fprintf(stderr, "initialization failed\n");
        return 5;
    }
    out = fopen(argv[10], "wb");
    if (!out) {
        fprintf(stderr, "cannot write %s\n", argv[10]);
        return 6;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < steps; k++) {
        double row[2 * MAXV + 1];
        size_t i;
        if (!accum) t = (double)k * h;
        if (plant.get_real(plant.c, p_out, n_pout, y) > fmi2Warning ||
            ctrl.set_real(ctrl.c, c_in, n_cin, y) > fmi2Warning || ctrl.do_step(ctrl.c, t, h, fmi2True) > fmi2Warning ||
            ctrl.get_real(ctrl.c, c_out, n_cout, u) > fmi2Warning ||
            plant.set_real(plant.c, p_in, n_pin, u) > fmi2Warning || plant.do_step(plant.c, t, h, fmi2True) > fmi2Warning) {
            fprintf(stderr, "step %ld from t = %.17g failed\n", k, t);
            fclose(out);
            return 7;
        }
        if (accum) t += h;
        if (plant.get_real(plant.c, p_out, n_pout, y) > fmi2Warning) return 7;
        row[0] = accum ? t : (double)(k + 1) * h;
        for (i = 0; i < n_pout; i++) row[1 + i] = y[i];
        for (i = 0; i < n_cout; i++) row[1 + n_pout + i] = u[i];
        fwrite(row, sizeof(double), 1 + n_pout + n_cout, out);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    fclose(out);
    printf("stepped %ld steps in %.9f s\n", steps, (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
    plant.terminate(plant.c);
    ctrl.terminate(ctrl.c);
    plant.free_instance(plant.c);
    ctrl.free_instance(ctrl.c);
    qh_close(plant.lib);
    qh_close(ctrl.lib);
    return 0;
}
