"""The two control laws of the paper and the adaptive update law.

* virtual control (23) and its analytic time derivative (MODEL-NOTES),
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
from .parameters import ParameterSpec, SignalSpec, checked_values, prefixed, spec_table, unprefixed
from .plant import PLANING_MODELS
from .reference import REFERENCE_SPECS, ReferenceConfig, RefSample, reference_sample
from .vehicle import VEHICLE_SPECS, VehicleParams, matvec2

LAWS = {"ftc": 0, "backstepping": 1}


@dataclass(frozen=True)
class ControlGains:
    """Gains and initial adaptive values; defaults are those of Section 4."""

    kappa1: tuple[float, float] = (20.0, 20.0)
    kappa2: tuple[float, float] = (4.0, 4.0)
    lam: float = 2.0
    gamma: float = 2.0
    epsilon0: float = 20.0
    rho_hat0: tuple[float, float] = (10.0, 2.0)
    boundary_layer: float = 0.0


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
    """Analytic xi' along the nominal kinematics x1' = A x1 + x2 (MODEL-NOTES):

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


# ---------------------------------------------------------------------------------------------
# Configuration of the controller block
# ---------------------------------------------------------------------------------------------
GAIN_SPECS: list[ParameterSpec] = [
    ParameterSpec("law", int, LAWS["ftc"], "Control law: 0 = adaptive FTC (23)+(31)+(32), 1 = conventional "
                  "backstepping (23)+(25)", min=0, max=1, choices=LAWS),
    ParameterSpec("kappa1_1", float, 20.0, "Virtual-control gain kappa1, force channel (Eq 23)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa1_2", float, 20.0, "Virtual-control gain kappa1, moment channel (Eq 23)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa2_1", float, 4.0, "Feedback gain kappa2, force channel (Eqs 25, 31)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa2_2", float, 4.0, "Feedback gain kappa2, moment channel (Eqs 25, 31)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("lambda", float, 2.0, "Adaptation gain lambda (Eq 32)", "1/s", min=0.0, min_exclusive=True),
    ParameterSpec("gamma", float, 2.0, "Decay rate gamma of the adaptive gain epsilon (Eq 32)", "1/s", min=0.0),
    ParameterSpec("epsilon0", float, 20.0, "Initial adaptive gain epsilon(0) (Eq 32)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("rho_hat0_1", float, 10.0, "Initial uncertainty-bound estimate rho_hat_1(0) (Eq 32)", "m/s2",
                  min=0.0),
    ParameterSpec("rho_hat0_2", float, 2.0, "Initial uncertainty-bound estimate rho_hat_2(0) (Eq 32)", "rad/s2",
                  min=0.0),
    ParameterSpec("boundary_layer", float, 0.0, "Boundary layer phi of sign(e2) in (31); 0 = the paper's "
                  "sign function", "1", min=0.0),
]
NOMINAL_SPECS: list[ParameterSpec] = prefixed("nominal", VEHICLE_SPECS + [
    ParameterSpec("planing_model", int, PLANING_MODELS["paper"],
                  "Planing force reading of the feed-forward F_p_bar: 0 = paper, 1 = restoring, 2 = off",
                  min=0, max=2, choices=PLANING_MODELS)], what="Nominal model: ")
CONTROLLER_SPECS: list[ParameterSpec] = (GAIN_SPECS + NOMINAL_SPECS
                                         + prefixed("reference", REFERENCE_SPECS, what="Reference: "))
CONTROLLER_TABLE = spec_table(CONTROLLER_SPECS)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller block is parameterised by."""

    law: str = "ftc"
    gains: ControlGains = field(default_factory=ControlGains)
    model: NominalModel = field(default_factory=NominalModel)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "ControllerConfig":
        """From flat parameter values (FMU names, see :data:`CONTROLLER_SPECS`)."""
        v = checked_values(CONTROLLER_TABLE, values)
        nominal = unprefixed("nominal", v)
        planing = CONTROLLER_TABLE["nominal.planing_model"].choice_name(nominal.pop("planing_model"))
        gains = ControlGains(kappa1=(v["kappa1_1"], v["kappa1_2"]), kappa2=(v["kappa2_1"], v["kappa2_2"]),
                             lam=v["lambda"], gamma=v["gamma"], epsilon0=v["epsilon0"],
                             rho_hat0=(v["rho_hat0_1"], v["rho_hat0_2"]), boundary_layer=v["boundary_layer"])
        return cls(law=CONTROLLER_TABLE["law"].choice_name(v["law"]), gains=gains,
                   model=NominalModel(VehicleParams.from_values(nominal), planing),
                   reference=ReferenceConfig.from_values(unprefixed("reference", v)))

    def reference_at(self, t: float) -> RefSample:
        """The built-in reference at t (the nominal V sets the pitch reference of depth profiles)."""
        return reference_sample(self.reference, t, self.model.vehicle.V)

    def sample(self, x: tuple, ref: RefSample, rho_hat: tuple[float, float]) -> ControlSample:
        """The selected law at state x, reference ref and current rho_hat."""
        if self.law == "ftc":
            return adaptive_ftc_control(x, ref, self.model, self.gains, rho_hat)
        return backstepping_control(x, ref, self.model, self.gains)

    def advance(self, rho_hat: tuple[float, float], sample: ControlSample, t: float, h: float,
                t_start: float = 0.0) -> tuple[float, float]:
        """rho_hat at t + h; the conventional law has no adaptation, so rho_hat stays as it is."""
        if self.law == "ftc":
            return advance_adaptation(rho_hat, sample.e2, t, h, self.gains, t_start)
        return rho_hat


CONTROLLER_INPUTS: list[SignalSpec] = [
    SignalSpec("z", "Measured depth z", "m"),
    SignalSpec("theta", "Measured pitch angle theta", "rad"),
    SignalSpec("w", "Measured body-z velocity w", "m/s"),
    SignalSpec("q", "Measured pitch rate q", "rad/s"),
    # used only when reference.kind = external
    SignalSpec("z_ref", "External reference z_d (reference.kind = external)", "m"),
    SignalSpec("theta_ref", "External reference theta_d (reference.kind = external)", "rad"),
    SignalSpec("w_ref", "External reference w_d (reference.kind = external)", "m/s"),
    SignalSpec("q_ref", "External reference q_d (reference.kind = external)", "rad/s"),
    SignalSpec("z_ref_dot", "External reference dz_d/dt (reference.kind = external)", "m/s"),
    SignalSpec("theta_ref_dot", "External reference dtheta_d/dt (reference.kind = external)", "rad/s"),
    SignalSpec("z_ref_ddot", "External reference d2z_d/dt2 (reference.kind = external)", "m/s2"),
    SignalSpec("theta_ref_ddot", "External reference d2theta_d/dt2 (reference.kind = external)", "rad/s2"),
    SignalSpec("w_ref_dot", "External reference dw_d/dt (reference.kind = external)", "m/s2"),
    SignalSpec("q_ref_dot", "External reference dq_d/dt (reference.kind = external)", "rad/s2"),
]
CONTROLLER_OUTPUTS: list[SignalSpec] = [
    SignalSpec("delta_f_cmd", "Commanded fin deflection u_1 (Eq 25 or 31), held over the step", "rad"),
    SignalSpec("delta_c_cmd", "Commanded cavitator deflection u_2 (Eq 25 or 31), held over the step", "rad"),
    SignalSpec("rho_hat_1", "Estimated uncertainty bound rho_hat_1 at the sample (Eq 32)", "m/s2"),
    SignalSpec("rho_hat_2", "Estimated uncertainty bound rho_hat_2 at the sample (Eq 32)", "rad/s2"),
    SignalSpec("epsilon", "Adaptive gain epsilon(t) at the sample (Eq 32)", "1/s"),
    SignalSpec("e1_1", "Virtual tracking error e1 = z - z_d (Eq 21)", "m"),
    SignalSpec("e1_2", "Virtual tracking error e1 = theta - theta_d (Eq 21)", "rad"),
    SignalSpec("e2_1", "Virtual tracking error e2 = w - w_d - xi_1 (Eq 21)", "m/s"),
    SignalSpec("e2_2", "Virtual tracking error e2 = q - q_d - xi_2 (Eq 21)", "rad/s"),
    SignalSpec("z_d", "Depth reference in use at the sample", "m"),
    SignalSpec("theta_d", "Pitch reference in use at the sample", "rad"),
    SignalSpec("w_d", "Body-z velocity reference in use at the sample", "m/s"),
    SignalSpec("q_d", "Pitch-rate reference in use at the sample", "rad/s"),
]


def controller_output_values(sample: ControlSample, rho_hat: tuple[float, float], epsilon: float,
                             ref: RefSample) -> tuple:
    """The controller's outputs in the order of :data:`CONTROLLER_OUTPUTS`."""
    return sample.u + rho_hat + (epsilon,) + sample.e1 + sample.e2 + ref.x1d + ref.x2d
