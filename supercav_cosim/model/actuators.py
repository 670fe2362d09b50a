"""The actuators: saturation and faults between the controller's command and the vehicle (18).

Per actuator (fin, cavitator), in this order (docs/MODEL.md, "Actuator and faults"):

1. saturation, sat(u) = u + u_bar with |sat(u)| <= u_max  (18);
2. the servo: ideal by default (``servo.natural_frequency`` = inf), the position moves towards sat(u) by at most
   rate * dt per sample (the rate limit); with a finite natural frequency, the second-order position loop of
   :func:`servo_step` driven by the command held since the previous sample, its speed within the rate limit;
3. stuck actuator: frozen at its position at onset, or at a given angle;
4. multiplicative fault Gamma_g: g(t) = offset + amplitude cos(omega t + phase)  ((41): 0.8, 0.1, 0.2 pi);
5. additive fault Gamma_d: d(t) = offset + amplitude sin(omega t + phase)  ((42): 0.01 deg, 0.01 deg, 0.5 pi),
so tau = g(t) position + d(t).  Each fault has its own window (:mod:`.windows`).  The servo reports its position
through a position sensor (:func:`reported_position`: noise, resolution, deadband; ideal by default).

The actuator block (:class:`~.blocks.actuator_block.ActuatorBlock`) is sampled: at a communication point t it
reads the command, computes tau and holds it over the step.  Its state (the last position, the time of the last
sample and the stuck value) makes the rate limit and the "stuck at onset" fault possible.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .parameters import ACTUATOR_SPECS, default_field
from .sensors import quantized, standard_normal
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
    servo: "Servo" = field(default_factory=lambda: Servo())
    sensor: "PositionSensor" = field(default_factory=lambda: PositionSensor())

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
                   stuck_angle=v["stuck.angle"],
                   servo=Servo(v["servo.natural_frequency"], v["servo.damping"]),
                   sensor=PositionSensor(v["servo.sensor.noise_std"], v["servo.sensor.seed"],
                                         v["servo.sensor.quantization"], v["servo.sensor.deadband"]))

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


@dataclass(frozen=True)
class Servo:
    """The servo's position loop (:func:`servo_step`); ``natural_frequency`` = inf is the ideal servo."""

    natural_frequency: float = default_field(ACTUATOR_SPECS, "servo.natural_frequency")
    damping: float = default_field(ACTUATOR_SPECS, "servo.damping")

    @property
    def ideal(self) -> bool:
        return self.natural_frequency == math.inf


@dataclass(frozen=True)
class PositionSensor:
    """The servo's position sensor (:func:`reported_position`); the defaults report the position exactly."""

    noise_std: float = default_field(ACTUATOR_SPECS, "servo.sensor.noise_std")
    seed: int = default_field(ACTUATOR_SPECS, "servo.sensor.seed")
    quantization: float = default_field(ACTUATOR_SPECS, "servo.sensor.quantization")
    deadband: float = default_field(ACTUATOR_SPECS, "servo.sensor.deadband")

    @property
    def exact(self) -> bool:
        return self.noise_std == 0.0 and self.quantization == 0.0 and self.deadband == 0.0


#: the servo's sub-step: omega_n h_s <= this (semi-implicit Euler is stable for omega_n h_s < 2; undamped, its
#: frequency error is about (omega_n h_s)^2 / 24, 0.04 % here)
SERVO_SUBSTEP = 0.1
#: omega_n dt beyond which the servo has settled within the step and moves as the ideal one (no thousand sub-steps)
SERVO_SETTLED = 100.0
#: noise streams of the servos' position sensors (fin, cavitator): apart from the sensor block's 0-3, so that the
#: same seed there and here gives other draws
POSITION_STREAMS = (16, 17)


