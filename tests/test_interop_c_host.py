"""The FMU in a host without an embedded Python: a minimal C FMI 2.0 host (``HOST_C`` below).

pythonfmu's binary does not link libpython (its Python symbols are resolved from the host
process), so a plain C host cannot load it; preloading the interpreter's shared library
(``LD_PRELOAD=<LIBDIR>/<LDLIBRARY>`` from :mod:`sysconfig`) makes it run, with results
identical to fmpy's.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmu_plant.plant_fmu import PLANT_OUTPUTS, PlantFMU

HOST_C = r"""/* Minimal FMI 2.0 co-simulation host without Python: dlopen the FMU binary, run N steps. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status st, const char *cat, const char *msg, ...) {
    va_list ap; va_start(ap, msg);
    fprintf(stderr, "[%s %d %s] ", name, st, cat); vfprintf(stderr, msg, ap); fputc('\n', stderr);
    va_end(ap);
}

#define GET(T, name) T name = (T)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

int main(int argc, char **argv) {
    /* host DIR MODEL GUID STEPS H VR=VALUE,... OUTVR,... */
    if (argc != 8) { fprintf(stderr, "usage: host DIR MODEL GUID STEPS H IN OUT\n"); return 1; }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    long steps = atol(argv[4]); double h = atof(argv[5]);
    char path[4096], res[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(res, sizeof res, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 2; }
    typedef fmi2Component (*inst_t)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *, int, int);
    typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
    typedef fmi2Status (*comp_t)(fmi2Component);
    typedef fmi2Status (*real_t)(fmi2Component, const unsigned int *, size_t, double *);
    typedef fmi2Status (*step_t)(fmi2Component, double, double, int);
    typedef void (*free_t)(fmi2Component);
    GET(inst_t, fmi2Instantiate) GET(setup_t, fmi2SetupExperiment) GET(comp_t, fmi2EnterInitializationMode)
    GET(comp_t, fmi2ExitInitializationMode) GET(real_t, fmi2SetReal) GET(real_t, fmi2GetReal)
    GET(step_t, fmi2DoStep) GET(comp_t, fmi2Terminate) GET(free_t, fmi2FreeInstance)
    unsigned int ivr[16], ovr[16]; double ival[16], oval[16]; size_t ni = 0, no = 0;
    for (char *tok = strtok(argv[6], ","); tok && ni < 16; tok = strtok(NULL, ",")) {
        ivr[ni] = (unsigned)strtoul(tok, &tok, 10); ival[ni++] = atof(tok + 1);
    }
    for (char *tok = strtok(argv[7], ","); tok && no < 16; tok = strtok(NULL, ",")) ovr[no++] = (unsigned)atoi(tok);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", 1 /* fmi2CoSimulation */, guid, res, &cb, 0, 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) || fmi2EnterInitializationMode(c) || fmi2ExitInitializationMode(c)) {
        fprintf(stderr, "initialization failed\n"); return 5;
    }
    for (long k = 0; k < steps; k++) {
        if (fmi2SetReal(c, ivr, ni, ival) > 1 || fmi2DoStep(c, k * h, h, 1) > 1) {
            fprintf(stderr, "step %ld failed\n", k); return 6;
        }
    }
    fmi2GetReal(c, ovr, no, oval);
    for (size_t i = 0; i < no; i++) printf("%s%.17g", i ? " " : "", oval[i]);
    printf("\n");
    fmi2Terminate(c); fmi2FreeInstance(c);
    return 0;
}
"""
N, H, U1, U2 = 500, 1e-3, 1.9, 1e-5

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C host is written for linux64")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("host")
    (d / "fmi2_host.c").write_text(HOST_C)
    exe = d / "fmi2_host"
    proc = subprocess.run([cc, "-O1", "-o", str(exe), str(d / "fmi2_host.c"), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _libpython():
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    path = Path(libdir or "") / (name or "")
    if not (sysconfig.get_config_var("Py_ENABLE_SHARED") and path.is_file()):
        pytest.skip(f"this Python has no shared libpython to preload ({path})")
    return path


def _run(host, plant_fmu, tmp_path, preload):
    d = tmp_path / "fmu"
    with zipfile.ZipFile(plant_fmu) as z:
        z.extractall(d)
    md = read_model_description(str(plant_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}
    if preload:
        env["LD_PRELOAD"] = str(preload)
    cmd = [str(host), str(d), md.coSimulation.modelIdentifier, md.guid, str(N), repr(H),
           f"{vr['u1']}={U1!r},{vr['u2']}={U2!r}", ",".join(str(vr[s]) for s in PLANT_OUTPUTS)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)


def test_plain_c_host_cannot_load_without_libpython(host, plant_fmu, tmp_path):
    proc = _run(host, plant_fmu, tmp_path, None)
    assert proc.returncode == 2 and "undefined symbol" in proc.stderr


def test_plain_c_host_runs_the_fmu_with_libpython_preloaded(host, plant_fmu, tmp_path):
    proc = _run(host, plant_fmu, tmp_path, _libpython())
    assert proc.returncode == 0, proc.stderr
    got = [float(v) for v in proc.stdout.split()]
    with PlantFMU(plant_fmu) as p:
        for k in range(N):
            ref = p.step([U1, U2, 0.0, 0.0, 0.0], k * H, H)
    assert got == ref  # bit-identical to fmpy
    assert got[1] > 0.05  # it climbed
