"""The interface of the loop's blocks (plant, sensor block, controller, actuator block).

A block is what an FMU, the monolithic engine and the scenario loader all see:

* declarations: ``PARAMETERS`` (:class:`~..specs.ParameterSpec`, from :mod:`..parameters`; the onsets and ends
  of fault windows are its event sources, :meth:`Block.event_sources`), ``INPUTS`` and ``OUTPUTS``
  (:class:`~..specs.SignalSpec`), ``SAMPLED``, ``FEEDTHROUGH`` and ``PASSTHROUGH``;
* ``Block.configure(values)``: the frozen configuration from flat parameter values (FMU names), every value
  checked, missing ones at their declared defaults; :class:`~..specs.ParameterError` names a bad one;
* an instance ``Block(config, start_time)`` holds the block's memory (the plant's state, the adaptive
  estimate, the actuator positions), starting from the configured initial values;
* ``outputs(inputs, t)``: the outputs at time t from the memory and the inputs (a tuple, in ``INPUTS``
  order; ``Inputs._make(inputs)`` names them), in ``OUTPUTS`` order; it changes nothing;
* ``advance(inputs, t, h)``: the memory from t to t + h with the inputs held over the step (zero-order
  hold).  A *sampled* block (``SAMPLED``) takes its sample at t there: its outputs over [t, t + h) are
  ``outputs(inputs, t)``.  A continuous block's outputs after the step are ``outputs(inputs, t + h)``;
* ``state()`` / ``restore(state)``: the memory as JSON-able data and back.

The sampled blocks remember the last sample they computed, so ``outputs`` followed by ``advance`` with the
same inputs tuple (the same object: tuples cannot change) and time evaluates the control law (or the fault
model) once; the result is the same as evaluating it twice.
"""
from __future__ import annotations

from collections import namedtuple
from typing import Any, ClassVar, Mapping

from ..specs import ParameterSpec, SignalSpec, spec_table


class Block:
    """Base of the blocks (see the module docstring for the interface)."""

    PARAMETERS: ClassVar[list[ParameterSpec]] = []
    INPUTS: ClassVar[list[SignalSpec]] = []
    OUTPUTS: ClassVar[list[SignalSpec]] = []
    #: a sampled (zero-order-hold) block computes its outputs at the start of a step and holds them
    SAMPLED: ClassVar[bool] = False
    #: outputs that depend directly on inputs: output name -> input names
    FEEDTHROUGH: ClassVar[dict[str, list[str]]] = {}
    #: outputs that equal an input when the block does nothing (a fault-free sensor): output -> input
    PASSTHROUGH: ClassVar[dict[str, str]] = {}
    #: the inputs as a named tuple (``Inputs._make(inputs).z``), made from ``INPUTS`` for each block class
    Inputs: ClassVar[type]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.Inputs = namedtuple(f"{cls.__name__}Inputs", [s.name for s in cls.INPUTS])

    def __init__(self, config: Any, start_time: float = 0.0):
        self.config = config
        self.start_time = start_time
        self.reset()

    @classmethod
    def table(cls) -> dict[str, ParameterSpec]:
        """The parameters by name."""
        return spec_table(cls.PARAMETERS)

    @classmethod
    def event_sources(cls) -> dict[str, str]:
        """The parameters that are event times (a fault window's onset or end), each with the Boolean parameter
        that enables its window (``ParameterSpec.window_flag``): the master puts a communication point on each
        time, an FMI 3.0 FMU returns early at it."""
        return {s.name: s.window_flag for s in cls.PARAMETERS if s.window_flag is not None}

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> Any:
        """The block's configuration from flat parameter values (raises ParameterError)."""
        raise NotImplementedError

    @classmethod
    def from_values(cls, values: Mapping[str, Any], start_time: float = 0.0) -> "Block":
        """A block configured from flat parameter values, at its initial memory."""
        return cls(cls.configure(values), start_time)

    def reset(self) -> None:
        """Back to the configured initial memory."""
        raise NotImplementedError

    def _sample(self, inputs: tuple, t: float) -> Any:
        """A sampled block's sample at t, computed by ``_compute_sample`` once for the same inputs tuple and
        time (``outputs`` then ``advance``); ``self._last = None`` forgets it when the memory changes."""
        last = self._last
        if last is None or last[0] is not inputs or last[1] != t:
            last = self._last = (inputs, t, self._compute_sample(inputs, t))
        return last[2]

    def _compute_sample(self, inputs: tuple, t: float) -> Any:
        raise NotImplementedError

    def outputs(self, inputs: tuple, t: float) -> tuple:
        raise NotImplementedError

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        raise NotImplementedError

    def state(self) -> dict:
        raise NotImplementedError

    def restore(self, state: Mapping[str, Any]) -> None:
        raise NotImplementedError
