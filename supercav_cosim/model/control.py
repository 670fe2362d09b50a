"""The two control laws of the paper and the adaptive update law.

* virtual control (23) and its analytic time derivative (docs/MODEL.md, "Controllers"),
* conventional backstepping (23) + (25)  (the printed (40) lacks C_bar^-1; it is read as (25)),
* adaptive fault-tolerant control (23) + (31) with the update law (32),
  Xi(e2) = diag(sign(e21), sign(e22)), or sat(e2/phi) with a boundary layer phi > 0,
* beyond the paper, the same law made aware of the actuators' magnitude and rate limits by command-filtered
  backstepping (Farrell, Polycarpou, Sharma, Dong, "Command Filtered Backstepping", IEEE TAC 54(6), 2009):
  the command (31) passes through a magnitude- and rate-limited filter, and the tracking errors are
  compensated for what the filter removes (docs/MODEL.md, "Constrained FTC").

Channel 1 is the force channel (z, w), channel 2 the moment channel (theta, q).  kappa1 and kappa2
are per channel.  All functions are pure; the adaptive state rho_hat is passed in and returned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .faults import saturation
from .nominal import NominalModel
from .parameters import GAIN_SPECS, LIMIT_SPECS, default, default_field
from .reference import RefSample
from .vehicle import matvec2


def _pair(name: str) -> Any:
    return field(default=(default(GAIN_SPECS, f"{name}_1"), default(GAIN_SPECS, f"{name}_2")))


def _gain(name: str) -> Any:
    return default_field(GAIN_SPECS, name)


@dataclass(frozen=True)
class ControlGains:
    """Gains and initial adaptive values, per channel where the paper prints 2-vectors; the defaults are those
    of Section 4, declared in :data:`~.parameters.GAIN_SPECS`."""

    kappa1: tuple[float, float] = _pair("kappa1")
    kappa2: tuple[float, float] = _pair("kappa2")
    lam: float = _gain("lambda")
    gamma: float = _gain("gamma")
    epsilon0: float = _gain("epsilon0")
    rho_hat0: tuple[float, float] = _pair("rho_hat0")
    boundary_layer: float = _gain("boundary_layer")
    filter_bandwidth: float = _gain("filter_bandwidth")
    prefilter_bandwidth: float = _gain("prefilter_bandwidth")

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ControlGains":
        """From checked flat values named as in :data:`~.parameters.GAIN_SPECS`."""
        return cls(kappa1=(v["kappa1_1"], v["kappa1_2"]), kappa2=(v["kappa2_1"], v["kappa2_2"]), lam=v["lambda"],
                   gamma=v["gamma"], epsilon0=v["epsilon0"], rho_hat0=(v["rho_hat0_1"], v["rho_hat0_2"]),
                   boundary_layer=v["boundary_layer"], filter_bandwidth=v["filter_bandwidth"],
                   prefilter_bandwidth=v["prefilter_bandwidth"])


@dataclass(frozen=True)
class ActuatorLimits:
    """The actuator limits the constrained law keeps its command within: per actuator (fin, cavitator) the
    magnitude |u| <= u_max (rad) and the rate |u'| <= rate (rad/s); inf = none."""

    u_max: tuple[float, float] = field(default=(default(LIMIT_SPECS, "u_max"),) * 2)
    rate: tuple[float, float] = field(default=(default(LIMIT_SPECS, "rate"),) * 2)

    def clip(self, u: tuple[float, float]) -> tuple[float, float]:
        """u clipped to the magnitude limits (the saturation of Eq 18, per actuator)."""
        return saturation(u[0], self.u_max[0]), saturation(u[1], self.u_max[1])

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ActuatorLimits":
        """From checked flat values ``limits.<actuator>.u_max`` / ``limits.<actuator>.rate``."""
        return cls(u_max=(v["limits.fin.u_max"], v["limits.cavitator.u_max"]),
                   rate=(v["limits.fin.rate"], v["limits.cavitator.rate"]))


