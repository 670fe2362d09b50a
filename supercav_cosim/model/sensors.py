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

Around the faults, each signal's sensor (:class:`SignalSampling`) takes its samples as they come: a new sample
at the first communication point t >= start + j period (j = 0, 1, ...; every point with period 0), of the true
value x at t - delay (:func:`delayed_value`), through the faults above, then rounded to a multiple of
``quantization`` (:func:`quantized`), and held until the next sample.  A signal not ``measured`` reads 0.0.

With every fault off and every sensor at its defaults, m = x exactly.  The block is sampled: at a communication
point it reads the true values, computes the measured ones and holds them over the step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple, Sequence

from .parameters import SENSOR_FAULT_SPECS, SENSOR_SIGNALS, default_field
from .windows import TIME_TOLERANCE, Oscillation, Window, oscillation_from_values, window_from_values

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


@dataclass(frozen=True)
class SignalSampling:
    """How one signal is measured (the module docstring; docs/MODEL.md, "Sensor faults"): at all, every how long,
    how late, how finely."""

    measured: bool = default_field(SENSOR_FAULT_SPECS, "measured")
    period: float = default_field(SENSOR_FAULT_SPECS, "period")
    delay: float = default_field(SENSOR_FAULT_SPECS, "delay")
    quantization: float = default_field(SENSOR_FAULT_SPECS, "quantization")

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "SignalSampling":
        """From checked flat values of one signal (names as in :data:`~.parameters.SENSOR_FAULT_SPECS`)."""
        return cls(v["measured"], v["period"], v["delay"], v["quantization"])

    @property
    def any_configured(self) -> bool:
        """Anything but the ideal sensor: measured, at every communication point, without delay or quantization."""
        return not self.measured or self.period != 0.0 or self.delay != 0.0 or self.quantization != 0.0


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
    """Memory of the sensor block between samples, each tuple one entry per signal: how many communication steps
    it took (the noise's draw index), the frozen values (None while not frozen), the measured values held since
    the last sample (None before the first) and the index j of the next sample, due at start + j period."""

    samples: int = 0
    frozen: tuple = (None,) * len(SENSOR_SIGNALS)
    held: tuple = (None,) * len(SENSOR_SIGNALS)
    next_sample: tuple = (0,) * len(SENSOR_SIGNALS)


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


def quantized(m: float, step: float) -> float:
    """m rounded to the nearest multiple of ``step``, halves up: step floor(m / step + 0.5); m itself for step 0
    (no quantization), and where the multiple is beyond the floats (m / step or the result not finite)."""
    if step == 0.0:
        return m
    n = m / step
    if not math.isfinite(n):
        return m
    q = step * math.floor(n + 0.5)
    return q if math.isfinite(q) else m


def sample_due(t: float, start: float, period: float, index: int) -> bool:
    """Whether a communication point t takes the sample ``index``, due at start + index period (every point with
    period 0); TIME_TOLERANCE forgives a host's accumulated round-off in t."""
    return period == 0.0 or t >= start + index * period - TIME_TOLERANCE


def next_sample_index(t: float, start: float, period: float, index: int) -> int:
    """The index of the next sample after the one taken at t (``index`` was due): the least j > index not yet due
    at t, anchored on start + j period (no drift); 0 with period 0.  When t is so far from start that j period
    cannot be resolved, index + 1 (then the next point takes a sample: the period is below t's resolution)."""
    if period == 0.0:
        return 0
    estimate = (t - start + TIME_TOLERANCE) / period
    if not estimate < 2.0 ** 52:   # (or inf) beyond the indices floats tell apart: no estimate to trust
        return index + 1
    j = max(index + 1, math.floor(estimate) + 1)
    for _ in range(4):   # the estimate's round-off, either way; bounded where start + j period cannot move
        if sample_due(t, start, period, j):
            j += 1
        elif j - 1 > index and not sample_due(t, start, period, j - 1):
            j -= 1
        else:
            break
    return j


def delayed_value(history: Sequence[tuple[float, float]], t: float, x: float, delay: float) -> float:
    """The true value a sample at t with ``delay`` measures: of the inputs (t_i, x_i) received before t
    (``history``, in time order) and x received at t, the latest with t_i <= t - delay + TIME_TOLERANCE; before
    the history reaches back that far, its first."""
    target = t - delay + TIME_TOLERANCE
    if t <= target:
        return x
    value = history[0][1] if history else x
    for ti, xi in history:   # from the front: a pruned history (history_start) has few entries before target
        if ti > target:
            break
        value = xi
    return value


def history_start(history: Sequence[tuple[float, float]], t: float, delay: float) -> int:
    """How many of the history's first entries no sample at t or later can need (:func:`delayed_value`): those
    before the latest with t_i <= t - delay + TIME_TOLERANCE (none while none is: the first input is needed)."""
    target = t - delay + TIME_TOLERANCE
    start = 0
    for i, (ti, _) in enumerate(history):
        if ti > target:
            break
        start = i
    return start


#: every signal's sensor at its defaults, and no inputs received yet (the defaults of :func:`sensor_output`)
_IDEAL = (SignalSampling(),) * len(SENSOR_SIGNALS)
_NO_HISTORY = ((),) * len(SENSOR_SIGNALS)


def sensor_output(x: tuple, t: float, faults: tuple, state: SensorState, sampling: tuple = _IDEAL,
                  histories: tuple = _NO_HISTORY, start: float = 0.0) -> tuple[tuple, SensorState]:
    """(measured values, new state) of the true values x = (z, theta, w, q) at the communication point t: per
    signal, at a sample, the delayed value (from its ``histories``: the (t_i, x_i) received before t) through
    the faults and the quantization; between samples the held value (docs/MODEL.md, "Sensor faults").  ``start``
    is the block's start time."""
    k = state.samples
    measured, frozen, held, next_sample = [], [], [], []
    for i, (xi, f, s, history, fz, h, j) in enumerate(zip(x, faults, sampling, histories, state.frozen, state.held,
                                                          state.next_sample)):
        if not s.measured:   # no sensor: a constant, no memory
            m = 0.0
        elif h is not None and not sample_due(t, start, s.period, j):
            m = h
        else:
            xd = delayed_value(history, t, xi, s.delay) if s.delay != 0.0 else xi
            m, fz = measured_value(xd, t, f, i, k, fz) if f.any_enabled else (xd, None)
            m = h = quantized(m, s.quantization)
            j = next_sample_index(t, start, s.period, j)
        measured.append(m)
        frozen.append(fz)
        held.append(h)
        next_sample.append(j)
    return tuple(measured), SensorState(k + 1, tuple(frozen), tuple(held), tuple(next_sample))
