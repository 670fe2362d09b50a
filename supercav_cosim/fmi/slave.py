"""The pythonfmu slave that turns a block of ``model/`` into an FMU (no equations here), inside the FMI 2.0 and the
FMI 3.0 FMU alike: pythonfmu is an FMI 2.0 exporter, and the FMI 3.0 FMU's function table (native/
fmi3_functions.c) wraps the same slave.

A slave in ``fmu_src/`` names its block (``block = PlantBlock``) and its description; :class:`BlockSlave`
registers the FMI variables of the block's variables table (:mod:`.variables`) and gives every FMU the same
behaviour:

* every variable's value lives in one buffer of doubles indexed by value reference, followed by three slots:
  the instance's mode, an "outputs may be stale" flag and the time.  In an FMU the buffer is C memory owned by
  the native shim (``native/shim_python.c``), which answers fmi2Get*/fmi2Set* from it without entering Python
  (docs/FMUS.md has the table of which calls take which path); elsewhere (pythonfmu's build) it is a local array;
* parameters are checked when set (range, type, NaN) and again, across fields, when initialisation ends;
  inputs must be finite and within their bounds.  A bad value is not applied; it is reported through the
  FMI logger with the variable's name and status error (the shim returns fmi2Error, not fmi2Fatal);
* fmi2DoStep must start at the FMU's current time and have a finite, positive step size; otherwise it is
  refused with both numbers in the message, as the Modelica Reference-FMUs do; the calls legal in each mode are
  declared in :mod:`.state_machine`;
* no exception escapes to pythonfmu (which would make it fmi2Fatal): an unexpected one is logged as an error
  and leaves the instance in an error state, in which doStep refuses to run;
* outputs are available in initialisation mode and follow the inputs set there, so a master can exchange
  values before the first step; after each step every output is in the buffer;
* get/set FMU state covers the whole internal state, checked whole before it is taken (:mod:`.slave_states`).

This module runs inside the FMUs (it is vendored with ``model/``): standard library, pythonfmu and
``model/`` only.  The slave modules import :class:`BlockSlave` *as* ``Fmi2Slave`` (``class X(Fmi2Slave):``)
because pythonfmu's export library finds the slave class by that literal pattern in the module's source.
"""
from __future__ import annotations

import math
import struct
import sys
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from ..model.blocks.block import Block
from ..model.specs import EnvelopeError, ParameterError, ParameterSpec, SignalSpec, real_value_error
from .slave_states import SlaveStates
from .state_machine import FIXED_PARAMETER_MODES, MODES
from .variables import Variable, variables

AUTHOR = "supercav-cosim"
LICENSE = "MIT"

LOG_CATEGORIES = {
    "logStatusWarning": "Messages with status warning",
    "logStatusDiscard": "Messages with status discard: why the model cannot go on (a vehicle outside the model's "
                        "envelope: the variable, its value and the limit), logged as fmi2DoStep returns fmi2Discard",
    "logStatusError": "Messages with status error: bad inputs, bad parameters, failed steps",
    "logStatusFatal": "Messages with status fatal",
    "logAll": "All messages",
}

#: relative tolerance on fmi2DoStep's currentCommunicationPoint against the FMU's time: a host's clock that
#: adds h each step, or converts integer nanoseconds, differs from the FMU's t + h by a few ulps
TIME_RELATIVE_TOLERANCE = 1e-9
#: the platform folders of the FMU's runtime: FMI 2.0's, FMI 3.0's (fmi/packaging.py builds into them)
PLATFORMS = ("linux64", "x86_64-linux")
#: the mode slot's value in step mode, which every step and every refresh reads
_STEP = float(MODES.index("step"))
#: the native shim's Python module, by shim path (one per FMU binary)
_SHIM_MODULES: dict[str, Any] = {}
#: references to the slave modules' globals, one per class statement run (see BlockSlave.__init_subclass__)
_SLAVE_MODULE_GLOBALS: list[dict] = []


