"""The sensor block (beyond the paper): faults between the vehicle's true state and what the controller measures
(:mod:`..sensors`)."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping

from ..parameters import SENSOR_SIGNALS, sensor_fault_specs
from ..sensors import SensorState, SignalFaults, SignalSampling, history_start, sensor_output
from ..specs import SignalSpec, checked_values, prefixed, unprefixed
from ..windows import window_times
from .block import Block


@dataclass(frozen=True)
class SensorConfig:
    """The sensor block: the faults and the sampling of each measured signal, in the order of
    :data:`~..parameters.SENSOR_SIGNALS`."""

    signals: tuple[SignalFaults, ...] = tuple(SignalFaults() for _ in SENSOR_SIGNALS)
    sampling: tuple[SignalSampling, ...] = tuple(SignalSampling() for _ in SENSOR_SIGNALS)

    @property
    def any_enabled(self) -> bool:
        return any(f.any_enabled for f in self.signals)

    @property
    def any_configured(self) -> bool:
        """Any fault enabled or any signal's sensor other than ideal: the block has something to compute."""
        return self.any_enabled or any(s.any_configured for s in self.sampling)

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled sensor fault: the master puts a communication point on each."""
        return window_times(w for f in self.signals for w in f.windows().values())

    def fault_onsets(self, start: float) -> dict[str, float]:
        """``signal.fault`` -> onset of every enabled sensor fault."""
        return {f"{s}.{name}": w.onset for s, f in zip(SENSOR_SIGNALS, self.signals)
                for name, w in f.windows().items() if w.enabled}


_MEASURED = {"z": "depth z", "theta": "pitch angle theta", "w": "body-z velocity w", "q": "pitch rate q"}


def _output_description(signal: str) -> str:
    return (f"Measured {_MEASURED[signal]}: the true value {signal}.delay before, with the sensor's faults and "
            f"quantization, sampled every {signal}.period and held until the next sample; 0.0 at every sample when "
            f"{signal}.measured is false (it then carries no information)")


class SensorBlock(Block):
    """Sampled sensor block: at the start of each step it reads the vehicle's true z, theta, w, q; at each
    signal's sample it takes the true value ``delay`` before, applies the faults (scale, bias, drift, noise,
    freeze) and the quantization, and holds the result until the next sample.  With every fault off and every
    sensor at its defaults the measured values are the true ones, exactly."""

    PARAMETERS = [spec for signal, unit in SENSOR_SIGNALS.items()
                  for spec in prefixed(signal, sensor_fault_specs(unit), what=f"{signal} sensor: ")]
    INPUTS = [SignalSpec(s, f"True {_MEASURED[s]} from the vehicle", unit) for s, unit in SENSOR_SIGNALS.items()]
    OUTPUTS = [SignalSpec(f"{s}_meas", _output_description(s), unit) for s, unit in SENSOR_SIGNALS.items()]
    PASSTHROUGH = {f"{s}_meas": s for s in SENSOR_SIGNALS}
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> SensorConfig:
        v = checked_values(cls.table(), values)
        return SensorConfig(tuple(SignalFaults.from_values(s, unprefixed(s, v)) for s in SENSOR_SIGNALS),
                            tuple(SignalSampling.from_values(unprefixed(s, v)) for s in SENSOR_SIGNALS))

    def reset(self) -> None:
        self.memory = SensorState()
        # each signal's inputs (t_i, x_i) received at the communication points, pruned to what its delay needs
        self.histories = tuple(deque() for _ in SENSOR_SIGNALS)
        self._active = self.config.any_configured
        self._delayed = [(i, s.delay) for i, s in enumerate(self.config.sampling) if s.measured and s.delay != 0.0]
        self._last: tuple | None = None

    def _compute_sample(self, inputs: tuple, t: float):
        if not self._active:  # nothing configured: the true values, and one more sample taken
            return inputs, self.memory._replace(samples=self.memory.samples + 1)
        return sensor_output(inputs, t, self.config.signals, self.memory, self.config.sampling, self.histories,
                             self.start_time)

    def outputs(self, inputs: tuple, t: float) -> tuple:
        return tuple(self._sample(inputs, t)[0])

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        _, self.memory = self._sample(inputs, t)
        for i, delay in self._delayed:
            history = self.histories[i]
            history.append((t, inputs[i]))
            for _ in range(history_start(history, t, delay)):
                history.popleft()
        self._last = None

    def state(self) -> dict:
        m = self.memory
        return {"samples": m.samples, "frozen": list(m.frozen), "held": list(m.held),
                "next_sample": list(m.next_sample),
                "history": [[[ti, xi] for ti, xi in history] for history in self.histories]}

    def restore(self, state: Mapping[str, Any]) -> None:
        missing = [key for key in ("samples", "frozen", "held", "next_sample", "history") if key not in state]
        if missing:
            raise ValueError(f"the sensor block's state has no {', '.join(missing)}")
        frozen, held = _optional_numbers(state["frozen"], "frozen"), _optional_numbers(state["held"], "held")
        next_sample = _per_signal(state["next_sample"], "next_sample")
        if not all(type(j) is int and 0 <= j < 2 ** 53 for j in next_sample):
            raise ValueError(f"expected next_sample indices as integers in [0, 2**53), got {next_sample!r}")
        histories = tuple(deque(_history(h, s)) for h, s in zip(_per_signal(state["history"], "history"),
                                                                   SENSOR_SIGNALS))
        self.memory = SensorState(int(state["samples"]), frozen, held, tuple(next_sample))
        self.histories = histories
        self._last = None


def _per_signal(values: Any, what: str) -> list:
    """``values`` as a list of one entry per signal, or ValueError."""
    if not isinstance(values, (list, tuple)) or len(values) != len(SENSOR_SIGNALS):
        n = len(values) if isinstance(values, (list, tuple)) else type(values).__name__
        raise ValueError(f"expected {len(SENSOR_SIGNALS)} {what} values, got {n}")
    return list(values)


def _optional_numbers(values: Any, what: str) -> tuple:
    """One float or None per signal (frozen and held values), or ValueError."""
    values = _per_signal(values, what)
    if not all(v is None or _is_number(v) for v in values):
        raise ValueError(f"expected {what} values as numbers or null, got {values!r}")
    return tuple(None if v is None else float(v) for v in values)


def _history(pairs: Any, signal: str) -> list[tuple[float, float]]:
    """A signal's history as (t_i, x_i) pairs of finite numbers in time order, or ValueError."""
    if not isinstance(pairs, (list, tuple)) or not all(
            isinstance(p, (list, tuple)) and len(p) == 2 and all(_is_number(v) and math.isfinite(v) for v in p)
            for p in pairs):
        raise ValueError(f"expected the {signal} history as [time, value] pairs of finite numbers")
    times = [float(p[0]) for p in pairs]
    if any(b < a for a, b in zip(times, times[1:])):
        raise ValueError(f"the {signal} history's times are not in order")
    return [(float(ti), float(xi)) for ti, xi in pairs]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
