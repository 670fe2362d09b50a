"""The actuator block: saturation and faults between the controller's command and the vehicle (18).

Per actuator (fin, cavitator), in this order (MODEL-NOTES):

1. saturation, sat(u) = u + u_bar with |sat(u)| <= u_max  (18);
2. rate limit: the actuator position moves towards sat(u) by at most rate * dt per sample;
3. stuck actuator: frozen at its position at onset, or at a given angle;
4. multiplicative fault Gamma_g: g(t) = offset + amplitude cos(omega t + phase)  ((41): 0.8, 0.1, 0.2 pi);
5. additive fault Gamma_d: d(t) = offset + amplitude sin(omega t + phase)  ((42): 0.01 deg, 0.01 deg, 0.5 pi),
so tau = g(t) position + d(t).  Each fault has its own window onset <= t < end (end = inf: permanent);
t is the absolute simulation time, as printed in (41)-(42).

The block is sampled: at a communication point t it reads the command, computes tau and holds it over
the step.  Its state (the last position, the time of the last sample and the stuck value) makes the rate
limit and the "stuck at onset" fault possible.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .parameters import ParameterError, ParameterSpec, SignalSpec, checked_values, prefixed, spec_table, unprefixed

ACTUATORS = ("fin", "cavitator")

#: A fault whose onset lies within this many seconds after t is treated as active at t, so that a host
#: whose time accumulates round-off (t = 4.999999999999 for 5) still switches at the intended point.
TIME_TOLERANCE = 1e-9


def _window_specs(what: str) -> list[ParameterSpec]:
    return [
        ParameterSpec("enabled", bool, False, f"Enable the {what}"),
        ParameterSpec("onset", float, 0.0, f"Onset time of the {what}", "s"),
        ParameterSpec("end", float, math.inf, f"End time of the {what} (inf = permanent)", "s", allow_inf=True),
    ]


def _oscillation_specs(what: str, unit: str, offset: float) -> list[ParameterSpec]:
    return [
        ParameterSpec("offset", float, offset, f"Constant part of the {what}", unit),
        ParameterSpec("amplitude", float, 0.0, f"Amplitude of the periodic part of the {what}", unit),
        ParameterSpec("omega", float, 0.0, f"Angular frequency of the periodic part of the {what}", "rad/s", min=0.0),
        ParameterSpec("phase", float, 0.0, f"Phase of the periodic part of the {what}", "rad"),
    ]


ACTUATOR_SPECS: list[ParameterSpec] = (
    [ParameterSpec("u_max", float, math.inf, "Saturation limit |delta| <= u_max (Eq 18; inf = none)", "rad",
                   min=0.0, min_exclusive=True, allow_inf=True)]
    + prefixed("rate_limit", [
        ParameterSpec("rate", float, math.inf, "Maximum deflection rate (inf = none)", "rad/s",
                      min=0.0, min_exclusive=True, allow_inf=True),
        ParameterSpec("onset", float, 0.0, "Onset time of the rate limit", "s"),
        ParameterSpec("end", float, math.inf, "End time of the rate limit (inf = permanent)", "s", allow_inf=True),
    ])
    + prefixed("effectiveness", _window_specs("multiplicative fault g(t) = offset + amplitude cos(omega t + phase) "
                                              "(Eqs 18, 41)")
               + _oscillation_specs("effectiveness g", "1", 1.0))
    + prefixed("bias", _window_specs("additive fault d(t) = offset + amplitude sin(omega t + phase) (Eqs 18, 42)")
               + _oscillation_specs("additive fault d", "rad", 0.0))
    + prefixed("stuck", _window_specs("stuck-actuator fault") + [
        ParameterSpec("hold", bool, True, "Stuck at the position at onset (true) or at stuck.angle (false)"),
        ParameterSpec("angle", float, 0.0, "Angle the actuator is stuck at when hold is false", "rad"),
    ])
)
FAULT_SPECS: list[ParameterSpec] = (prefixed("fin", ACTUATOR_SPECS, what="Fin: ")
                                    + prefixed("cavitator", ACTUATOR_SPECS, what="Cavitator: "))
FAULT_TABLE = spec_table(FAULT_SPECS)


@dataclass(frozen=True)
class Window:
    """onset <= t < end, when enabled."""

    enabled: bool = False
    onset: float = 0.0
    end: float = math.inf

    def active(self, t: float) -> bool:
        return self.enabled and self.onset - TIME_TOLERANCE <= t < self.end - TIME_TOLERANCE


@dataclass(frozen=True)
class Oscillation:
    """offset + amplitude f(omega t + phase)."""

    offset: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0


@dataclass(frozen=True)
class ActuatorFaults:
    """Saturation and faults of one actuator (see the module docstring)."""

    u_max: float = math.inf
    rate: float = math.inf
    rate_window: Window = Window(True, 0.0, math.inf)
    effectiveness_window: Window = Window()
    effectiveness: Oscillation = Oscillation(offset=1.0)
    bias_window: Window = Window()
    bias: Oscillation = Oscillation()
    stuck_window: Window = Window()
    stuck_hold: bool = True
    stuck_angle: float = 0.0

    @classmethod
    def from_values(cls, prefix: str, v: Mapping[str, Any]) -> "ActuatorFaults":
        """From checked flat values of one actuator (names without the actuator prefix)."""
        def window(name: str, enabled: bool | None = None) -> Window:
            w = Window(v[f"{name}.enabled"] if enabled is None else enabled, v[f"{name}.onset"], v[f"{name}.end"])
            if w.end <= w.onset:
                raise ParameterError(f"{prefix}.{name}.end", w.end, f"must be > {name}.onset = {w.onset:g}")
            return w

        def osc(name: str) -> Oscillation:
            return Oscillation(v[f"{name}.offset"], v[f"{name}.amplitude"], v[f"{name}.omega"], v[f"{name}.phase"])

        return cls(u_max=v["u_max"], rate=v["rate_limit.rate"], rate_window=window("rate_limit", True),
                   effectiveness_window=window("effectiveness"), effectiveness=osc("effectiveness"),
                   bias_window=window("bias"), bias=osc("bias"),
                   stuck_window=window("stuck"), stuck_hold=v["stuck.hold"], stuck_angle=v["stuck.angle"])


class ActuatorSample(NamedTuple):
    """The actuator block's output for one actuator at one sample."""

    tau: float     # deflection reaching the vehicle, rad
    g: float       # effectiveness Gamma_g entry
    d: float       # additive fault Gamma_d entry, rad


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
    if prev is not None and f.rate < math.inf and f.rate_window.active(t):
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
    return ActuatorSample(g * pos + d, g, d), ActuatorState(pos, t, stuck_value)