#: pythonfmu's variable classes and enumerations of the table's kinds and words
_TYPES = {float: Real, int: Integer, bool: Boolean}
_CAUSALITIES = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input, "output": Fmi2Causality.output}
_VARIABILITIES = {"fixed": Fmi2Variability.fixed, "continuous": Fmi2Variability.continuous,
                  "discrete": Fmi2Variability.discrete}


def _shared_buffer(resources: str | None, model: str, size: int, step, refresh, check_state):
    """(the native shim's value buffer of this instance, the shim's module), or a local buffer and None where
    there is no shim (the build).  The shim then calls ``step(t, h)`` for fmi2DoStep, ``refresh()`` before
    it answers a get of outputs that may be stale, and ``check_state(payload)`` before a serialized state is
    decoded, directly rather than through pythonfmu's export layer."""
    if resources:
        # FMI 2.0's platform folder, or FMI 3.0's (fmi/packaging.py)
        binaries = [Path(resources).parent / "binaries" / platform / f"{model}.so" for platform in PLATFORMS]
        shim = next((b for b in binaries if b.is_file()), binaries[0])
        module = _SHIM_MODULES.get(str(shim))
        if module is None and shim.is_file():
            import importlib.machinery
            import importlib.util
            loader = importlib.machinery.ExtensionFileLoader("_supercav_shim", str(shim))
            spec = importlib.util.spec_from_file_location("_supercav_shim", str(shim), loader=loader)
            module = _SHIM_MODULES[str(shim)] = importlib.util.module_from_spec(spec)
        if module is not None:
            view = module.attach(8 * size, step, refresh, check_state)
            if view is not None:
                return view.cast("d"), module
    return memoryview(bytearray(8 * size)).cast("d"), None


