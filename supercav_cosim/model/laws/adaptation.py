"""The adaptive update law (32) of the adaptive FTC: rho_hat' = lambda |e2| - epsilon rho_hat with the adaptive gain
epsilon' = -gamma epsilon, integrated over a step with e2 held; and its robust form for the constrained laws
(docs/MODEL.md, "Bounded adaptation"): a dead zone D, a leakage sigma_0 that does not decay, and the projection of
rho_hat onto [0, rho_max] (Ioannou and Sun, Robust Adaptive Control, 1996, ch. 8)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from ..parameters import ADAPTATION_SPECS, default_field
from .law import ControlGains


@dataclass(frozen=True)
class AdaptationBounds:
    """The robust modifications of (32) (:data:`~..parameters.ADAPTATION_SPECS`); the defaults leave (32) as printed."""

    rho_max: tuple[float, float] = (math.inf, math.inf)
    leakage: float = default_field(ADAPTATION_SPECS, "adaptation.leakage")
    dead_zone: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "AdaptationBounds":
        """From checked flat values named as in :data:`~..parameters.ADAPTATION_SPECS`."""
        return cls(rho_max=(v["adaptation.rho_max_1"], v["adaptation.rho_max_2"]), leakage=v["adaptation.leakage"],
                   dead_zone=(v["adaptation.dead_zone_1"], v["adaptation.dead_zone_2"]))


#: (32) as printed
PAPER_ADAPTATION = AdaptationBounds()


def adaptive_gain(t: float, gains: ControlGains, t_start: float = 0.0) -> float:
    """epsilon(t) = epsilon(0) exp(-gamma (t - t_start)), the closed-form solution of epsilon' = -gamma epsilon (32)."""
    return gains.epsilon0 * math.exp(-gains.gamma * (t - t_start))


def adaptive_update_rate(rho_hat: tuple[float, float], e2: tuple[float, float], epsilon: float,
                         lam: float) -> tuple[float, float]:
    """rho_hat' = lambda |e2| - epsilon rho_hat  (Eq 32)."""
    return (lam * abs(e2[0]) - epsilon * rho_hat[0], lam * abs(e2[1]) - epsilon * rho_hat[1])


def dead_zone(e2: tuple[float, float], width: tuple[float, float]) -> tuple[float, float]:
    """D(|e2|) = max(|e2| - width, 0) per channel: no adaptation on an error the noise alone explains (Ioannou and
    Sun 1996, ch. 8, the dead zone); D(|e2|) = |e2| with width 0."""
    return (max(abs(e2[0]) - width[0], 0.0), max(abs(e2[1]) - width[1], 0.0))


def advance_adaptation(rho_hat: tuple[float, float], e2: tuple[float, float], t: float, h: float,
                       gains: ControlGains, t_start: float = 0.0,
                       bounds: AdaptationBounds = PAPER_ADAPTATION) -> tuple[float, float]:
    """Integrate (32) over [t, t + h] with e2 held from the sample at t (zero-order hold) and the exact
    epsilon(s); one classical RK4 step (the update is linear and slow next to 1/h).

    With ``bounds``: rho_hat' = lambda D(|e2|) - (epsilon(s) + sigma_0) rho_hat, then the projection of the step's
    end onto [0, rho_max] (the discrete projection: the closest point of the bounds).  The default bounds change no
    bit: D(|e2|) = |e2| and epsilon + 0 = epsilon exactly, and no projection is made."""
    paper = bounds == PAPER_ADAPTATION
    if not paper:
        e2 = dead_zone(e2, bounds.dead_zone)
    r0, r1 = rho_hat
    la = gains.lam
    leak = bounds.leakage
    eps0 = adaptive_gain(t, gains, t_start) + leak
    eps_half = adaptive_gain(t + 0.5 * h, gains, t_start) + leak
    eps1 = adaptive_gain(t + h, gains, t_start) + leak
    # the stages of RK4 on (32) with the exact eps at s = t, t + h/2, t + h
    k1 = adaptive_update_rate((r0, r1), e2, eps0, la)
    k2 = adaptive_update_rate((r0 + 0.5 * h * k1[0], r1 + 0.5 * h * k1[1]), e2, eps_half, la)
    k3 = adaptive_update_rate((r0 + 0.5 * h * k2[0], r1 + 0.5 * h * k2[1]), e2, eps_half, la)
    k4 = adaptive_update_rate((r0 + h * k3[0], r1 + h * k3[1]), e2, eps1, la)
    s = h / 6.0
    out = (r0 + s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]), r1 + s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]))
    if paper:
        return out
    return (min(max(out[0], 0.0), bounds.rho_max[0]), min(max(out[1], 0.0), bounds.rho_max[1]))
