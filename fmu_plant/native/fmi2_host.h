/*
 * What the project's plain C FMI 2.0 hosts share (fmu_plant/native/example_host.c,
 * controllers/native/closed_loop_host.c): loading an FMU's shared library and its functions (dlopen on
 * POSIX, LoadLibrary on Windows), refusing a missing library or function with one line, and the logger
 * that prints the FMU's messages (a printf format) to stderr.
 */
#ifndef QUADCOSIM_FMI2_HOST_H
#define QUADCOSIM_FMI2_HOST_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE qh_lib;
static qh_lib qh_open(const char *path) { return LoadLibraryA(path); }
static void *qh_sym(qh_lib lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void qh_close(qh_lib lib) { FreeLibrary(lib); }
static const char *qh_error(void) { return "LoadLibrary failed"; }
#else
#include <dlfcn.h>
typedef void *qh_lib;
static qh_lib qh_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *qh_sym(qh_lib lib, const char *name) { return dlsym(lib, name); }
static void qh_close(qh_lib lib) { dlclose(lib); }
static const char *qh_error(void) { return dlerror(); }
#endif

/* The library at path, or exit(4) with a message. */
static qh_lib qh_load(const char *path) {
    qh_lib lib = qh_open(path);
    if (!lib) {
        fprintf(stderr, "loading %s failed: %s\n", path, qh_error());
        exit(4);
    }
    return lib;
}

/* The function name of lib, or exit(3) with a message. */
static void *qh_need(qh_lib lib, const char *name) {
    void *p = qh_sym(lib, name);
    if (!p) {
        fprintf(stderr, "no symbol %s\n", name);
        exit(3);
    }
    return p;
}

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
