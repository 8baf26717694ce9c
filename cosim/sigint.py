"""Ctrl-C during a run: SIGINT deferred to the step boundaries of the engine (:class:`cosim.master.Master`).

A KeyboardInterrupt inside an FMU call (the pythonfmu FMU's Python code) would end in fmi2Fatal, so while a run is
in progress (:func:`deferred_sigint`) SIGINT only sets a flag; the engine checks it between steps, stops and
raises :class:`RunInterrupted` (a KeyboardInterrupt) carrying the partial result.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from fmikit.runtime_guard import SIGINT_GUARD


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run between two steps; ``result`` holds what was recorded (incomplete)."""

    def __init__(self, message, result=None, time=None):
        super().__init__(message)
        self.result = result
        self.time = time


class _Interrupt:
    """The flag a deferred SIGINT sets."""

    def __init__(self):
        self.hit = False

    def handler(self, signum, frame):
        self.hit = True


_NEVER = _Interrupt()  # for runs that cannot take SIGINT over (not the main thread, a custom handler)
_ACTIVE: _Interrupt | None = None


@contextlib.contextmanager
def deferred_sigint():
    """While inside, SIGINT sets ``.hit`` on the yielded flag instead of raising KeyboardInterrupt.

    Only Python's default handler (or the runtime's :data:`~fmikit.runtime_guard.SIGINT_GUARD`, which
    acts as the default one outside FMU calls) is replaced, only in the main thread; nested uses share the
    outer flag. On leaving, the previous handler is restored, and an interrupt that nobody
    acted on (``.hit`` still set, no exception on the way out) is raised as KeyboardInterrupt.
    """
    global _ACTIVE
    if _ACTIVE is not None:
        yield _ACTIVE
        return
    current = signal.getsignal(signal.SIGINT)
    ignored = current is signal.SIG_IGN  # (a shell's background job): SIGINT stays ignored, but the CLI's
    # SIGTERM handler (quadcosim.cli) still stops the run between steps through the active flag
    if threading.current_thread() is not threading.main_thread() \
            or not (ignored or current is signal.default_int_handler or current == SIGINT_GUARD.handler):
        yield _NEVER
        return
    flag = _Interrupt()
    previous = current if ignored else signal.signal(signal.SIGINT, flag.handler)
    _ACTIVE = flag
    try:
        yield flag
    finally:
        _ACTIVE = None
        signal.signal(signal.SIGINT, previous)
    if flag.hit:
        raise KeyboardInterrupt


def interrupted_after_the_run(flag, result, time):
    """A Ctrl-C that came after the run's last step (while its FMUs were given back): rather than a bare
    KeyboardInterrupt on leaving :func:`deferred_sigint`, which would drop a whole result, raise
    :class:`RunInterrupted` carrying it (marked interrupted; the CLI puts it beside the output folder)."""
    if flag.hit:
        flag.hit = False
        result.metadata["interrupted"] = True
        raise RunInterrupted(f"interrupted (SIGINT) after the last step, at t = {time:.6g} s", result, time)
    return result


__all__ = ["RunInterrupted", "deferred_sigint", "interrupted_after_the_run"]
