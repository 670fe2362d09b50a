"""The two control laws of the paper and the adaptive update law.

* virtual control (23) and its analytic time derivative (docs/MODEL.md, "Controllers"),
* conventional backstepping (23) + (25)  (the printed (40) lacks C_bar^-1; it is read as (25)),
* adaptive fault-tolerant control (23) + (31) with the update law (32),
  Xi(e2) = diag(sign(e21), sign(e22)), or sat(e2/phi) with a boundary layer phi > 0.

Channel 1 is the force channel (z, w), channel 2 the moment channel (theta, q).  kappa1 and kappa2
are per channel.  All functions are pure; the adaptive state rho_hat is passed in and returned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple

from .nominal import NominalModel
from .parameters import GAIN_SPECS, default, default_field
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

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ControlGains":
        """From checked flat values named as in :data:`~.parameters.GAIN_SPECS`."""
        return cls(kappa1=(v["kappa1_1"], v["kappa1_2"]), kappa2=(v["kappa2_1"], v["kappa2_2"]), lam=v["lambda"],
                   gamma=v["gamma"], epsilon0=v["epsilon0"], rho_hat0=(v["rho_hat0_1"], v["rho_hat0_2"]),
                   boundary_layer=v["boundary_layer"])


class ControlSample(NamedTuple):
    """What the controller computes at one sampling instant."""

    u: tuple[float, float]      # (delta_f_cmd, delta_c_cmd), rad
    e1: tuple[float, float]     # virtual tracking error e1 = x1 - x1d  (21)
    e2: tuple[float, float]     # virtual tracking error e2 = x2 - x2d - xi  (21)
    xi: tuple[float, float]     # virtual control (23)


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


def _control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
             robust: tuple[float, float]) -> ControlSample:
    # u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi' + robust)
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
    nu0 = e1[0] + k2[0] * e2[0] + bx[0] + fg[0] + fp[0] - wd_dot - xi_dot[0] + robust[0] * switching_term(e2[0], gains.boundary_layer)
    nu1 = e1[1] + k2[1] * e2[1] + bx[1] + fg[1] + fp[1] - qd_dot - xi_dot[1] + robust[1] * switching_term(e2[1], gains.boundary_layer)
    u = matvec2(model.C_bar_inv, -nu0, -nu1)
    return ControlSample(u, e1, e2, xi)


def backstepping_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains) -> ControlSample:
    """Conventional backstepping: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar
    - x2d' - xi')  (Eq 25)."""
    return _control(x, ref, model, gains, (0.0, 0.0))


def adaptive_ftc_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
                         rho_hat: tuple[float, float]) -> ControlSample:
    """Adaptive FTC: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi'
    + Xi(e2) rho_hat)  (Eq 31)."""
    return _control(x, ref, model, gains, rho_hat)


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
    a0, a1 = la * abs(e2[0]), la * abs(e2[1])
    eps0 = adaptive_gain(t, gains, t_start)
    eps_half = adaptive_gain(t + 0.5 * h, gains, t_start)
    eps1 = adaptive_gain(t + h, gains, t_start)
    # rho' = a - eps(s) rho: stages of RK4 with the exact eps at s = t, t + h/2, t + h.
    k1 = (a0 - eps0 * r0, a1 - eps0 * r1)
    k2 = (a0 - eps_half * (r0 + 0.5 * h * k1[0]), a1 - eps_half * (r1 + 0.5 * h * k1[1]))
    k3 = (a0 - eps_half * (r0 + 0.5 * h * k2[0]), a1 - eps_half * (r1 + 0.5 * h * k2[1]))
    k4 = (a0 - eps1 * (r0 + h * k3[0]), a1 - eps1 * (r1 + h * k3[1]))
    s = h / 6.0
    return (r0 + s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]), r1 + s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]))


def lyapunov_v1(sample: ControlSample) -> float:
    """V1 = 1/2 e1'e1 + 1/2 e2'e2  (Eq 26)."""
    e1, e2 = sample.e1, sample.e2
    return 0.5 * (e1[0] ** 2 + e1[1] ** 2 + e2[0] ** 2 + e2[1] ** 2)
