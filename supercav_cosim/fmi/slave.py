"""The pythonfmu slave that turns a block of ``model/`` into an FMI 2.0 co-simulation FMU (no equations here).

A slave in ``fmu_src/`` names its block (``block = PlantBlock``) and its description; :class:`BlockSlave`
declares the FMI variables from the block's declarations and gives every FMU the same behaviour:

* every variable's value lives in one buffer of doubles indexed by value reference, followed by two slots:
  the instance's mode and a "outputs may be stale" flag.  In an FMU the buffer is C memory owned by the
  native shim (``native/fmu_shim.c``), which answers fmi2Get*/fmi2Set* from it without entering Python (the
  table of which calls take which path is in the README); elsewhere (pythonfmu's build) it is a local array;
* parameters are checked when set (range, type, NaN) and again, across fields, when initialisation ends;
  inputs must be finite and within their bounds.  A bad value is not applied; it is reported through the
  FMI logger with the variable's name and status error (the shim returns fmi2Error, not fmi2Fatal);
* fmi2DoStep must start at the FMU's current time and have a finite, positive step size; otherwise it is
  refused with both numbers in the message, as the Modelica Reference-FMUs do;
* no exception escapes to pythonfmu (which would make it fmi2Fatal): an unexpected one is logged as an error
  and leaves the instance in an error state, in which doStep refuses to run;
* outputs are available in initialisation mode and follow the inputs set there, so a master can exchange
  values before the first step; after each step every output is in the buffer;
* get/set FMU state covers the whole internal state (the buffer, time, block memory), serialised as JSON
  behind the shim's header (format, GUID, length, checksum: fmu_shim.c).  Serialized bytes are untrusted:
  :meth:`BlockSlave.check_state_bytes` and fmi2SetFMUstate check a state whole (shape, finite times, every
  value within its variable's bounds, the block memory's shape) before anything changes, and refuse a bad
  one with fmi2Error and a message naming what is wrong.

This module runs inside the FMUs (it is vendored with ``model/``): standard library, pythonfmu and
``model/`` only.  The slave modules import :class:`BlockSlave` *as* ``Fmi2Slave`` (``class X(Fmi2Slave):``)
because pythonfmu's export library finds the slave class by that literal pattern in the module's source.
"""
from __future__ import annotations

