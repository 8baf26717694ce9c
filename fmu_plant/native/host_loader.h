/*
 * The loader every plain C FMI host of the project shares (FMI 2.0: fmi2_host.h; FMI 3.0: the host of
 * tests/test_cross_platforms.py): an FMU's shared library and its functions, dlopen on POSIX and
 * LoadLibrary on Windows; a missing library or function is one line on stderr and an exit code.
 */
#ifndef QUADCOSIM_HOST_LOADER_H
#define QUADCOSIM_HOST_LOADER_H

#include <stdio.h>
#include <stdlib.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE qh_lib;
static qh_lib qh_open(const char *path) { return LoadLibraryA(path); }
static void *qh_sym(qh_lib lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static inline void qh_close(qh_lib lib) { FreeLibrary(lib); }
static const char *qh_error(void) { return "LoadLibrary failed"; }
#else
#include <dlfcn.h>
typedef void *qh_lib;
static qh_lib qh_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *qh_sym(qh_lib lib, const char *name) { return dlsym(lib, name); }
static inline void qh_close(qh_lib lib) { dlclose(lib); }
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

#endif
