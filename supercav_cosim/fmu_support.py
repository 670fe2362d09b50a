"""FMI glue shared by the three pythonfmu slaves (no equations here).

:class:`SupercavFmu` declares the FMI variables of a block from its :class:`ParameterSpec` and
:class:`SignalSpec` lists, and gives every slave the same behaviour:

* parameters are checked when set (range, type, NaN) and again, across fields, when initialisation ends;
  inputs must be finite.  A bad value is not applied; it is reported through the FMI logger with the
  variable's name and status error (the FMU's native shim then returns fmi2Error, not fmi2Fatal);
* no exception escapes to pythonfmu (which would make it fmi2Fatal): an unexpected one is logged as an error
  and leaves the instance in an error state, in which doStep refuses to run;
* outputs are available in initialisation mode and follow the inputs set there, so a master can exchange
  values before the first step;
* get/set FMU state covers the whole internal state (block memory, time, mode), and serialises to JSON.

The slave modules import this class *as* ``Fmi2Slave`` (``class X(Fmi2Slave):``) because pythonfmu's export
library finds the slave class by that literal pattern in the module's source.
"""
from __future__ import annotations

import json
import math
from typing import Any

from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from .parameters import ParameterError, ParameterSpec, SignalSpec

AUTHOR = "supercav-cosim"
LICENSE = "MIT"
VERSION = "0.1.0"

LOG_CATEGORIES = {
    "logStatusWarning": "Messages with status warning",
    "logStatusError": "Messages with status error: bad inputs, bad parameters, failed steps",
    "logStatusFatal": "Messages with status fatal",
    "logAll": "All messages",
}


def _variable(kind: type, name: str, **kw):
    return {float: Real, int: Integer, bool: Boolean}[kind](name, **kw)


