"""The full nonlinear dive-plane model of the vehicle, Eqs (1)-(15), and its integrator.

State x = (z, theta, w, q): depth (m, positive down), pitch (rad), body-z velocity (m/s), pitch rate
(rad/s).  Inputs: fin deflection delta_f and cavitator deflection delta_c (rad), as they reach the
vehicle (after the actuator block).  Frames and signs are those printed in the paper; moments are
about the cavitator (the body origin), so a z-force F at the tail (x = -L) gives the moment L F.

The hot path is scalar ``math`` on floats: it runs four times per RK4 sub-step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .parameters import ENVELOPE_SPECS, PLANING_MODELS, default_field
from .specs import EnvelopeError, ParameterError
from .vehicle import VehicleParams


class State(NamedTuple):
    """Plant state (z, theta, w, q) in SI units."""

    z: float
    theta: float
    w: float
    q: float


# ---------------------------------------------------------------------------------------------
# Forces and moments, Eqs (5)-(15)
# ---------------------------------------------------------------------------------------------
def gravity_force(theta: float, p: VehicleParams) -> tuple[float, float]:
    """Gravity force and moment on the body z axis: F = M g cos(theta), M = -x_cg M g cos(theta)  (Eq 5)."""
    f = p.M * p.g * math.cos(theta)
    return f, -p.x_cg * f


def cavitator_angle_of_attack(w: float, delta_c: float, p: VehicleParams) -> float:
    """alpha_c = atan(w/V) + delta_c  (Eq 7)."""
    return math.atan(w / p.V) + delta_c


def cavitator_force(w: float, delta_c: float, p: VehicleParams) -> float:
    """Body-z cavitator force 1/2 rho V^2 pi R_n^2 C_x0 (1+sigma) cos(alpha_c) sin(delta_c)  (Eqs 6, 8).

    It acts at the body origin, so it has no moment.
    """
    return p.cavitator_force_scale * math.cos(math.atan(w / p.V) + delta_c) * math.sin(delta_c)


def fin_angle_of_attack(w: float, q: float, delta_f: float, p: VehicleParams) -> float:
    """alpha_f = atan((w + q L)/V) + delta_f  (Eq 15)."""
    return math.atan((w + q * p.L) / p.V) + delta_f


def fin_force(w: float, q: float, delta_f: float, p: VehicleParams) -> tuple[float, float]:
    """Fin force F = -1/2 rho V^2 pi R_n^2 C_x0 (1+sigma) n alpha_f and moment M = F L  (Eq 14)."""
    f = -p.cavitator_force_scale * p.n * (math.atan((w + q * p.L) / p.V) + delta_f)
    return f, f * p.L


def planing_immersion(theta: float, p: VehicleParams) -> float:
    """Immersion depth h of the tail in the cavity wall (Eq 13); 0 inside the band |theta| <= (R_c-R)/L."""
    thr = p.planing_threshold
    if theta > thr:
        return p.R - p.R_c + p.L * theta
    if theta < -thr:
        return p.R - p.R_c - p.L * theta
    return 0.0


def planing_angle(theta: float, w: float, p: VehicleParams) -> float:
    """Planing angle alpha_plane (Eq 10): theta - (w +/- R_c_dot)/V outside the band, 0 inside."""
    thr = p.planing_threshold
    if theta > thr:
        return theta - (w + p.R_c_dot) / p.V
    if theta < -thr:
        return theta - (w - p.R_c_dot) / p.V
    return 0.0


def planing_force(theta: float, w: float, p: VehicleParams, model: str = "paper") -> tuple[float, float]:
    """Planing force and moment (Eqs 9, 10, 13) under the reading ``model`` (docs/MODEL.md, "Plant").

    * ``paper``: Eq (9) as printed, F = k sin(a) cos(a) (R+h)/(R+2h) [1 - ((R_c-R)/(h+R_c-R))^2] and
      M = k cos^2(a) h^2/(h+R_c-R) (R+h)/(R+2h), with k = 1/2 pi rho R^2 V^2;
    * ``restoring``: the force of Eq (9) with its sign reversed (it opposes the immersion) acting at the
      tail, so M = L F;
    * ``off``: no planing.
    Both are zero while the tail is inside the cavity (h = 0).
    """
    if model == "off":
        return 0.0, 0.0
    h = planing_immersion(theta, p)
    if h <= 0.0:
        return 0.0, 0.0
    a = planing_angle(theta, w, p)
    gap = p.R_c - p.R
    shape = (p.R + h) / (p.R + 2.0 * h)
    k = p.planing_force_scale
    f = k * math.sin(a) * math.cos(a) * shape * (1.0 - (gap / (h + gap)) ** 2)
    if model == "paper":
        return f, k * math.cos(a) ** 2 * h * h / (h + gap) * shape
    if model == "restoring":
        return -f, -f * p.L
    raise ParameterError("planing_model", model, f"expected one of {sorted(PLANING_MODELS)}")


# ---------------------------------------------------------------------------------------------
# Dynamics, Eqs (1)-(4), and integration
# ---------------------------------------------------------------------------------------------
def dive_plane_derivatives(x: State | tuple, delta_f: float, delta_c: float, p: VehicleParams,
                           planing: str = "paper") -> tuple[float, float, float, float]:
    """Time derivative of (z, theta, w, q) for the full nonlinear model.

    Kinematics (1): z' = w cos(theta) - V sin(theta), theta' = q.  Dynamics (2):
    J [w', q']^T = q V [M, -M x_cg]^T + [F_z, M_z]^T, with F_z and M_z the sums (3)-(4) of gravity (5),
    fin (14), cavitator (8) and planing (9).
    """
    z, theta, w, q = x
    V = p.V
    fg, mg = gravity_force(theta, p)
    ff, mf = fin_force(w, q, delta_f, p)
    fp, mp = planing_force(theta, w, p, planing)
    fz = fg + ff + cavitator_force(w, delta_c, p) + fp
    mz = mg + mf + mp
    rhs_f = q * V * p.M + fz
    rhs_m = -q * V * p.M * p.x_cg + mz
    (a, b), (c, d) = p.inverse_inertia_matrix
    return (w * math.cos(theta) - V * math.sin(theta), q, a * rhs_f + b * rhs_m, c * rhs_f + d * rhs_m)


def rk4_step(x: tuple, delta_f: float, delta_c: float, h: float, substeps: int, p: VehicleParams,
             planing: str = "paper") -> State:
    """Advance the state over one communication step h with the inputs held (zero-order hold).

    Classical fourth-order Runge-Kutta with ``substeps`` equal sub-steps.
    """
    f = dive_plane_derivatives
    z, th, w, q = x
    dt = h / substeps
    half = 0.5 * dt
    for _ in range(substeps):
        k1 = f((z, th, w, q), delta_f, delta_c, p, planing)
        k2 = f((z + half * k1[0], th + half * k1[1], w + half * k1[2], q + half * k1[3]),
               delta_f, delta_c, p, planing)
        k3 = f((z + half * k2[0], th + half * k2[1], w + half * k2[2], q + half * k2[3]),
               delta_f, delta_c, p, planing)
        k4 = f((z + dt * k3[0], th + dt * k3[1], w + dt * k3[2], q + dt * k3[3]),
               delta_f, delta_c, p, planing)
        s = dt / 6.0
        z += s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        th += s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        w += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        q += s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    return State(z, th, w, q)


class PlantOutputs(NamedTuple):
    """Diagnostic outputs of the plant at a state and input."""

    alpha_c: float
    alpha_f: float
    F_plane: float
    M_plane: float
    planing_contact: bool


def plant_outputs(x: tuple, delta_f: float, delta_c: float, p: VehicleParams,
                  planing: str = "paper") -> PlantOutputs:
    """Angles of attack (7), (15), planing force and moment (9) and whether the tail touches the wall."""
    z, theta, w, q = x
    fp, mp = planing_force(theta, w, p, planing)
    return PlantOutputs(cavitator_angle_of_attack(w, delta_c, p), fin_angle_of_attack(w, q, delta_f, p),
                        fp, mp, planing != "off" and planing_immersion(theta, p) > 0.0)


# ---------------------------------------------------------------------------------------------
# Envelope: where the model means anything (docs/MODEL.md, "Envelope")
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Envelope:
    """Limits of the model: the tail's immersion (as a multiple of R) and the body's angle of attack; and the depth
    range of the mission (|z| <= depth_max: beyond, the vehicle has lost its depth)."""

    immersion_ratio: float = default_field(ENVELOPE_SPECS, "envelope.immersion_ratio")
    attack_angle_max: float = default_field(ENVELOPE_SPECS, "envelope.attack_angle_max")
    depth_max: float = default_field(ENVELOPE_SPECS, "envelope.depth_max")


def check_envelope(x: tuple, t: float, p: VehicleParams, envelope: Envelope) -> None:
    """Raise :class:`~.specs.EnvelopeError` when the state x at time t is not finite, the tail is immersed deeper
    than ``immersion_ratio`` R in the cavity wall (Eq 13; the planing model (9) describes a tail partly in the
    wall), the body's angle of attack atan(|w|/V) exceeds ``attack_angle_max`` (the cavity of (11)-(12) is
    the steady axisymmetric one) or |z| exceeds ``depth_max`` (the vehicle has lost its depth)."""
    z, theta, w, q = x
    for name, value in zip(("z", "theta", "w", "q"), x):
        if not math.isfinite(value):
            raise EnvelopeError(t, name, value, math.inf, "the state is not finite")
    h = planing_immersion(theta, p)
    if h > envelope.immersion_ratio * p.R:
        raise EnvelopeError(t, "immersion h", h, envelope.immersion_ratio * p.R,
                            f"the tail is deeper than {envelope.immersion_ratio:g} R in the cavity wall; theta = "
                            f"{math.degrees(theta):.3g} deg")
    attack = math.atan(abs(w) / p.V)
    if attack > envelope.attack_angle_max:
        raise EnvelopeError(t, "angle of attack atan(|w|/V)", attack, envelope.attack_angle_max,
                            f"w = {w:.4g} m/s at V = {p.V:g} m/s")
    if abs(z) > envelope.depth_max:
        raise EnvelopeError(t, "depth |z|", abs(z), envelope.depth_max, "the vehicle has lost its depth")


def rk4_step_in_envelope(x: tuple, delta_f: float, delta_c: float, t: float, h: float, substeps: int,
                         p: VehicleParams, planing: str, envelope: Envelope) -> State:
    """:func:`rk4_step` from t to t + h, the result checked by :func:`check_envelope`; the equations' own
    failures far outside the model (a math domain error, an overflow) are reported the same way."""
    try:
        x_next = rk4_step(x, delta_f, delta_c, h, substeps, p, planing)
    except (ValueError, OverflowError, ZeroDivisionError) as e:
        raise EnvelopeError(t + h, "state", math.nan, math.nan, f"the equations are undefined there: {e}") from None
    check_envelope(x_next, t + h, p, envelope)
    return x_next