class BlockSlave(SlaveStates, Fmi2Slave):
    """Base of the project's slaves: a subclass sets ``block`` (a :class:`~..model.blocks.block.Block` class)."""

    block: type[Block] = Block
    log_categories = LOG_CATEGORIES
    author = AUTHOR
    license = LICENSE
    #: the paper's experiments: 20 s at h = 1 ms
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    # ---- construction ------------------------------------------------------------------------
    def __init_subclass__(cls, **kwargs):
        # pythonfmu 0.7's export library (findClass in PySlaveInstance.cpp) runs the slave module's source again
        # in the module's globals on every fmi2Instantiate, and then releases those globals with Py_DECREF
        # although PyModule_GetDict lent them: one reference lost per instantiation.  A slave module whose
        # functions hold no reference to its globals (ours declare, they define no function) then has its
        # __dict__ freed under it and the garbage collector crashes the host.  That re-run defines the slave
        # class again, so one reference kept here per class statement gives back, before the Py_DECREF, the
        # one each re-run takes; the first, at import, is the module's spare.
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _SLAVE_MODULE_GLOBALS.append(vars(module))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        table = variables(self.block)
        self._params: list[tuple[int, ParameterSpec]] = [(v.vr, v.spec) for v in table if v.causality == "parameter"]
        self._in_lo = len(self._params)
        self._out_lo = self._in_hi = self._in_lo + len(self.block.INPUTS)
        for v in table:   # in value-reference order: the vr pythonfmu gives each is v.vr
            self.register_variable(self._registered(v), nested=False)
        self._out_hi = n = len(self.vars)
        # the shim's buffer after the values: the mode, the "outputs may be stale" flag and the time
        self._mode_slot, self._stale_slot, self._time_slot = n, n + 1, n + 2
        # outputs, then the stale flag (0), written into the buffer in one call
        self._pack_outputs = struct.Struct(f"{n - self._out_lo}d").pack_into
        self._buf, self._shim = _shared_buffer(kwargs.get("resources"), type(self).__name__, n + 3, self.do_step,
                                               self._refresh_outputs, self.check_state_bytes)
        for v in table:
            self._buf[v.vr] = float(v.start)
        self._bytes = self._buf.cast("B")
        self.model: Block | None = None
        self.start_time = 0.0
        self.time = 0.0
        self.mode = "instantiated"
        self._buf[self._stale_slot] = 1.0

    def _registered(self, v: Variable):
        """The pythonfmu variable of table row ``v``: getter and setter on the value buffer, bound to its vr."""
        vr, kind = v.vr, v.kind
        kw = {"causality": _CAUSALITIES[v.causality], "variability": _VARIABILITIES[v.variability],
              "description": v.description}
        if v.causality == "output":
            return _TYPES[kind](v.name, getter=lambda: kind(self._current_outputs()[vr - self._out_lo]), **kw)
        setter = self._set_parameter if v.causality == "parameter" else self._set_input
        return _TYPES[kind](v.name, getter=lambda: kind(self._buf[vr]),
                            setter=lambda value, spec=v.spec: setter(vr, spec, value), **kw)

    @property
    def time(self) -> float:
        """The slave's time, s: kept in the shim's buffer, where the FMI 3.0 layer reads it (fmi3_functions.c)."""
        return self._buf[self._time_slot]

    @time.setter
    def time(self, value: float) -> None:
        self._buf[self._time_slot] = value

    @property
    def mode(self) -> str:
        """One of :data:`MODES`, kept in the buffer where the shim reads it."""
        return MODES[int(self._buf[self._mode_slot])]

    @mode.setter
    def mode(self, value: str) -> None:
        self._buf[self._mode_slot] = float(MODES.index(value))

    def parameter_values(self) -> dict[str, Any]:
        """The parameters now, by name, as the block's kinds (float, int, bool)."""
        buf = self._buf
        return {spec.name: spec.kind(buf[vr]) for vr, spec in self._params}

    def _inputs(self) -> tuple:
        return tuple(self._buf[self._in_lo:self._in_hi])

    # ---- errors and logging --------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None, debug=None) -> None:
        # in a call the shim makes directly, straight to the host; otherwise queued for pythonfmu to pass on
        if self._shim is not None and self._shim.log(int(status), category or "", msg):
            return
        super().log(msg, status, category, debug)

    def error(self, message: str, fatal_to_instance: bool = False) -> None:
        self.log(message, Fmi2Status.error, "logStatusError")
        if fatal_to_instance:
            self.mode = "error"

    def _guard(self, what: str, fn, *args):
        try:
            return fn(*args)
        except ParameterError as e:
            self.error(f"parameter {e.name} = {e.value!r}: {e.reason}", fatal_to_instance=True)
        except Exception as e:  # noqa: BLE001 - nothing may escape to pythonfmu (it would be fmi2Fatal)
            self.error(f"{what} failed: {type(e).__name__}: {e}", fatal_to_instance=True)
        return None

    # ---- setters (the shim checks and applies sets itself; these serve a host without it) -----------
    def _set_parameter(self, vr: int, spec: ParameterSpec, value: Any) -> None:
        if self.mode not in FIXED_PARAMETER_MODES:
            self.error(f"parameter {spec.name} is fixed after initialisation; value {value!r} not applied")
            return
        try:
            self._buf[vr] = float(spec.check(value))
        except ParameterError as e:
            self.error(f"parameter {spec.name} = {value!r}: {e.reason}; value not applied")
            return
        self._buf[self._stale_slot] = 1.0

    def _set_input(self, vr: int, sig: SignalSpec, value: Any) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            self.error(f"input {sig.name} = {value!r}: not finite; the previous value {self._buf[vr]!r} is kept")
            return
        reason = real_value_error(sig, float(value))
        if reason:  # the shim's wording (shim_values.c set_value)
            self.error(f"input {sig.name} = {value!r}: {reason}; the previous value {self._buf[vr]!r} is kept")
            return
        self._buf[vr] = float(value)
        self._buf[self._stale_slot] = 1.0

    def set_real(self, vrs, values):
        self._guard("fmi2SetReal", super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._guard("fmi2SetInteger", super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guard("fmi2SetBoolean", super().set_boolean, vrs, values)

    def get_real(self, vrs):
        out = self._guard("fmi2GetReal", super().get_real, vrs)
        return out if out is not None else [math.nan] * len(vrs)

    def get_integer(self, vrs):
        out = self._guard("fmi2GetInteger", super().get_integer, vrs)
        return out if out is not None else [0] * len(vrs)

    def get_boolean(self, vrs):
        out = self._guard("fmi2GetBoolean", super().get_boolean, vrs)
        return out if out is not None else [False] * len(vrs)

    # ---- outputs -------------------------------------------------------------------------------
    def _write_outputs(self, outputs: tuple) -> None:
        self._pack_outputs(self._bytes, 8 * self._out_lo, *outputs)
        self._buf[self._stale_slot] = 0.0

    def _refresh_outputs(self) -> None:
        """What the shim calls before it answers a get of outputs that may be stale."""
        self._guard("computing outputs", self._current_outputs)

    def _current_outputs(self) -> memoryview:
        """The outputs now, computed and written to the buffer when they may be stale (the one place that
        computes them outside a step)."""
        buf = self._buf
        if buf[self._stale_slot]:
            mode = buf[self._mode_slot]
            if mode == _STEP:  # a continuous block after its inputs changed; a sampled one holds its sample
                if not self.block.SAMPLED:
                    self._write_outputs(self.model.outputs(self._inputs(), self.time))
            elif mode < _STEP:  # before the first step: from the current parameters, at the start time
                self.model = self.block.from_values(self.parameter_values(), self.start_time)
                self._write_outputs(self.model.outputs(self._inputs(), self.time))
            # in error and terminated mode the outputs stay as they are
        return buf[self._out_lo:self._out_hi]

    # ---- life cycle ----------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = self.time = float(start_time)
        self._buf[self._stale_slot] = 1.0

    def enter_initialization_mode(self):
        self.mode = "initialization"
        self._buf[self._stale_slot] = 1.0

    def terminate(self):
        self.mode = "terminated"

    def exit_initialization_mode(self):
        def finish():
            self.model = self.block.from_values(self.parameter_values(), self.start_time)
            self.time = self.start_time
            self._write_outputs(self.model.outputs(self._inputs(), self.time))
            self.mode = "step"
        self._guard("fmi2ExitInitializationMode", finish)

    def do_step(self, current_time, step_size):
        t, h, now = float(current_time), float(step_size), self.time
        if self._buf[self._mode_slot] != _STEP:
            self.error(f"fmi2DoStep at t = {t!r}: the instance is not initialised or is in an error state",
                       fatal_to_instance=self.mode == "error")
            return False
        if not abs(t - now) <= TIME_RELATIVE_TOLERANCE * (abs(now) if abs(now) > 1.0 else 1.0):
            self.error(f"fmi2DoStep: expected currentCommunicationPoint = {now!r} but was {t!r}")
            return False
        if not (h > 0.0 and h < math.inf):
            self.error(f"fmi2DoStep at t = {t!r}: communicationStepSize must be finite and > 0 but was {h!r}")
            return False
        try:
            model = self.model
            inputs = self._inputs()
            if self.block.SAMPLED:
                held = model.outputs(inputs, t)
                model.advance(inputs, t, h)
            else:
                model.advance(inputs, t, h)
                held = model.outputs(inputs, t + h)
            self.time = t + h
            self._write_outputs(held)
        except EnvelopeError as e:  # the model cannot go on: an outcome of the run, reported as such
            self.log(e.reason, Fmi2Status.discard, "logStatusDiscard")
            self.time, self.mode = e.time, "step_failed"
            return False
        except Exception as e:  # noqa: BLE001 - nothing may escape to pythonfmu (it would be fmi2Fatal)
            self.error(f"fmi2DoStep at t = {t!r} failed: {type(e).__name__}: {e}", fatal_to_instance=True)
            return False
        return True
