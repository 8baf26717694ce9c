"""What every pythonfmu slave of this project shares: refusing bad values without raising.

A Python exception must never leave a pythonfmu callback (the wrapper would report
fmi2Fatal and destroy the instance). So a bad value is refused, logged with status error,
the instance is marked failed and the next ``fmi2DoStep`` returns a non-OK status (pythonfmu
0.7 maps a failed step to fmi2Discard) repeating the message, until ``fmi2Reset`` or
``fmi2SetFMUstate``.

Standard library only: this module travels inside each FMU (in the plant's
``quadcosim_plantcore`` and in the controller's ``quadcosim_pdcore``), beside pythonfmu's
runtime, which the slave classes import themselves.
"""

import math


class GuardedSlave:
    """Mixin placed before ``Fmi2Slave`` in a slave's bases.

    The slave sets ``LOG_ERROR`` (pythonfmu's ``Fmi2Status.error``), calls
    :meth:`_init_guard` in ``__init__`` and fills ``_fast_inputs`` ({value reference: input
    name}) after registering its variables.
    """

    LOG_ERROR = None

    def _init_guard(self):
        self._failed = False
        self._fail_msg = ""
        self._fast_inputs = {}

    def _error(self, msg):
        """Refuse a value: log it and fail every later step."""
        self.log(msg, self.LOG_ERROR)
        if not self._failed:
            self._failed = True
            self._fail_msg = msg

    def _input_setter(self, name, kind="input"):
        """Setter of a Real that must be finite (``kind`` names it in the message)."""
        def setter(value):
            v = float(value)
            if not math.isfinite(v):
                self._error(f"{kind} {name} = {v!r} is not finite; value refused")
                return
            setattr(self, name, v)
        return setter

    def _refuse_step(self, current_time, step_size):
        """True (after logging why) when the step from ``current_time`` must fail."""
        if self._failed:
            self.log(f"step refused at t = {current_time!r}: {self._fail_msg} "
                     "(the instance stays failed until fmi2Reset or fmi2SetFMUstate)", self.LOG_ERROR)
            return True
        if not (step_size > 0.0 and math.isfinite(step_size)):
            self.log(f"communication step size = {step_size!r} must be finite and > 0", self.LOG_ERROR)
            return True
        return False

    # Fast path for the per-step exchange (same semantics as Fmi2Slave.set_real).
    def set_real(self, vrs, values):
        fast = self._fast_inputs
        for vr, value in zip(vrs, values):
            name = fast.get(vr)
            if name is None:
                super().set_real([vr], [value])
            elif value - value == 0.0:  # finite
                setattr(self, name, value)
            else:
                self._error(f"input {name} = {value!r} is not finite; value refused")

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_failed"] = self._failed
        state["_fail_msg"] = self._fail_msg
        return state
