"""The adaptive update law (32) of the adaptive FTC: rho_hat' = lambda |e2| - epsilon rho_hat with the adaptive gain
epsilon' = -gamma epsilon, integrated over a step with e2 held."""
from __future__ import annotations

import math

from .law import ControlGains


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

