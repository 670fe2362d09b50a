"""The sensor block (beyond the paper): faults between the vehicle's true state and what the controller measures
(:mod:`..sensors`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ..parameters import SENSOR_SIGNALS, sensor_fault_specs
from ..sensors import SensorState, SignalFaults, sensor_output
from ..specs import SignalSpec, checked_values, prefixed, unprefixed
from ..windows import window_times
from .block import Block


@dataclass(frozen=True)
class SensorConfig:
    """The sensor block: the faults of each measured signal, in the order of :data:`~..parameters.SENSOR_SIGNALS`."""

    signals: tuple[SignalFaults, ...] = tuple(SignalFaults() for _ in SENSOR_SIGNALS)

    @property
    def any_enabled(self) -> bool:
        return any(f.any_enabled for f in self.signals)

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled sensor fault: the master puts a communication point on each."""
        return window_times(w for f in self.signals for w in f.windows().values())

    def fault_onsets(self, start: float) -> dict[str, float]:
        """``signal.fault`` -> onset of every enabled sensor fault."""
        return {f"{s}.{name}": w.onset for s, f in zip(SENSOR_SIGNALS, self.signals)
                for name, w in f.windows().items() if w.enabled}


_MEASURED = {"z": "depth z", "theta": "pitch angle theta", "w": "body-z velocity w", "q": "pitch rate q"}


class SensorBlock(Block):
    """Sampled sensor block: at the start of each step it reads the vehicle's true z, theta, w, q, applies each
    signal's faults (scale, bias, drift, noise, freeze) and holds the measured values over the step.  With
    every fault off the measured values are the true ones, exactly."""

    PARAMETERS = [spec for signal, unit in SENSOR_SIGNALS.items()
                  for spec in prefixed(signal, sensor_fault_specs(unit), what=f"{signal} sensor: ")]
    INPUTS = [SignalSpec(s, f"True {_MEASURED[s]} from the vehicle", unit) for s, unit in SENSOR_SIGNALS.items()]
    OUTPUTS = [SignalSpec(f"{s}_meas", f"Measured {_MEASURED[s]}: the true value with the sensor's faults, held over "
                          "the step", unit) for s, unit in SENSOR_SIGNALS.items()]
    PASSTHROUGH = {f"{s}_meas": s for s in SENSOR_SIGNALS}
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> SensorConfig:
        v = checked_values(cls.table(), values)
        return SensorConfig(tuple(SignalFaults.from_values(s, unprefixed(s, v)) for s in SENSOR_SIGNALS))

    def reset(self) -> None:
        self.memory = SensorState()
        self._active = self.config.any_enabled
        self._last: tuple | None = None

    def _compute_sample(self, inputs: tuple, t: float):
        if not self._active:  # no fault configured: the true values, and one more sample taken
            return inputs, SensorState(self.memory.samples + 1, self.memory.frozen)
        return sensor_output(inputs, t, self.config.signals, self.memory)

    def outputs(self, inputs: tuple, t: float) -> tuple:
        return tuple(self._sample(inputs, t)[0])

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        _, self.memory = self._sample(inputs, t)
        self._last = None

    def state(self) -> dict:
        return {"samples": self.memory.samples, "frozen": list(self.memory.frozen)}

    def restore(self, state: Mapping[str, Any]) -> None:
        frozen = tuple(None if v is None else float(v) for v in state["frozen"])
        if len(frozen) != len(SENSOR_SIGNALS):
            raise ValueError(f"expected {len(SENSOR_SIGNALS)} frozen values, got {len(frozen)}")
        self.memory = SensorState(int(state["samples"]), frozen)
        self._last = None