class ControlSample(NamedTuple):
    """What the controller computes at one sampling instant."""

    u: tuple[float, float]      # (delta_f_cmd, delta_c_cmd), rad
    e1: tuple[float, float]     # virtual tracking error e1 = x1 - x1d  (21)
    e2: tuple[float, float]     # virtual tracking error e2 = x2 - x2d - xi  (21)
    xi: tuple[float, float]     # virtual control (23)
    # the constrained law's command before its filter, and its compensation states; for the paper's laws
    # u_law = u and chi = 0
    u_law: tuple[float, float] = (0.0, 0.0)
    chi1: tuple[float, float] = (0.0, 0.0)
    chi2: tuple[float, float] = (0.0, 0.0)

    @property
    def v2(self) -> tuple[float, float]:
        """The compensated error v2 = e2 - chi2 (e2 for the paper's laws), which drives Xi and (32)."""
        return (self.e2[0] - self.chi2[0], self.e2[1] - self.chi2[1])


def virtual_control(x: tuple, ref: RefSample, kappa1: tuple[float, float], V: float) -> tuple[float, float]:
    """xi = -kappa1 e1 + x1d' - A x1 - x2d  (Eq 23), with A x1 = (-V theta, 0)."""
    z, theta = x[0], x[1]
    (zd, thd), (zd_dot, thd_dot), _, (wd, qd), _ = ref
    return (-kappa1[0] * (z - zd) + zd_dot + V * theta - wd,
            -kappa1[1] * (theta - thd) + thd_dot - qd)


def virtual_control_rate(x: tuple, ref: RefSample, kappa1: tuple[float, float], V: float) -> tuple[float, float]:
    """Analytic xi' along the nominal kinematics x1' = A x1 + x2 (docs/MODEL.md):

    xi' = -kappa1 (A x1 + x2 - x1d') + x1d'' - A (A x1 + x2) - x2d'.
    """
    z, theta, w, q = x
    _, (zd_dot, thd_dot), (zd_ddot, thd_ddot), _, (wd_dot, qd_dot) = ref
    x1_dot = (-V * theta + w, q)          # A x1 + x2
    a_x1_dot = (-V * x1_dot[1], 0.0)      # A (A x1 + x2)
    return (-kappa1[0] * (x1_dot[0] - zd_dot) + zd_ddot - a_x1_dot[0] - wd_dot,
            -kappa1[1] * (x1_dot[1] - thd_dot) + thd_ddot - a_x1_dot[1] - qd_dot)


def switching_term(e2: float, boundary_layer: float) -> float:
    """sign(e2) of Xi(e2) in (31), or sat(e2/phi) with a boundary layer phi > 0."""
    if boundary_layer > 0.0:
        return max(-1.0, min(1.0, e2 / boundary_layer))
    return 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)


_NO_CHI = (0.0, 0.0)


def _control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains, robust: tuple[float, float],
             chi1: tuple[float, float] = _NO_CHI, chi2: tuple[float, float] = _NO_CHI) -> ControlSample:
    # u = -C_bar^-1 (v1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi' + Xi(v2) robust), with the
    # compensated errors v = e - chi of the constrained law; chi = 0 (v = e) gives (25) and (31) exactly
    z, theta, w, q = x
    V = model.vehicle.V
    k1, k2 = gains.kappa1, gains.kappa2
    xi = virtual_control(x, ref, k1, V)
    xi_dot = virtual_control_rate(x, ref, k1, V)
    (zd, thd), _, _, (wd, qd), (wd_dot, qd_dot) = ref
    e1 = (z - zd, theta - thd)
    e2 = (w - wd - xi[0], q - qd - xi[1])
    bx = matvec2(model.B_bar, w, q)
    fg = model.F_g_bar
    fp = model.F_p_bar(theta, w)
    phi = gains.boundary_layer
    nu0 = ((e1[0] - chi1[0]) + k2[0] * e2[0] + bx[0] + fg[0] + fp[0] - wd_dot - xi_dot[0]
           + robust[0] * switching_term(e2[0] - chi2[0], phi))
    nu1 = ((e1[1] - chi1[1]) + k2[1] * e2[1] + bx[1] + fg[1] + fp[1] - qd_dot - xi_dot[1]
           + robust[1] * switching_term(e2[1] - chi2[1], phi))
    u = matvec2(model.C_bar_inv, -nu0, -nu1)
    return ControlSample(u, e1, e2, xi, u, chi1, chi2)


def backstepping_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains) -> ControlSample:
    """Conventional backstepping: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar
    - x2d' - xi')  (Eq 25)."""
    return _control(x, ref, model, gains, (0.0, 0.0))


