"""The sensor block (beyond the paper): faults between the vehicle's true state and what the controller measures.

The paper's controller reads z, theta, w and q exactly; fault-tolerance studies also fail the sensors.  Per
measured signal (z, theta, w, q), each fault with its own window onset <= t < end like the actuator faults
(docs/MODEL.md, "Sensor faults"), the measured value m of the true value x at a sample t is, in this order:

1. scale: m = factor x;
2. bias: m += offset + amplitude sin(omega t + phase)  (the form of the additive actuator fault (42));
3. drift: m += rate (t - onset);
4. noise: m += std n_k, n_k a standard normal draw of the block's k-th sample, from ``seed`` and the signal
   alone (:func:`standard_normal`: the same seed gives the same draws in every engine and importer, and after
   an FMU state round trip);
5. freeze: while active, m is the measured value of the first sample in the window (the sensor repeats the
   reading it had at onset).

With every fault off, m = x exactly.  The block is sampled: at a communication point it reads the true
values, computes the measured ones and holds them over the step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .parameters import SENSOR_FAULT_SPECS, SENSOR_SIGNALS, default_field
from .windows import Oscillation, Window, oscillation_from_values, window_from_values

#: the sensor faults, in the order they are applied, each with a window
SENSOR_FAULTS = ("scale", "bias", "drift", "noise", "freeze")
_DEFAULTS = {s.name: s.default for s in SENSOR_FAULT_SPECS}
_MASK64 = (1 << 64) - 1


@dataclass(frozen=True)
class SignalFaults:
    """The faults of one measured signal (see the module docstring)."""

    scale_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "scale"))
    scale_factor: float = default_field(SENSOR_FAULT_SPECS, "scale.factor")
    bias_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "bias"))
    bias: Oscillation = field(default_factory=lambda: oscillation_from_values(_DEFAULTS, "bias"))
    drift_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "drift"))
    drift_rate: float = default_field(SENSOR_FAULT_SPECS, "drift.rate")
    noise_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "noise"))
    noise_std: float = default_field(SENSOR_FAULT_SPECS, "noise.std")
    noise_seed: int = default_field(SENSOR_FAULT_SPECS, "noise.seed")
    freeze_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "freeze"))

    @classmethod
    def from_values(cls, prefix: str, v: Mapping[str, Any]) -> "SignalFaults":
        """From checked flat values of one signal (names as in :data:`~.parameters.SENSOR_FAULT_SPECS`); errors
        name the parameter with ``prefix`` (the signal) in front."""
        p = f"{prefix}."
        return cls(scale_window=window_from_values(v, "scale", p), scale_factor=v["scale.factor"],
                   bias_window=window_from_values(v, "bias", p), bias=oscillation_from_values(v, "bias"),
                   drift_window=window_from_values(v, "drift", p), drift_rate=v["drift.rate"],
                   noise_window=window_from_values(v, "noise", p), noise_std=v["noise.std"], noise_seed=v["noise.seed"],
                   freeze_window=window_from_values(v, "freeze", p))

    def windows(self) -> dict[str, Window]:
        """Fault name -> window, in the order the faults are applied."""
        return {"scale": self.scale_window, "bias": self.bias_window, "drift": self.drift_window,
                "noise": self.noise_window, "freeze": self.freeze_window}

    @property
    def any_enabled(self) -> bool:
        return any(w.enabled for w in self.windows().values())


def _splitmix64(x: int) -> int:
    """One step of SplitMix64 (Steele, Lea and Flood, OOPSLA 2014): a 64-bit integer hash."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def standard_normal(seed: int, stream: int, k: int) -> float:
    """The k-th draw of a standard normal sequence keyed by (seed, stream): Box-Muller on two uniforms hashed
    from the key.  A pure function of integers (counter-based), so the draw of sample k needs no generator
    state: any engine, importer or restored FMU state that takes the same samples gets the same numbers."""
    key = _splitmix64(_splitmix64(_splitmix64(seed) ^ stream) ^ k)
    u1 = ((key >> 11) + 1) * 2.0 ** -53           # (0, 1]: log(u1) is finite
    u2 = (_splitmix64(key) >> 11) * 2.0 ** -53    # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class SensorState(NamedTuple):
    """Memory of the sensor block between samples: how many samples it took, and each signal's frozen value
    (None while not frozen)."""

    samples: int = 0
    frozen: tuple = (None,) * len(SENSOR_SIGNALS)


def measured_value(x: float, t: float, f: SignalFaults, stream: int, k: int,
                   frozen: float | None) -> tuple[float, float | None]:
    """(measured value, frozen value for the next sample) of the true value x at sample k, time t."""
    m = x
    if f.scale_window.active(t):
        m = f.scale_factor * m
    if f.bias_window.active(t):
        o = f.bias
        m += o.offset + o.amplitude * math.sin(o.omega * t + o.phase)
    if f.drift_window.active(t):
        m += f.drift_rate * (t - f.drift_window.onset)
    if f.noise_window.active(t):
        m += f.noise_std * standard_normal(f.noise_seed, stream, k)
    if not f.freeze_window.active(t):
        return m, None
    if frozen is None:
        frozen = m
    return frozen, frozen


def sensor_output(x: tuple, t: float, faults: tuple, state: SensorState) -> tuple[tuple, SensorState]:
    """(measured values, new state) of the true values x = (z, theta, w, q) sampled at t."""
    measured, frozen = [], []
    for i, (xi, fi, held) in enumerate(zip(x, faults, state.frozen)):
        m, h = measured_value(xi, t, fi, i, state.samples, held) if fi.any_enabled else (xi, None)
        measured.append(m)
        frozen.append(h)
    return tuple(measured), SensorState(state.samples + 1, tuple(frozen))