import json
import math
import struct
import sys
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from ..model.blocks import Block
from ..model.specs import EnvelopeError, ParameterError, ParameterSpec, SignalSpec, real_value_error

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
#: the instance's modes, by the code stored in the buffer's mode slot: the FMI states of the shim's state machine
#: (fmi/native/shim.h SHIM_*, in this order; tests/fmi/test_fmi_state_machine.py checks it).  "error": the model
#: failed; only gets, FMU state, reset and free are then legal.  "step_failed" (FMI 2.0's stepFailed): fmi2DoStep
#: returned fmi2Discard because the model cannot go on (a vehicle outside its envelope),
#: fmi2GetBooleanStatus(fmi2Terminated) is true and fmi2GetRealStatus(fmi2LastSuccessfulTime) the time it stopped
#: at; fmi2Terminate is legal too
MODES = ("instantiated", "initialization", "step", "error", "terminated", "step_failed")
_GET_STATES = ("initialization", "step", "error", "terminated", "step_failed")
_SET_STATES = ("instantiated", "initialization", "step")
#: FMI 2.0's state table (as the Modelica Reference-FMUs' fmi2Functions.c): the modes in which each call is
#: legal; fmi2Instantiate, fmi2FreeInstance and fmi2Reset are legal in every mode.  Declared here once:
#: fmi/native/fmi2_functions.c's LEGAL_* masks are held to it by tests/fmi/test_fmi_state_machine.py, and the
#: property tests' oracle reads it (tests/fmi/test_fmi_call_sequences.py)
FMI2_LEGAL = {
    "fmi2SetupExperiment": ("instantiated",),
    "fmi2EnterInitializationMode": ("instantiated",),
    "fmi2ExitInitializationMode": ("initialization",),
    "fmi2DoStep": ("step",),
    "fmi2Terminate": ("step", "step_failed"),
    **dict.fromkeys(("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"), _GET_STATES),
    **dict.fromkeys(("fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"), _SET_STATES),
    **dict.fromkeys(("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                     "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"), MODES),
    **dict.fromkeys(("fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
                     "fmi2GetStringStatus"), ("step", "error", "terminated", "step_failed")),
}
#: a parameter (variability fixed) takes a new value only in these modes
FIXED_PARAMETER_MODES = ("instantiated", "initialization")
#: the mode slot's value in step mode, which every step and every refresh reads
_STEP = float(MODES.index("step"))
#: the keys of a serialized state (:meth:`BlockSlave._get_fmu_state`)
STATE_KEYS = ("buffer", "time", "start_time", "memory")


class InvalidState(ValueError):
    """An FMU state (decoded from untrusted bytes) this instance cannot take; the message says why."""


def _number(v: Any) -> bool:
    return type(v) in (int, float)


def _holds_nan(tree: Any) -> bool:
    """A decoded JSON value (lists, objects, None, numbers, booleans, strings) holds a NaN somewhere.  (A
    block's memory may hold infinities: a monitor's rate not yet seen.)"""
    stack = [tree]   # no recursion: the tree's depth is the input's
    while stack:
        v = stack.pop()
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
        elif type(v) is float and math.isnan(v):
            return True
    return False


#: the native shim's Python module, by shim path (one per FMU binary)
_SHIM_MODULES: dict[str, Any] = {}
#: references to the slave modules' globals, one per class statement run (see BlockSlave.__init_subclass__)
_SLAVE_MODULE_GLOBALS: list[dict] = []


def _variable(kind: type, name: str, **kw):
    return {float: Real, int: Integer, bool: Boolean}[kind](name, **kw)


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


class BlockSlave(Fmi2Slave):
    """Base of the project's slaves: a subclass sets ``block`` (a :class:`~..model.blocks.Block` class)."""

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
        block = self.block
        self._params: list[tuple[int, ParameterSpec]] = []
        for spec in block.PARAMETERS:
            vr = len(self.vars)   # the value reference the variable gets, bound into its getter and setter
            self._params.append((vr, spec))
            self.register_variable(_variable(
                spec.kind, spec.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=spec.description,
                getter=lambda vr=vr, k=spec.kind: k(self._buf[vr]),
                setter=lambda v, s=spec, vr=vr: self._set_parameter(vr, s, v)), nested=False)
        self._in_lo = len(self.vars)
        for sig in block.INPUTS:
            vr = len(self.vars)
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous if sig.kind is float else Fmi2Variability.discrete,
                description=sig.description,
                getter=lambda vr=vr, k=sig.kind: k(self._buf[vr]),
                setter=lambda v, s=sig, vr=vr: self._set_input(vr, s, v)), nested=False)
        self._out_lo = self._in_hi = len(self.vars)
        for sig in block.OUTPUTS:
            vr = len(self.vars)
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.output, variability=self.output_variability(sig),
                description=sig.description,
                getter=lambda vr=vr, k=sig.kind: k(self._current_outputs()[vr - self._out_lo])),
                nested=False)
        self._out_hi = n = len(self.vars)
        # the shim's buffer after the values: the mode, the "outputs may be stale" flag and the time
        self._mode_slot, self._stale_slot, self._time_slot = n, n + 1, n + 2
        # outputs, then the stale flag (0), written into the buffer in one call
        self._pack_outputs = struct.Struct(f"{n - self._out_lo}d").pack_into
        self._buf, self._shim = _shared_buffer(kwargs.get("resources"), type(self).__name__, n + 3, self.do_step,
                                               self._refresh_outputs, self.check_state_bytes)
        starts = [s.default for s in block.PARAMETERS] + [s.start for s in block.INPUTS + block.OUTPUTS]
        for vr, start in enumerate(starts):
            self._buf[vr] = float(start)
        self._bytes = self._buf.cast("B")
        self.model: Block | None = None
        self.start_time = 0.0
        self.time = 0.0
        self.mode = "instantiated"
        self._buf[self._stale_slot] = 1.0

    @property
    def time(self) -> float:
        """The slave's time, s: kept in the shim's buffer, where the FMI 3.0 layer reads it (fmi3_functions.c)."""
        return self._buf[self._time_slot]

    @time.setter
    def time(self, value: float) -> None:
        self._buf[self._time_slot] = value

    @classmethod
    def output_variability(cls, sig: SignalSpec) -> Fmi2Variability:
        """discrete for sampled blocks and booleans, continuous otherwise."""
        continuous = sig.kind is float and not cls.block.SAMPLED
        return Fmi2Variability.continuous if continuous else Fmi2Variability.discrete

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
        if reason:  # the shim's wording (fmu_shim.c set_value)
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

    # ---- FMU state -----------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict:
        return json.loads(json.dumps({
            "buffer": self._buf.tolist(), "time": self.time, "start_time": self.start_time,
            "memory": self.model.state() if self.model is not None else None}))

    def _set_fmu_state(self, state: Any) -> None:
        # everything is checked, and the block memory restored into a new block, before anything changes
        try:
            buffer, time, start_time, model = self._checked_state(state)
        except InvalidState as e:
            self.error(f"fmi2SetFMUstate: {e}; the instance is unchanged")
            return
        except Exception as e:  # noqa: BLE001 - nothing may escape to pythonfmu (it would be fmi2Fatal)
            self.error(f"fmi2SetFMUstate: the state cannot be taken ({type(e).__name__}: {e}); the instance is "
                       "unchanged")
            return
        buf = self._buf
        for i, v in enumerate(buffer):
            buf[i] = v
        self.time, self.start_time, self.model = time, start_time, model

    def check_state_bytes(self, payload) -> bool:
        """True when ``payload`` (a serialized state's JSON text; the shim has checked its header, length,
        checksum and nesting) is a state this instance can take; otherwise False, with the reason logged."""
        try:
            self._checked_state(self._fmu_state_from_bytes(bytes(payload)))
        except InvalidState as e:
            self.error(f"fmi2DeSerializeFMUstate: {e}")
            return False
        except Exception as e:  # noqa: BLE001 - nothing may escape to the shim's call
            self.error(f"fmi2DeSerializeFMUstate: the state cannot be taken ({type(e).__name__}: {e})")
            return False
        return True

    def _checked_state(self, state: Any) -> tuple[list[float], float, float, Block | None]:
        """(buffer, time, start time, block) of ``state`` when this instance can take it; otherwise raise
        :class:`InvalidState` naming the first thing wrong.  The block is built from the state's parameters
        and its memory restored, so a memory of the wrong shape is found here, not half-way through a set."""
        buffer, time, start_time = self._checked_header(state)
        mode = MODES[int(buffer[self._mode_slot])]
        values = self._checked_values(buffer)
        return buffer, time, start_time, self._checked_memory(state["memory"], mode, values, start_time)

    def _checked_header(self, state: Any) -> tuple[list[float], float, float]:
        """The state's keys, its buffer's length and numbers, its times, mode and stale flag."""
        if isinstance(state, InvalidState):
            raise state
        if not isinstance(state, dict) or sorted(state) != sorted(STATE_KEYS):
            raise InvalidState(f"expected an object with the keys {', '.join(STATE_KEYS)}")
        buffer = state["buffer"]
        if not isinstance(buffer, list) or len(buffer) != len(self._buf) or not all(_number(v) for v in buffer):
            raise InvalidState(f"expected a buffer of {len(self._buf)} numbers")
        buffer = [float(v) for v in buffer]
        for key in ("time", "start_time"):
            if not _number(state[key]) or not math.isfinite(state[key]):
                raise InvalidState(f"{key} = {state[key]!r}: not a finite number")
        time, start_time = float(state["time"]), float(state["start_time"])
        if time < start_time:
            raise InvalidState(f"time = {time!r} is before start_time = {start_time!r}")
        mode, stale = buffer[self._mode_slot], buffer[self._stale_slot]
        if buffer[self._time_slot] != time:
            raise InvalidState(f"the buffer's time {buffer[self._time_slot]!r} is not the state's time {time!r}")
        if mode not in range(len(MODES)):
            raise InvalidState(f"mode {mode!r}: expected one of 0..{len(MODES) - 1} ({', '.join(MODES)})")
        if stale not in (0.0, 1.0):
            raise InvalidState(f"the stale flag is {stale!r}: expected 0 or 1")
        return buffer, time, start_time

    def _checked_values(self, buffer: list[float]) -> dict[str, Any]:
        """The parameters in the buffer, checked as a setter checks them, and its inputs and outputs finite
        and within their bounds."""
        values = {}
        for vr, spec in self._params:
            v = buffer[vr]
            try:
                if spec.kind is not float and not v.is_integer():
                    raise ParameterError(spec.name, v, "expected an integer")
                values[spec.name] = spec.check(v if spec.kind is float else int(v))
            except ParameterError as e:
                raise InvalidState(f"parameter {spec.name} = {v!r}: {e.reason}") from None
        for vr, sig in zip(range(self._in_lo, self._out_hi), self.block.INPUTS + self.block.OUTPUTS):
            v = buffer[vr]
            if real_value_error(sig, v) is not None:
                bounds = f"[{sig.min if sig.min is not None else '-inf'}, {sig.max if sig.max is not None else 'inf'}]"
                raise InvalidState(f"{sig.name} = {v!r}: not a finite number within {bounds}")
        return values

    def _checked_memory(self, memory: Any, mode: str, values: dict[str, Any], start_time: float) -> Block | None:
        """The block built from ``values`` with ``memory`` restored (None when the mode has no memory)."""
        if mode == "step" and memory is None:
            raise InvalidState("a state in step mode needs its block memory")
        if mode in ("instantiated", "initialization") and memory is not None:
            raise InvalidState(f"a state in {mode} mode has no block memory")
        if memory is None:
            return None
        if _holds_nan(memory):
            raise InvalidState("the block memory holds a NaN")
        try:
            model = self.block.from_values(values, start_time)
            model.restore(memory)
            same = json.dumps(model.state(), sort_keys=True) == json.dumps(memory, sort_keys=True)
        except ParameterError as e:
            raise InvalidState(f"parameter {e.name} = {e.value!r}: {e.reason}") from None
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
            raise InvalidState(f"the block memory does not fit the block: {type(e).__name__}: {e}") from None
        if not same:
            raise InvalidState("the block memory does not fit the block: it does not read back as given")
        return model

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        # never raises (pythonfmu would make it fmi2Fatal): undecodable bytes give an InvalidState, which
        # fmi2SetFMUstate refuses
        try:
            return json.loads(state.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            return InvalidState(f"the state is not JSON text: {type(e).__name__}: {e}")