class SupercavFmu(Fmi2Slave):
    """Base of the project's slaves.  Subclasses set the spec lists and implement the four hooks."""

    PARAMETERS: list[ParameterSpec] = []
    INPUTS: list[SignalSpec] = []
    OUTPUTS: list[SignalSpec] = []
    #: A sampled (zero-order-hold) block keeps the outputs it computed at the start of a step; a continuous
    #: block's outputs are functions of its state at the end of the step and of its current inputs.
    SAMPLED = False
    log_categories = LOG_CATEGORIES
    author = AUTHOR
    license = LICENSE
    version = VERSION
    #: the paper's experiments: 20 s at h = 1 ms
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)
    #: outputs that depend directly on inputs (name -> input names): ModelStructure/Outputs dependencies
    FEEDTHROUGH: dict[str, list[str]] = {}

    # ---- hooks -------------------------------------------------------------------------------
    def configure(self, values: dict[str, Any]) -> None:
        """Build the block's configuration and initial memory from parameter values (may raise
        ParameterError)."""
        raise NotImplementedError

    def sample_outputs(self, t: float, commit: bool) -> tuple:
        """The outputs at time t from the current inputs and memory, in OUTPUTS order.  ``commit`` is true
        when called at the start of a step (the block may then update its memory)."""
        raise NotImplementedError

    def advance(self, t: float, h: float) -> None:
        """Integrate the block's continuous memory from t to t + h (after sample_outputs)."""

    def internal_state(self) -> dict:
        """JSON-able copy of the memory (for get/set FMU state)."""
        return {}

    def restore_internal_state(self, state: dict) -> None:
        """Inverse of internal_state."""

    # ---- construction ------------------------------------------------------------------------
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values: dict[str, Any] = {s.name: s.default for s in self.PARAMETERS}
        self.inputs: dict[str, Any] = {s.name: s.start for s in self.INPUTS}
        self._outputs: tuple | None = None
        self._specs = {s.name: s for s in self.PARAMETERS}
        self.mode = "instantiated"   # instantiated | initialization | step | error
        self.start_time = 0.0
        self.time = 0.0
        for spec in self.PARAMETERS:
            self.register_variable(_variable(
                spec.kind, spec.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=spec.description, getter=lambda n=spec.name: self.values[n],
                setter=lambda v, n=spec.name: self._set_parameter(n, v)), nested=False)
        for sig in self.INPUTS:
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous if sig.kind is float else Fmi2Variability.discrete,
                description=sig.description, getter=lambda n=sig.name: self.inputs[n],
                setter=lambda v, n=sig.name: self._set_input(n, v)), nested=False)
        for i, sig in enumerate(self.OUTPUTS):
            self.register_variable(_variable(
                sig.kind, sig.name, causality=Fmi2Causality.output, variability=self.output_variability(sig),
                description=sig.description, getter=lambda i=i: self._output(i)), nested=False)
        # fast paths of the per-step calls: value reference -> input name / output position
        by_name = {v.name: vr for vr, v in self.vars.items()}
        self._input_by_vr = {by_name[s.name]: s.name for s in self.INPUTS if s.kind is float}
        self._output_by_vr = {by_name[s.name]: i for i, s in enumerate(self.OUTPUTS) if s.kind is float}
        self._bool_output_by_vr = {by_name[s.name]: i for i, s in enumerate(self.OUTPUTS) if s.kind is bool}

    def output_variability(self, sig: SignalSpec) -> Fmi2Variability:
        """discrete for sampled blocks and booleans, continuous otherwise."""
        return Fmi2Variability.continuous if sig.kind is float and not self.SAMPLED else Fmi2Variability.discrete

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

    def _set_input(self, name: str, value: Any) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            self.error(f"input {name} = {value!r}: not finite; the previous value {self.inputs[name]!r} is kept")
            return
        self.inputs[name] = value
        if self.mode != "step" or not self.SAMPLED:
            self._outputs = None   # outputs follow the inputs, except those held by a sampled block

    def set_real(self, vrs, values):
        if self.mode == "step":
            try:  # the per-step call: inputs only (a KeyError sends anything else to the generic path)
                names = [self._input_by_vr[vr] for vr in vrs]
            except KeyError:
                names = None
            if names is not None:
                # _set_input inlined for finite values (this runs on every step); it handles the rest
                current = self.inputs
                for name, v in zip(names, values):
                    if math.isfinite(v):
                        current[name] = v
                    else:
                        self._set_input(name, v)
                if not self.SAMPLED:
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
                return tuple(sig.start for sig in self.OUTPUTS)
            if self.mode == "step":
                self._outputs = self.sample_outputs(self.time, commit=False)
            else:
                # before the first step: configure from the current parameters, sample without committing
                self.configure(self.values)
                self._outputs = self.sample_outputs(self.start_time, commit=False)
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
            self.configure(self.values)
            self.time = self.start_time
            self._outputs = self.sample_outputs(self.start_time, commit=False)
            self.mode = "step"
        self._guard("fmi2ExitInitializationMode", finish)

    def do_step(self, current_time, step_size):
        if self.mode != "step":
            self.error(f"doStep at t = {current_time}: the instance is not initialised or is in an error state",
                       fatal_to_instance=self.mode == "error")
            return False
        return bool(self._guard(f"fmi2DoStep at t = {current_time}", self._step, float(current_time),
                                float(step_size)))

    def _step(self, t: float, h: float) -> bool:
        held = self.sample_outputs(t, commit=True) if self.SAMPLED else None
        self.advance(t, h)
        self.time = t + h
        self._outputs = held
        return True

    # ---- FMU state -----------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict:
        return json.loads(json.dumps({
            "values": self.values, "inputs": self.inputs, "mode": self.mode, "time": self.time,
            "start_time": self.start_time, "outputs": self._outputs, "internal": self.internal_state()}))

    def _set_fmu_state(self, state: dict) -> None:
        def restore():
            self.values = dict(state["values"])
            self.inputs = dict(state["inputs"])
            self.mode = state["mode"]
            self.time = state["time"]
            self.start_time = state["start_time"]
            if self.mode in ("step", "error"):
                self.configure(self.values)
            self.restore_internal_state(state["internal"])
            self._outputs = tuple(state["outputs"]) if state["outputs"] is not None else None
        self._guard("fmi2SetFMUstate", restore)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        return json.loads(state.decode("utf-8"))