@dataclass(frozen=True)
class FaultConfig:
    """The actuator block: the faults of the fin and of the cavitator."""

    fin: ActuatorFaults = field(default_factory=ActuatorFaults)
    cavitator: ActuatorFaults = field(default_factory=ActuatorFaults)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "FaultConfig":
        """From flat parameter values (FMU names, see :data:`FAULT_SPECS`)."""
        v = checked_values(FAULT_TABLE, values)
        return cls(*(ActuatorFaults.from_values(a, unprefixed(a, v)) for a in ACTUATORS))

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled fault: the master puts a communication point on each."""
        times = []
        for f in (self.fin, self.cavitator):
            windows = [f.effectiveness_window, f.bias_window, f.stuck_window]
            if f.rate < math.inf:
                windows.append(f.rate_window)
            for w in windows:
                if w.enabled:
                    times += [w.onset] + ([w.end] if w.end < math.inf else [])
        return sorted(set(times))

    def output(self, u: tuple[float, float], t: float, states: tuple[ActuatorState, ActuatorState]):
        """((fin sample, cavitator sample), new states) for u = (delta_f_cmd, delta_c_cmd) sampled at t."""
        fin, sf = actuator_output(u[0], t, self.fin, states[0])
        cav, sc = actuator_output(u[1], t, self.cavitator, states[1])
        return (fin, cav), (sf, sc)


FAULT_INPUTS: list[SignalSpec] = [
    SignalSpec("delta_f_cmd", "Commanded fin deflection", "rad"),
    SignalSpec("delta_c_cmd", "Commanded cavitator deflection", "rad"),
]
FAULT_OUTPUTS: list[SignalSpec] = [
    SignalSpec("delta_f", "Fin deflection tau_1 reaching the vehicle (Eq 18), held over the step", "rad"),
    SignalSpec("delta_c", "Cavitator deflection tau_2 reaching the vehicle (Eq 18), held over the step", "rad"),
    SignalSpec("g_f", "Fin effectiveness Gamma_g,1 at the sample (Eqs 18, 41)", "1", start=1.0),
    SignalSpec("g_c", "Cavitator effectiveness Gamma_g,2 at the sample (Eqs 18, 41)", "1", start=1.0),
    SignalSpec("d_f", "Fin additive fault Gamma_d,1 at the sample (Eqs 18, 42)", "rad"),
    SignalSpec("d_c", "Cavitator additive fault Gamma_d,2 at the sample (Eqs 18, 42)", "rad"),
]


def fault_output_values(fin: ActuatorSample, cavitator: ActuatorSample) -> tuple:
    """The actuator block's outputs in the order of :data:`FAULT_OUTPUTS`."""
    return (fin.tau, cavitator.tau, fin.g, cavitator.g, fin.d, cavitator.d)
