"""The constrained FTC (beyond the paper): the adaptive FTC (31)-(32) made aware of the actuators' magnitude and
rate limits by command-filtered backstepping (Farrell, Polycarpou, Sharma, Dong, "Command Filtered Backstepping",
IEEE TAC 54(6), 2009): the command (31) passes through a magnitude- and rate-limited filter, and the tracking
errors are compensated for what the filter removes (docs/MODEL.md, "Constrained FTC").  The functions are pure;
the filter memory is passed in and returned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from ..actuators import saturation, servo_step
from ..nominal import NominalModel
from ..parameters import ADAPTATION_SPECS
from ..reference import RefSample
from ..vehicle import matvec2
from .adaptation import AdaptationBounds, advance_adaptation
from .backstepping import backstepping_command
from .ftc import AdaptiveFTC
from .law import ActuatorLimits, ControlGains, ControlSample, disturbance_estimate, measured_state


@dataclass(frozen=True)
class ConstrainedConfig:
    """ftc_constrained's own configuration: the robust modifications of its adaptation (32)."""

    adaptation: AdaptationBounds = field(default_factory=AdaptationBounds)


class FilterMemory(NamedTuple):
    """What the constrained law remembers between samples: the command it issued last and when (None before
    the first sample), and the compensation states chi1, chi2."""

    command: tuple[float, float] = (0.0, 0.0)
    t_prev: float | None = None
    chi1: tuple[float, float] = (0.0, 0.0)
    chi2: tuple[float, float] = (0.0, 0.0)
    #: the servo model at t_prev, ((position, speed) of the fin, of the cavitator); None with ideal servos
    servo: tuple | None = None


def servo_model(memory: FilterMemory, t: float, limits: ActuatorLimits, first: tuple[float, float]) -> tuple:
    """The servos the law believes in (``limits``) at t: each moved from the model's state at ``memory.t_prev``
    on the command issued then, by the actuator block's own :func:`~..actuators.servo_step` (so that, with the
    servo as believed, the model is where the servo is, to the bit); at the first sample at ``first`` (the
    actuator block's servo starts at its first command), at rest."""
    if memory.t_prev is None or memory.servo is None:
        return (first[0], 0.0), (first[1], 0.0)
    dt = t - memory.t_prev
    return tuple(servo_step(p, v, u, dt, limits.servo(i), limits.rate[i], limits.u_max[i])
                 for i, ((p, v), u) in enumerate(zip(memory.servo, memory.command)))


def _scale_into(v: tuple[float, float], bounds: tuple[float, float]) -> tuple[float, float]:
    """v scaled by the largest factor s <= 1 with |s v_i| <= bounds_i: the direction of v is kept (and the
    product clipped, so that the rounding of v_i * (b_i / |v_i|) cannot put it one ulp beyond b_i)."""
    s = 1.0
    for vi, b in zip(v, bounds):
        if abs(vi) > b:
            s = min(s, b / abs(vi))
    if s == 1.0:
        return v
    return saturation(v[0] * s, bounds[0]), saturation(v[1] * s, bounds[1])


def command_filter(u_law: tuple[float, float], previous: tuple[float, float], dt: float, limits: ActuatorLimits,
                   bandwidth: float) -> tuple[float, float]:
    """The command issued at a sample, dt after the previous one (docs/MODEL.md, "Constrained FTC"):

    u_c = u_prev + D_R(a (D_M(u_law) - u_prev)),  a = 1 - exp(-omega_f dt),

    where D_M scales a vector into the box |u_i| <= u_max_i and D_R into |du_i| <= rate_i dt, each keeping its
    direction (a common factor for fin and cavitator: clipping each actuator alone would change the ratio of
    force to moment the law asks for, which loses the vehicle).  It is the exact sampled form of the first-order
    filter u_c' = omega_f (D_M(u_law) - u_c) with its rate limited.  u_c lies on the segment from u_prev to
    D_M(u_law), so |u_c| <= u_max and |u_c - u_prev| <= rate dt by construction (up to one rounding);
    omega_f = inf leaves only the two limits, and with no limits u_c = u_law.
    """
    a = 1.0 if bandwidth == math.inf else -math.expm1(-bandwidth * dt)
    target = _scale_into(u_law, limits.u_max)
    max_move = tuple(r * dt if r < math.inf else math.inf for r in limits.rate)
    wanted = (a * (target[0] - previous[0]), a * (target[1] - previous[1]))
    move = _scale_into(wanted, max_move)
    if a == 1.0 and move is wanted:
        return target  # the whole way: the target itself, not u_prev + (target - u_prev) rounded
    # the final clip only removes a rounding of the sum
    return limits.clip((previous[0] + move[0], previous[1] + move[1]))


def constrained_ftc_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
                            rho_hat: tuple[float, float], memory: FilterMemory, limits: ActuatorLimits,
                            t: float, disturbance: tuple[float, float] = (0.0, 0.0)) -> ControlSample:
    """Constrained adaptive FTC: the law (31) in the compensated errors v1 = e1 - chi1, v2 = e2 - chi2,

    u_law = -C_bar^-1 (v1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi' + Xi(v2) rho_hat),

    issued through :func:`command_filter` (``u``; ``u_law`` is kept in the sample for the compensator)."""
    s = backstepping_command(x, ref, model, gains, rho_hat, memory.chi1, memory.chi2, disturbance)
    if memory.t_prev is None:
        # the first sample sets the actuators' position within the magnitude limits (the filter starts at its
        # input, as in Farrell et al.; the actuator block's first sample does the same, model/actuators.py)
        u = _scale_into(s.u_law, limits.u_max)
    else:
        u = command_filter(s.u_law, memory.command, t - memory.t_prev, limits, gains.filter_bandwidth)
    if limits.ideal_servos:
        return s._replace(u=u)
    # a servo with dynamics: the compensator is told where the servo is, not the command (docs/MODEL.md, "Servo")
    return s._replace(u=u, servo=servo_model(memory, t, limits, u))


