"""fmpy's FMI 3.0 co-simulation slave behind the FMI 2.0 method names :class:`fmikit.runtime.FMUInstance` calls."""

from __future__ import annotations


def fmu3_slave_class():
    """fmpy's FMU3Slave with the FMI 2.0 method names FMUInstance uses (Float64 for Real)."""
    from fmpy.fmi3 import FMU3Slave

    class _FMU3Slave(FMU3Slave):
        #: the FMI 2.0-style Python logger (component, name, status, category, message) set by FMUInstance
        py_logger = None

        def instantiate(self, callbacks=None, loggingOn=False):
            log = self.py_logger
            super().instantiate(loggingOn=loggingOn, logMessage=None if log is None else (
                lambda env, status, category, message: log(None, None, status, category, message)))

        def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
            self._experiment = (tolerance, startTime, stopTime)

        def enterInitializationMode(self):
            tolerance, start, stop = getattr(self, "_experiment", (None, 0.0, None))
            super().enterInitializationMode(tolerance=tolerance, startTime=start, stopTime=stop)

        def setReal(self, vr, values):
            return self.setFloat64(vr, values)

        def getReal(self, vr):
            return self.getFloat64(vr)

        def setInteger(self, vr, values):
            return self.setInt32(vr, values)

        def getFMUstate(self):
            return self.getFMUState()

        def setFMUstate(self, state):
            return self.setFMUState(state)

        def freeFMUstate(self, state):
            return self.freeFMUState(state)

        def serializeFMUstate(self, state):
            return self.serializeFMUState(state)

        def deSerializeFMUstate(self, data):
            return self.deserializeFMUState(data)

        def getString(self, vr):  # bytes, as fmpy's FMU2Slave gives
            return [v.encode() if isinstance(v, str) else v for v in super().getString(vr)]

        def fmi2FreeInstance(self, component):
            return self.fmi3FreeInstance(component)

    return _FMU3Slave
