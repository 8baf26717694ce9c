"""Process-level safety of FMU calls: the exit-time release of open instances and pythonfmu binaries, and SIGINT.

Exit: every instance still open is terminated and freed by an atexit hook, while the
interpreter is whole (never from a finaliser during interpreter shutdown: a pythonfmu
instance releases Python objects from C). A pythonfmu FMU's binary is never unloaded
(``dlclose``): it runs Python code and holds Python state; glibc keeps it mapped anyway
(its C++ unique symbols make it NODELETE), so the unload would only run its static
destructors while Python objects it created may still be in use.
:func:`release_pythonfmu_binaries` releases their process-wide state before exit, and
:data:`SIGINT_GUARD` keeps Ctrl-C out of FMU calls (:class:`SigintGuard`).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import signal
import threading
import weakref

#: Instances not closed yet. They are freed by an atexit hook, while the interpreter is
#: still whole: freeing a pythonfmu instance from a finaliser during interpreter shutdown
#: re-enters a half-torn-down Python from C and can abort the process.
LIVE_INSTANCES: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _close_live_instances():
    for inst in list(LIVE_INSTANCES):
        try:
            inst.close()
        except Exception:
            pass
    release_pythonfmu_binaries()


def release_pythonfmu_binaries() -> int:
    """Release the process-wide state of every pythonfmu binary loaded in this process (before exit).

    pythonfmu 0.7's binary frees its static ``std::shared_ptr<PyState>`` twice when the process
    exits: once as a C++ static object (``__cxa_atexit``) and once more in its ELF destructor
    (``finalizePythonInterpreter``, run by ``_dl_fini`` later), on the already freed control
    block. That corrupts the heap ("corrupted double-linked list", exit 134, now and then, after
    everything else worked). Calling the exported ``finalizePythonInterpreter()`` ourselves while
    the interpreter is whole resets the pointer properly (with Python as the host its PyState
    holds nothing: the interpreter is not the binary's to finalise); both exit-time releases then
    find it empty. Every loaded copy is found in /proc/self/maps (also FMUs loaded by plain
    fmpy); returns how many were released. Idempotent; later instantiations still work.
    """
    import os

    libs = dict(PYTHONFMU_LIBS)
    try:
        with open("/proc/self/maps") as f:
            fields = [line.split(None, 5) for line in f]
    except OSError:
        fields = []
    for parts in fields:
        # an extraction folder already removed shows as "... (deleted)": dlopen(RTLD_NOLOAD) still
        # finds the loaded object by its name
        p = parts[5].strip().removesuffix(" (deleted)") if len(parts) == 6 else ""
        if p in libs or not (p.endswith(".so") and "/binaries/" in p):
            continue
        try:
            libs[p] = ctypes.CDLL(p, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue
    done = 0
    for lib in libs.values():
        fn = getattr(lib, "finalizePythonInterpreter", None)
        if fn is None or not hasattr(lib, "fmi2Instantiate"):  # a pythonfmu FMU binary, nothing else
            continue
        fn.restype = None
        fn.argtypes = []
        fn()
        done += 1
    return done


#: pythonfmu binaries loaded by FMUInstance ({path: ctypes.CDLL}), released before exit
PYTHONFMU_LIBS: dict = {}


class SigintGuard:
    """Ctrl-C never lands inside an FMU call made through this module.

    A KeyboardInterrupt raised inside the pythonfmu FMU's Python code (the eval loop checks for
    signals at the first instruction of every Python function, before any ``try`` of the slave
    can catch it) is an fmi2Fatal, after which the wrapper frees the instance's objects twice: a
    crash. Once a pythonfmu FMU is opened in the main thread, and only while Python's default
    SIGINT handler is installed, :meth:`handler` replaces it: outside FMU calls it *is* the
    default handler (KeyboardInterrupt at once); during a call it records the signal and the
    call raises KeyboardInterrupt when it has returned from the FMU.
    """

    def __init__(self):
        self.depth = 0
        self.pending = False

    def handler(self, signum, frame):
        if self.depth:
            self.pending = True
        else:
            signal.default_int_handler(signum, frame)

    def install(self):
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, self.handler)

    def fire(self):
        self.pending = False
        raise KeyboardInterrupt

    @contextlib.contextmanager
    def call(self):
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
            if self.pending and not self.depth:
                self.fire()


SIGINT_GUARD = SigintGuard()
