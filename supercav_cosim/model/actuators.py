"""The actuators: saturation and faults between the controller's command and the vehicle (18).

Per actuator (fin, cavitator), in this order (docs/MODEL.md, "Actuator and faults"):

1. saturation, sat(u) = u + u_bar with |sat(u)| <= u_max  (18);
2. rate limit: the actuator position moves towards sat(u) by at most rate * dt per sample;
3. stuck actuator: frozen at its position at onset, or at a given angle;
4. multiplicative fault Gamma_g: g(t) = offset + amplitude cos(omega t + phase)  ((41): 0.8, 0.1, 0.2 pi);
5. additive fault Gamma_d: d(t) = offset + amplitude sin(omega t + phase)  ((42): 0.01 deg, 0.01 deg, 0.5 pi),
so tau = g(t) position + d(t).  Each fault has its own window (:mod:`.windows`).

The actuator block (:class:`~.blocks.actuator_block.ActuatorBlock`) is sampled: at a communication point t it
reads the command, computes tau and holds it over the step.  Its state (the last position, the time of the last
sample and the stuck value) makes the rate limit and the "stuck at onset" fault possible.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .parameters import ACTUATOR_SPECS, default_field
from .windows import TIME_TOLERANCE, Oscillation, Window, oscillation_from_values, window_from_values

#: the declared defaults of one actuator, by flat name
_DEFAULTS = {s.name: s.default for s in ACTUATOR_SPECS}


@dataclass(frozen=True)
class ActuatorFaults:
    """Saturation and faults of one actuator (see the module docstring)."""

    u_max: float = default_field(ACTUATOR_SPECS, "u_max")
    rate: float = default_field(ACTUATOR_SPECS, "rate_limit.rate")
    rate_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "rate_limit"))
    effectiveness_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "effectiveness"))
    effectiveness: Oscillation = field(default_factory=lambda: oscillation_from_values(_DEFAULTS, "effectiveness"))
    bias_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "bias"))
    bias: Oscillation = field(default_factory=lambda: oscillation_from_values(_DEFAULTS, "bias"))
    stuck_window: Window = field(default_factory=lambda: window_from_values(_DEFAULTS, "stuck"))
    stuck_hold: bool = default_field(ACTUATOR_SPECS, "stuck.hold")
    stuck_angle: float = default_field(ACTUATOR_SPECS, "stuck.angle")

    @classmethod
    def from_values(cls, prefix: str, v: Mapping[str, Any]) -> "ActuatorFaults":
        """From checked flat values of one actuator (names as in :data:`~.parameters.ACTUATOR_SPECS`); errors name
        the parameter with ``prefix`` (the actuator) in front."""
        p = f"{prefix}." if prefix else ""
        return cls(u_max=v["u_max"], rate=v["rate_limit.rate"], rate_window=window_from_values(v, "rate_limit", p),
                   effectiveness_window=window_from_values(v, "effectiveness", prefix=p),
                   effectiveness=oscillation_from_values(v, "effectiveness"),
                   bias_window=window_from_values(v, "bias", prefix=p), bias=oscillation_from_values(v, "bias"),
                   stuck_window=window_from_values(v, "stuck", prefix=p), stuck_hold=v["stuck.hold"],
                   stuck_angle=v["stuck.angle"])

    def windows(self) -> list[Window]:
        """The windows whose onset and end change the block's behaviour (the rate limit only when it limits)."""
        return self.fault_windows() + ([self.rate_window] if self.rate < math.inf else [])

    def fault_windows(self) -> list[Window]:
        """The windows of the faults proper: effectiveness, bias, stuck."""
        return [self.effectiveness_window, self.bias_window, self.stuck_window]

    def fault_onsets(self, start: float) -> dict[str, float]:
        """Fault name -> onset of every enabled fault that changes what this actuator does: loss of
        effectiveness, bias, stuck, and a rate limit that begins after ``start`` (a degradation: the actuator
        slows down).  A saturation, or a rate limit present from the start, is a property of the actuator, not
        a fault."""
        onsets = {name: w.onset for name, w in zip(("effectiveness", "bias", "stuck"), self.fault_windows())
                  if w.enabled}
        rate = self.rate_window
        if self.rate < math.inf and rate.enabled and rate.onset > start + TIME_TOLERANCE:
            onsets["rate_limit"] = rate.onset
        return onsets


class ActuatorSample(NamedTuple):
    """The actuator block's output for one actuator at one sample."""

    tau: float     # deflection reaching the vehicle, rad
    g: float       # effectiveness Gamma_g entry
    d: float       # additive fault Gamma_d entry, rad
    position: float = 0.0  # the servo's position (after saturation, rate limit and lock; before g and d), rad


class ActuatorState(NamedTuple):
    """Memory of one actuator between samples (None before the first sample / while not stuck)."""

    position: float | None = None
    t_prev: float | None = None
    stuck_value: float | None = None


def saturation(u: float, u_max: float) -> float:
    """sat(u) = sgn(u) u_max for |u| >= u_max, u otherwise  (Eq 18: u + u_bar)."""
    return max(-u_max, min(u_max, u))


def effectiveness_factor(f: ActuatorFaults, t: float) -> float:
    """Gamma_g entry g(t) (Eqs 18, 41); 1 outside the fault window."""
    if not f.effectiveness_window.active(t):
        return 1.0
    o = f.effectiveness
    return o.offset + o.amplitude * math.cos(o.omega * t + o.phase)


def additive_fault(f: ActuatorFaults, t: float) -> float:
    """Gamma_d entry d(t) in rad (Eqs 18, 42); 0 outside the fault window."""
    if not f.bias_window.active(t):
        return 0.0
    o = f.bias
    return o.offset + o.amplitude * math.sin(o.omega * t + o.phase)


def actuator_output(u: float, t: float, f: ActuatorFaults,
                    state: ActuatorState) -> tuple[ActuatorSample, ActuatorState]:
    """tau = g(t) position + d(t) for the command u sampled at t (Eq 18), and the new actuator state."""
    pos = saturation(u, f.u_max)
    prev, t_prev, stuck_value = state
    if prev is not None and f.rate < math.inf and f.rate_window.active(t):  # active() includes enabled
        max_move = f.rate * (t - t_prev)
        pos = prev + max(-max_move, min(max_move, pos - prev))
    if f.stuck_window.active(t):
        if stuck_value is None:
            if f.stuck_hold:
                stuck_value = prev if prev is not None else pos
            else:
                stuck_value = f.stuck_angle
        pos = stuck_value
    else:
        stuck_value = None
    g = effectiveness_factor(f, t)
    d = additive_fault(f, t)
    return ActuatorSample(g * pos + d, g, d, pos), ActuatorState(pos, t, stuck_value)
