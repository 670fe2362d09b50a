"""The pythonfmu slave that turns a block of ``model/`` into an FMI 2.0 co-simulation FMU (no equations here).

A slave in ``fmu_src/`` names its block (``block = PlantBlock``) and its description; :class:`BlockSlave`
declares the FMI variables from the block's declarations and gives every FMU the same behaviour:

* parameters are checked when set (range, type, NaN) and again, across fields, when initialisation ends;
  inputs must be finite.  A bad value is not applied; it is reported through the FMI logger with the
  variable's name and status error (the FMU's native shim then returns fmi2Error, not fmi2Fatal);
* fmi2DoStep must start at the FMU's current time and have a finite, positive step size; otherwise it is
  refused with both numbers in the message, as the Modelica Reference-FMUs do;
* no exception escapes to pythonfmu (which would make it fmi2Fatal): an unexpected one is logged as an error
  and leaves the instance in an error state, in which doStep refuses to run;
* outputs are available in initialisation mode and follow the inputs set there, so a master can exchange
  values before the first step;
* get/set FMU state covers the whole internal state (block memory, inputs, time, mode), and serialises to JSON.

This module runs inside the FMUs (it is vendored with ``model/``): standard library, pythonfmu and
``model/`` only.  The slave modules import :class:`BlockSlave` *as* ``Fmi2Slave`` (``class X(Fmi2Slave):``)
because pythonfmu's export library finds the slave class by that literal pattern in the module's source.
"""
from __future__ import annotations

import json
import math
import sys
from typing import Any

from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from ..model.blocks import Block
from ..model.specs import ParameterError, SignalSpec

AUTHOR = "supercav-cosim"
LICENSE = "MIT"
VERSION = "0.1.0"

LOG_CATEGORIES = {
    "logStatusWarning": "Messages with status warning",
    "logStatusError": "Messages with status error: bad inputs, bad parameters, failed steps",
    "logStatusFatal": "Messages with status fatal",
    "logAll": "All messages",
}

#: relative tolerance on fmi2DoStep's currentCommunicationPoint against the FMU's time: a host's clock that
#: adds h each step, or converts integer nanoseconds, differs from the FMU's t + h by a few ulps
TIME_RELATIVE_TOLERANCE = 1e-9


#: references to the slave modules' globals, one per class statement run (see BlockSlave.__init_subclass__)
_SLAVE_MODULE_GLOBALS: list[dict] = []


def _variable(kind: type, name: str, **kw):
    return {float: Real, int: Integer, bool: Boolean}[kind](name, **kw)