def adaptive_ftc_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
                         rho_hat: tuple[float, float]) -> ControlSample:
    """Adaptive FTC: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi'
    + Xi(e2) rho_hat)  (Eq 31)."""
    return _control(x, ref, model, gains, rho_hat)


class FilterMemory(NamedTuple):
    """What the constrained law remembers between samples: the command it issued last and when (None before
    the first sample), and the compensation states chi1, chi2."""

    command: tuple[float, float] = (0.0, 0.0)
    t_prev: float | None = None
    chi1: tuple[float, float] = (0.0, 0.0)
    chi2: tuple[float, float] = (0.0, 0.0)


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
                            t: float) -> ControlSample:
    """Constrained adaptive FTC: the law (31) in the compensated errors v1 = e1 - chi1, v2 = e2 - chi2,

    u_law = -C_bar^-1 (v1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi' + Xi(v2) rho_hat),

    issued through :func:`command_filter` (``u``; ``u_law`` is kept in the sample for the compensator)."""
    s = _control(x, ref, model, gains, rho_hat, memory.chi1, memory.chi2)
    if memory.t_prev is None:
        # the first sample sets the actuators' position within the magnitude limits (the filter starts at its
        # input, as in Farrell et al.; the actuator block's first sample does the same, model/faults.py)
        return s._replace(u=_scale_into(s.u_law, limits.u_max))
    return s._replace(u=command_filter(s.u_law, memory.command, t - memory.t_prev, limits, gains.filter_bandwidth))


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
    [t, t + h] with u_c - u_law held (one classical RK4 step of the linear compensator)."""
    du = (sample.u[0] - sample.u_law[0], sample.u[1] - sample.u_law[1])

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
    return FilterMemory(sample.u, t, chi1, chi2)


def adaptive_gain(t: float, gains: ControlGains, t_start: float = 0.0) -> float:
    """epsilon(t) = epsilon(0) exp(-gamma (t - t_start)), the closed-form solution of epsilon' = -gamma epsilon (32)."""
    return gains.epsilon0 * math.exp(-gains.gamma * (t - t_start))


def adaptive_update_rate(rho_hat: tuple[float, float], e2: tuple[float, float], epsilon: float,
                         lam: float) -> tuple[float, float]:
    """rho_hat' = lambda |e2| - epsilon rho_hat  (Eq 32)."""
    return (lam * abs(e2[0]) - epsilon * rho_hat[0], lam * abs(e2[1]) - epsilon * rho_hat[1])


def advance_adaptation(rho_hat: tuple[float, float], e2: tuple[float, float], t: float, h: float,
                       gains: ControlGains, t_start: float = 0.0) -> tuple[float, float]:
    """Integrate (32) over [t, t + h] with e2 held from the sample at t (zero-order hold) and the exact
    epsilon(s); one classical RK4 step (the update is linear and slow next to 1/h)."""
    r0, r1 = rho_hat
    la = gains.lam
    eps0 = adaptive_gain(t, gains, t_start)
    eps_half = adaptive_gain(t + 0.5 * h, gains, t_start)
    eps1 = adaptive_gain(t + h, gains, t_start)
    # the stages of RK4 on (32) with the exact eps at s = t, t + h/2, t + h
    k1 = adaptive_update_rate((r0, r1), e2, eps0, la)
    k2 = adaptive_update_rate((r0 + 0.5 * h * k1[0], r1 + 0.5 * h * k1[1]), e2, eps_half, la)
    k3 = adaptive_update_rate((r0 + 0.5 * h * k2[0], r1 + 0.5 * h * k2[1]), e2, eps_half, la)
    k4 = adaptive_update_rate((r0 + h * k3[0], r1 + h * k3[1]), e2, eps1, la)
    s = h / 6.0
    return (r0 + s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]), r1 + s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]))


def lyapunov_v1(sample: ControlSample) -> float:
    """V1 = 1/2 e1'e1 + 1/2 e2'e2  (Eq 26), the Lyapunov function of Theorem 1: the paper's stability argument as
    an analysis of a run; no law uses it (tests/test_control.py checks Theorem 1 with it)."""
    e1, e2 = sample.e1, sample.e2
    return 0.5 * (e1[0] ** 2 + e1[1] ** 2 + e2[0] ** 2 + e2[1] ** 2)
