"""An FMI 3.0 co-simulation component as the master sees it (:class:`Fmi3Instance`, on fmpy's ``FMU3Slave``): the
FMI 2.0 component's calls (:mod:`.fmi2_instance`) through FMI 3.0's functions."""
from __future__ import annotations

import ctypes

from fmpy.fmi3 import FMU3Slave

from .fmi2_instance import Fmi2Instance
from .status import FMI2_OK, check_status
from .system import Component, CosimError


class Fmi3Instance(Fmi2Instance):
    """An FMI 3.0 co-simulation component: the calls of :class:`~.fmi2_instance.Fmi2Instance` through FMI 3.0's
    functions (with their counts of values).  Its Booleans are read into a buffer of C bools and copied into the
    same int buffers as FMI 2.0's; its step has FMI 3.0's results."""

    STEP_FUNCTIONS = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3GetBoolean", "fmi3DoStep")
    REAL_TYPES = ("Float64",)
    SETTERS = {"Float64": ("fmi3SetFloat64", ctypes.c_double, float),
               "Int32": ("fmi3SetInt32", ctypes.c_int32, int), "Boolean": ("fmi3SetBoolean", ctypes.c_bool, bool),
               "String": ("fmi3SetString", ctypes.c_char_p, lambda v: str(v).encode())}

    @staticmethod
    def _value_count(n: int) -> tuple:
        return (ctypes.c_size_t(n),)

    def _instantiate(self, comp: Component, messages: list) -> None:
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=comp.name)

        def log(env, status, category, message):
            self._logged(messages, comp.name, status, message)  # fmi3Status: FMI 2.0's codes

        try:
            self.fmu.instantiate(visible=False, loggingOn=False, eventModeUsed=False, earlyReturnAllowed=False,
                                 logMessage=log)
        except Exception as e:  # noqa: BLE001 - fmpy raises a bare Exception when the instantiation returns NULL
            raise CosimError(f"{comp.name}: fmi3InstantiateCoSimulation failed: {e}") from None
        self._ask_for_discard_messages()

    def terminated_at(self) -> float | None:
        """After a step returned fmi3Discard: lastSuccessfulTime when that step set terminateSimulation, else
        None."""
        return self.last_time.value if self.step_flags[1] else None

    def enter_initialization(self, start: float, stop: float) -> None:
        self.call("fmi3EnterInitializationMode", False, 0.0, start, True, stop)

    def exit_initialization(self) -> None:
        self.call("fmi3ExitInitializationMode")

    def release(self) -> None:
        self.dll.fmi3Terminate(self.c)
        self.fmu.freeInstance()

    def state_bytes(self) -> bytes:
        state = self.fmu.getFMUState()
        data = bytes(self.fmu.serializeFMUState(state))
        self.fmu.freeFMUState(state)
        return data

    def restore_state(self, data: bytes) -> None:
        state = self.fmu.deserializeFMUState(data)
        self.fmu.setFMUState(state)
        self.fmu.freeFMUState(state)

    def prepare_io(self, inputs: list[str], outputs: list[str], booleans: list[str]) -> None:
        super().prepare_io(inputs, outputs, booleans)
        self.bool_bytes = (ctypes.c_bool * max(1, self.n_bool))()
        self.step_flags = (ctypes.c_bool * 3)()   # eventHandlingNeeded, terminateSimulation, earlyReturn
        self.last_time = ctypes.c_double()

    def _read_booleans(self) -> None:
        status = self._get_bool(self.c_arg, self.bool_vr, self.n_bool_arg, self.bool_bytes, *self._bool_counts)
        if status != FMI2_OK:
            check_status(status, self.name, self.STEP_FUNCTIONS[2])
        for j in range(self.n_bool):
            self.bool_val[j] = self.bool_bytes[j]

    def do_step(self, t: ctypes.c_double, h: ctypes.c_double) -> None:
        flags = self.step_flags
        status = self._step(self.c_arg, t, h, _FMI3_TRUE, ctypes.byref(flags, 0), ctypes.byref(flags, 1),
                            ctypes.byref(flags, 2), ctypes.byref(self.last_time))
        if status != FMI2_OK:
            check_status(status, self.name, "fmi3DoStep", f"({t.value:.17g}, {h.value:.17g})")


_FMI3_TRUE = ctypes.c_bool(True)