def compensator_rate(chi1: tuple[float, float], chi2: tuple[float, float], du: tuple[float, float],
                     model: NominalModel, gains: ControlGains) -> tuple[tuple[float, float], tuple[float, float]]:
    """chi1' = -kappa1 chi1 + chi2,  chi2' = -kappa2 chi2 + C_bar (u_c - u_law), with du = u_c - u_law.

    With these, along the nominal model (16) the compensated errors obey v1' = -kappa1 v1 + v2 and
    v2' = -v1 - kappa2 v2 - Xi(v2) rho_hat (+ the uncertainty): the error dynamics of the paper's proof,
    whatever the filter removed (as in Farrell et al. 2009; the derivation is in docs/MODEL.md)."""
    k1, k2 = gains.kappa1, gains.kappa2
    cdu = matvec2(model.C_bar, du[0], du[1])
    return ((-k1[0] * chi1[0] + chi2[0], -k1[1] * chi1[1] + chi2[1]),
            (-k2[0] * chi2[0] + cdu[0], -k2[1] * chi2[1] + cdu[1]))


def advance_filter_memory(sample: ControlSample, t: float, h: float, model: NominalModel,
                          gains: ControlGains) -> FilterMemory:
    """The constrained law's memory at t + h: the command of ``sample`` (taken at t) and chi integrated over
    [t, t + h] with u_c - u_law held (one classical RK4 step of the linear compensator); with a servo model, u_c
    is where the model has the servo at t (the command reaches the vehicle through it)."""
    achieved = sample.u if sample.servo is None else (sample.servo[0][0], sample.servo[1][0])
    du = (achieved[0] - sample.u_law[0], achieved[1] - sample.u_law[1])

    def f(c1, c2):
        return compensator_rate(c1, c2, du, model, gains)

    def add(c, k, a):
        return (c[0] + a * k[0], c[1] + a * k[1])

    c1, c2 = sample.chi1, sample.chi2
    k1 = f(c1, c2)
    k2 = f(add(c1, k1[0], 0.5 * h), add(c2, k1[1], 0.5 * h))
    k3 = f(add(c1, k2[0], 0.5 * h), add(c2, k2[1], 0.5 * h))
    k4 = f(add(c1, k3[0], h), add(c2, k3[1], h))
    s = h / 6.0
    chi1, chi2 = (tuple(c[i] + s * (k1[j][i] + 2.0 * (k2[j][i] + k3[j][i]) + k4[j][i]) for i in range(2))
                  for j, c in enumerate((c1, c2)))
    return FilterMemory(sample.u, t, chi1, chi2, sample.servo)


class ConstrainedFTC(AdaptiveFTC):
    """ftc_constrained: (31) in the compensated errors, issued through :func:`command_filter` within the limits the
    law believes in (``limits.*``); (32) driven by v2 = e2 - chi2, with the robust modifications ``adaptation.*``
    (:class:`~.adaptation.AdaptationBounds`).  Its memory: rho_hat and the filter's."""

    name = "ftc_constrained"
    PARAMETERS = ADAPTATION_SPECS

    @classmethod
    def own_config(cls, values: Mapping[str, Any]) -> ConstrainedConfig:
        return ConstrainedConfig(AdaptationBounds.from_values(values))

    def reset(self) -> None:
        super().reset()
        self.filter = FilterMemory()

    def sample(self, measured, ref: RefSample, t: float) -> ControlSample:
        cfg = self.config
        return constrained_ftc_control(measured_state(measured), ref, cfg.model, cfg.gains, self.rho_hat,
                                       self.filter, cfg.limits, t, disturbance_estimate(measured))

    def advance(self, sample: ControlSample, measured, ref: RefSample, t: float, h: float) -> None:
        cfg = self.config
        self.rho_hat = advance_adaptation(self.rho_hat, sample.v2, t, h, cfg.gains, self.start_time,
                                          cfg.own.adaptation)
        self.filter = advance_filter_memory(sample, t, h, cfg.model, cfg.gains)

    def servo_positions(self, sample: ControlSample) -> tuple[float, float] | None:
        return None if sample.servo is None else (sample.servo[0][0], sample.servo[1][0])

    def state(self) -> dict:
        f = self.filter
        servo = None if f.servo is None else [list(s) for s in f.servo]
        return {**super().state(), "filter": {"command": list(f.command), "t_prev": f.t_prev, "chi1": list(f.chi1),
                                              "chi2": list(f.chi2), "servo": servo}}

    def restore(self, state: Mapping[str, Any]) -> None:
        super().restore(state)
        f = state["filter"]

        def pair(key: str) -> tuple[float, float]:
            return float(f[key][0]), float(f[key][1])

        servo = f.get("servo")
        if servo is not None:
            servo = tuple((float(p), float(v)) for p, v in servo)
            if len(servo) != 2:
                raise ValueError(f"expected 2 servo model states, got {len(servo)}")
        self.filter = FilterMemory(pair("command"), optional_float(f["t_prev"]), pair("chi1"), pair("chi2"), servo)


def optional_float(v: Any) -> float | None:
    """A number of a restored state that may be null."""
    return None if v is None else float(v)