def servo_step(position: float, speed: float, command: float, dt: float, servo: Servo, rate: float,
               u_max: float) -> tuple[float, float]:
    """(position, speed) of the servo dt after (``position``, ``speed``), the command held:

    p'' = omega_n^2 (sat(u) - p) - 2 zeta omega_n p',  |p'| <= rate,  |p| <= u_max  (docs/MODEL.md, "Servo"),

    integrated by semi-implicit Euler (the speed first, clipped to the rate, then the position with it, stopped at
    the magnitude limit) in n = ceil(omega_n dt / :data:`SERVO_SUBSTEP`) equal sub-steps (beyond omega_n dt =
    :data:`SERVO_SETTLED`, the ideal servo's move within the rate).  This discrete servo is the
    model: the actuator block flies it and the laws' servo model (model/laws/ftc_constrained.py) is the same call."""
    wn, zeta = servo.natural_frequency, servo.damping
    target = saturation(command, u_max)
    if wn * dt > SERVO_SETTLED:
        # settled within the step (its time constant under 1 % of it): the ideal servo's rate-limited move
        move = max(-rate * dt, min(rate * dt, target - position))
        return position + move, (move / dt if dt > 0.0 else 0.0)
    n = max(1, math.ceil(wn * dt / SERVO_SUBSTEP))
    hs = dt / n
    k_p, k_v = wn * wn, 2.0 * zeta * wn
    p, v = position, speed
    for _ in range(n):
        v += hs * (k_p * (target - p) - k_v * v)
        if v > rate:
            v = rate
        elif v < -rate:
            v = -rate
        p += hs * v
        if p > u_max:
            p, v = u_max, min(v, 0.0)
        elif p < -u_max:
            p, v = -u_max, max(v, 0.0)
    return p, v


def reported_position(position: float, sensor: PositionSensor, stream: int, k: int,
                      last: float | None) -> float:
    """The position the servo reports at its k-th sample: position + std n_k (n_k standard normal, from the seed
    and ``stream``: :func:`~.sensors.standard_normal`), rounded to the resolution, then the deadband: the report
    ``last`` holds while the new reading lies within ``deadband`` of it."""
    m = position
    if sensor.noise_std > 0.0:
        m += sensor.noise_std * standard_normal(sensor.seed, stream, k)
    m = quantized(m, sensor.quantization)
    if last is not None and abs(m - last) <= sensor.deadband:
        return last
    return m


class ActuatorSample(NamedTuple):
    """The actuator block's output for one actuator at one sample."""

    tau: float     # deflection reaching the vehicle, rad
    g: float       # effectiveness Gamma_g entry
    d: float       # additive fault Gamma_d entry, rad
    position: float = 0.0  # the servo's position as reported (after saturation, servo and lock, through its
    #                        position sensor; before g and d), rad


class ActuatorState(NamedTuple):
    """Memory of one actuator between samples (None before the first sample / while not stuck)."""

    position: float | None = None
    t_prev: float | None = None
    stuck_value: float | None = None
    speed: float = 0.0               # the servo's speed (a finite natural frequency)
    command: float = 0.0             # the command held since the last sample (a finite natural frequency)
    samples: int = 0                 # samples taken: the position sensor's noise draw index
    reported: float | None = None    # the position last reported (the sensor's deadband)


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


def actuator_output(u: float, t: float, f: ActuatorFaults, state: ActuatorState,
                    stream: int = POSITION_STREAMS[0]) -> tuple[ActuatorSample, ActuatorState]:
    """tau = g(t) position + d(t) for the command u sampled at t (Eq 18), and the new actuator state; ``stream``
    is the position sensor's noise stream (:data:`POSITION_STREAMS`)."""
    pos = target = saturation(u, f.u_max)
    prev, t_prev, stuck_value = state.position, state.t_prev, state.stuck_value
    speed = 0.0
    limited = f.rate < math.inf and f.rate_window.active(t)  # active() includes enabled
    if f.servo.ideal:
        if prev is not None and limited:
            max_move = f.rate * (t - t_prev)
            pos = prev + max(-max_move, min(max_move, pos - prev))
    elif prev is not None:
        # the position loop from the last sample to this one on the command held since; the new command is held
        # from here (so a servo with dynamics answers a command one sample later: it has no feedthrough)
        pos, speed = servo_step(prev, state.speed, state.command, t - t_prev, f.servo,
                                f.rate if limited else math.inf, f.u_max)
    if f.stuck_window.active(t):
        if stuck_value is None:
            if f.stuck_hold:
                stuck_value = (prev if prev is not None else pos) if f.servo.ideal else pos
            else:
                stuck_value = f.stuck_angle
        pos, speed = stuck_value, 0.0
    else:
        stuck_value = None
    g = effectiveness_factor(f, t)
    d = additive_fault(f, t)
    if f.sensor.exact and f.servo.ideal:
        return ActuatorSample(g * pos + d, g, d, pos), ActuatorState(pos, t, stuck_value)
    reported = pos if f.sensor.exact else reported_position(pos, f.sensor, stream, state.samples, state.reported)
    return (ActuatorSample(g * pos + d, g, d, reported),
            ActuatorState(pos, t, stuck_value, speed, target, state.samples + 1, reported))