class BlockSlave(Fmi2Slave):
    """Base of the project's slaves: a subclass sets ``block`` (a :class:`~..model.blocks.Block` class)."""

    block: type[Block] = Block
    log_categories = LOG_CATEGORIES
    author = AUTHOR
    license = LICENSE
    version = VERSION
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
        self.values: dict[str, Any] = {s.name: s.default for s in block.PARAMETERS}
        self.inputs: list[Any] = [s.start for s in block.INPUTS]
        self.model: Block | None = None
        self._outputs: tuple | None = None
        self._specs = {s.name: s for s in block.PARAMETERS}
        self.mode = "instantiated"   # instantiated | initialization | step | error
        self.start_time = 0.0
        self.time = 0.0
        for spec in block.PARAMETERS:
            self.register_variable(_variable(
                spec.kind, spec.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=spec.description, getter=lambda n=spec.name: self.values[n],
                setter=lambda v, n=spec.name: self._set_parameter(n, v)), nested=False)
        for i, sig in enumerate(block.INPUTS):
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous if sig.kind is float else Fmi2Variability.discrete,
                description=sig.description, getter=lambda i=i: self.inputs[i],
                setter=lambda v, i=i: self._set_input(i, v)), nested=False)
        for i, sig in enumerate(block.OUTPUTS):
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.output, variability=self.output_variability(sig),
                description=sig.description, getter=lambda i=i: self._output(i)), nested=False)
        # fast paths of the per-step calls: value reference -> input / output position
        by_name = {v.name: vr for vr, v in self.vars.items()}
        self._input_by_vr = {by_name[s.name]: i for i, s in enumerate(block.INPUTS) if s.kind is float}
        self._output_by_vr = {by_name[s.name]: i for i, s in enumerate(block.OUTPUTS) if s.kind is float}
        self._bool_output_by_vr = {by_name[s.name]: i for i, s in enumerate(block.OUTPUTS) if s.kind is bool}

    @classmethod
    def output_variability(cls, sig: SignalSpec) -> Fmi2Variability:
        """discrete for sampled blocks and booleans, continuous otherwise."""
        continuous = sig.kind is float and not cls.block.SAMPLED
        return Fmi2Variability.continuous if continuous else Fmi2Variability.discrete

    # ---- errors and logging --------------------------------------------------------------------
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

    # ---- setters -------------------------------------------------------------------------------
    def _set_parameter(self, name: str, value: Any) -> None:
        if self.mode in ("step", "error"):
            self.error(f"parameter {name} is fixed after initialisation; value {value!r} not applied")
            return
        try:
            self.values[name] = self._specs[name].check(value)
        except ParameterError as e:
            self.error(f"parameter {name} = {value!r}: {e.reason}; value not applied")
            return
        self._outputs = None

    def _set_input(self, i: int, value: Any) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            self.error(f"input {self.block.INPUTS[i].name} = {value!r}: not finite; the previous value "
                       f"{self.inputs[i]!r} is kept")
            return
        self.inputs[i] = value
        if self.mode != "step" or not self.block.SAMPLED:
            self._outputs = None   # outputs follow the inputs, except those held by a sampled block

    def set_real(self, vrs, values):
        if self.mode == "step":
            try:  # the per-step call: inputs only (a KeyError sends anything else to the generic path)
                positions = [self._input_by_vr[vr] for vr in vrs]
            except KeyError:
                positions = None
            if positions is not None:
                # _set_input inlined for finite values (this runs on every step); it handles the rest
                current = self.inputs
                for i, v in zip(positions, values):
                    if math.isfinite(v):
                        current[i] = v
                    else:
                        self._set_input(i, v)
                if not self.block.SAMPLED:
                    self._outputs = None
                return
        self._guard("fmi2SetReal", super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._guard("fmi2SetInteger", super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guard("fmi2SetBoolean", super().set_boolean, vrs, values)

    def _fast_outputs(self, vrs, index, convert):
        """The per-step read: outputs only, in step mode; None when the generic path must answer."""
        if self.mode != "step":
            return None
        try:
            positions = [index[vr] for vr in vrs]
        except KeyError:
            return None
        try:
            out = self._outputs if self._outputs is not None else self._current_outputs()
        except Exception as e:  # noqa: BLE001 - nothing may escape to pythonfmu (it would be fmi2Fatal)
            self.error(f"computing outputs failed: {type(e).__name__}: {e}", fatal_to_instance=True)
            return [convert(0)] * len(vrs)
        return [convert(out[i]) for i in positions]

    def get_real(self, vrs):
        fast = self._fast_outputs(vrs, self._output_by_vr, float)
        if fast is not None:
            return fast
        out = self._guard("fmi2GetReal", super().get_real, vrs)
        return out if out is not None else [math.nan] * len(vrs)

    def get_integer(self, vrs):
        out = self._guard("fmi2GetInteger", super().get_integer, vrs)
        return out if out is not None else [0] * len(vrs)

    def get_boolean(self, vrs):
        fast = self._fast_outputs(vrs, self._bool_output_by_vr, bool)
        if fast is not None:
            return fast
        out = self._guard("fmi2GetBoolean", super().get_boolean, vrs)
        return out if out is not None else [False] * len(vrs)

    # ---- outputs -------------------------------------------------------------------------------
    def _current_outputs(self) -> tuple:
        """The outputs now, computed when first asked for after a change (the single place that does it)."""
        if self._outputs is None:
            if self.mode == "error":
                return tuple(sig.start for sig in self.block.OUTPUTS)
            if self.mode != "step":
                # before the first step: from the current parameters, at the start time
                self.model = self.block.from_values(self.values, self.start_time)
            self._outputs = self.model.outputs(tuple(self.inputs), self.time)
        return self._outputs

    def _output(self, i: int):
        return self._current_outputs()[i]

    # ---- life cycle ----------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = self.time = float(start_time)

    def enter_initialization_mode(self):
        self.mode = "initialization"
        self._outputs = None

    def exit_initialization_mode(self):
        def finish():
            self.model = self.block.from_values(self.values, self.start_time)
            self.time = self.start_time
            self._outputs = self.model.outputs(tuple(self.inputs), self.time)
            self.mode = "step"
        self._guard("fmi2ExitInitializationMode", finish)

    def do_step(self, current_time, step_size):
        t, h = float(current_time), float(step_size)
        if self.mode != "step":
            self.error(f"fmi2DoStep at t = {t!r}: the instance is not initialised or is in an error state",
                       fatal_to_instance=self.mode == "error")
            return False
        if not abs(t - self.time) <= TIME_RELATIVE_TOLERANCE * max(1.0, abs(self.time)):
            self.error(f"fmi2DoStep: expected currentCommunicationPoint = {self.time!r} but was {t!r}")
            return False
        if not (math.isfinite(h) and h > 0.0):
            self.error(f"fmi2DoStep at t = {t!r}: communicationStepSize must be finite and > 0 but was {h!r}")
            return False
        return bool(self._guard(f"fmi2DoStep at t = {t!r}", self._step, t, h))

    def _step(self, t: float, h: float) -> bool:
        model = self.model
        inputs = tuple(self.inputs)
        held = model.outputs(inputs, t) if self.block.SAMPLED else None
        model.advance(inputs, t, h)
        self.time = t + h
        self._outputs = held
        return True

    # ---- FMU state -----------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict:
        return json.loads(json.dumps({
            "values": self.values, "inputs": self.inputs, "mode": self.mode, "time": self.time,
            "start_time": self.start_time, "outputs": self._outputs,
            "memory": self.model.state() if self.model is not None else None}))

    def _set_fmu_state(self, state: dict) -> None:
        def restore():
            self.values = dict(state["values"])
            self.inputs = list(state["inputs"])
            self.mode = state["mode"]
            self.time = state["time"]
            self.start_time = state["start_time"]
            self.model = None
            if state["memory"] is not None:
                self.model = self.block.from_values(self.values, self.start_time)
                self.model.restore(state["memory"])
            self._outputs = tuple(state["outputs"]) if state["outputs"] is not None else None
        self._guard("fmi2SetFMUstate", restore)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        return json.loads(state.decode("utf-8"))
