"""Conventional backstepping, the paper's compared law: the virtual control (23) and its analytic time derivative
(docs/MODEL.md, "Controllers"), the law (25) (the printed (40) lacks C_bar^-1; it is read as (25)), and the form it
shares with the adaptive FTC (31) and the constrained FTC (:func:`backstepping_command`).
"""
from __future__ import annotations

from ..nominal import NominalModel
from ..reference import RefSample
from ..vehicle import matvec2
from .adaptation import adaptive_gain
from .law import ControlGains, ControlLaw, ControlSample, measured_state, sample_outputs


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


def backstepping_command(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
                         robust: tuple[float, float], chi1: tuple[float, float] = _NO_CHI,
                         chi2: tuple[float, float] = _NO_CHI,
                         disturbance: tuple[float, float] = _NO_CHI) -> ControlSample:
    """The law shared by (25), (31) and the constrained FTC:

    u = -C_bar^-1 (v1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi' + Xi(v2) robust),

    with the compensated errors v = e - chi of the constrained law; chi = 0 (v = e) gives (25) with robust = 0 and
    (31) with robust = rho_hat exactly.  ``disturbance``: the state estimator's (d_w, d_q), added to F_g_bar as
    known accelerations (the constrained laws on the estimator, docs/MODEL.md "State estimation"; 0 otherwise)."""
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
    nu0 = ((e1[0] - chi1[0]) + k2[0] * e2[0] + bx[0] + fg[0] + disturbance[0] + fp[0] - wd_dot - xi_dot[0]
           + robust[0] * switching_term(e2[0] - chi2[0], phi))
    nu1 = ((e1[1] - chi1[1]) + k2[1] * e2[1] + bx[1] + fg[1] + disturbance[1] + fp[1] - qd_dot - xi_dot[1]
           + robust[1] * switching_term(e2[1] - chi2[1], phi))
    u = matvec2(model.C_bar_inv, -nu0, -nu1)
    return ControlSample(u, e1, e2, xi, u, chi1, chi2)


def backstepping_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains) -> ControlSample:
    """Conventional backstepping: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar
    - x2d' - xi')  (Eq 25)."""
    return backstepping_command(x, ref, model, gains, (0.0, 0.0))


def lyapunov_v1(sample: ControlSample) -> float:
    """V1 = 1/2 e1'e1 + 1/2 e2'e2  (Eq 26), the Lyapunov function of Theorem 1: the paper's stability argument as
    an analysis of a run; no law uses it (tests/test_control.py checks Theorem 1 with it)."""
    e1, e2 = sample.e1, sample.e2
    return 0.5 * (e1[0] ** 2 + e1[1] ** 2 + e2[0] ** 2 + e2[1] ** 2)


class Backstepping(ControlLaw):
    """Conventional backstepping (23) + (25): no adaptation (rho_hat stays at rho_hat(0), which the controller
    still reports, with epsilon(t))."""

    name = "backstepping"

    def reset(self) -> None:
        self.rho_hat = self.config.gains.rho_hat0

    def sample(self, measured, ref: RefSample, t: float) -> ControlSample:
        cfg = self.config
        return backstepping_control(measured_state(measured), ref, cfg.model, cfg.gains)

    def outputs(self, sample: ControlSample, t: float) -> dict:
        return sample_outputs(sample, self.rho_hat, adaptive_gain(t, self.config.gains, self.start_time))
