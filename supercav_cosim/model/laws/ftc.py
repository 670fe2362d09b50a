"""The paper's adaptive fault-tolerant control: (23) with the law (31) and the update law (32),
Xi(e2) = diag(sign(e21), sign(e22)), or sat(e2/phi) with a boundary layer phi > 0."""
from __future__ import annotations

from typing import Any, Mapping

from ..nominal import NominalModel
from ..reference import RefSample
from .adaptation import advance_adaptation
from .backstepping import Backstepping, backstepping_command
from .law import ControlGains, ControlSample, measured_state


def adaptive_ftc_control(x: tuple, ref: RefSample, model: NominalModel, gains: ControlGains,
                         rho_hat: tuple[float, float]) -> ControlSample:
    """Adaptive FTC: (23) with u = -C_bar^-1 (e1 + kappa2 e2 + B_bar x2 + F_g_bar + F_p_bar - x2d' - xi'
    + Xi(e2) rho_hat)  (Eq 31)."""
    return backstepping_command(x, ref, model, gains, rho_hat)


class AdaptiveFTC(Backstepping):
    """The adaptive FTC (23) + (31) + (32): the backstepping law with the switching term Xi(e2) rho_hat, rho_hat
    adapted over each step (the law's memory)."""

    name = "ftc"

    def sample(self, measured, ref: RefSample, t: float) -> ControlSample:
        cfg = self.config
        return adaptive_ftc_control(measured_state(measured), ref, cfg.model, cfg.gains, self.rho_hat)

    def advance(self, sample: ControlSample, measured, ref: RefSample, t: float, h: float) -> None:
        self.rho_hat = advance_adaptation(self.rho_hat, sample.e2, t, h, self.config.gains, self.start_time)

    def state(self) -> dict:
        return {"rho_hat": list(self.rho_hat)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.rho_hat = tuple(float(v) for v in state["rho_hat"])
