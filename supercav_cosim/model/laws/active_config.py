"""ftc_active's own configuration: its monitor's thresholds (model/laws/monitor.py), its reconfigured law's weights
(model/laws/reconfiguration.py) and the constrained law's robust adaptation it flies with."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from ..parameters import ACTIVE_SPECS, default_field
from .adaptation import AdaptationBounds


@dataclass(frozen=True)
class ActiveConfig:
    """The monitor's thresholds and the reconfigured law's LQR weights (:data:`~..parameters.ACTIVE_SPECS`)."""

    residual_threshold: float = default_field(ACTIVE_SPECS, "fdi.residual_threshold")
    motion_threshold: float = default_field(ACTIVE_SPECS, "fdi.motion_threshold")
    persistence: float = default_field(ACTIVE_SPECS, "fdi.persistence")
    release_threshold: float = default_field(ACTIVE_SPECS, "fdi.release_threshold")
    weight_depth: float = default_field(ACTIVE_SPECS, "reconfig.weight_depth")
    weight_integral: float = default_field(ACTIVE_SPECS, "reconfig.weight_integral")
    weight_pitch: float = default_field(ACTIVE_SPECS, "reconfig.weight_pitch")
    weight_rates: float = default_field(ACTIVE_SPECS, "reconfig.weight_rates")
    weight_input: float = default_field(ACTIVE_SPECS, "reconfig.weight_input")
    wall_lead: float = default_field(ACTIVE_SPECS, "reconfig.wall_lead")
    wall_band: float = default_field(ACTIVE_SPECS, "reconfig.wall_band")
    test: int = default_field(ACTIVE_SPECS, "fdi.test")
    residual_std: float = default_field(ACTIVE_SPECS, "fdi.residual_std")
    cusum_drift: float = default_field(ACTIVE_SPECS, "fdi.cusum_drift")
    cusum_threshold: float = default_field(ACTIVE_SPECS, "fdi.cusum_threshold")
    still_band: float = default_field(ACTIVE_SPECS, "fdi.still_band")
    planing_model: int = default_field(ACTIVE_SPECS, "reconfig.planing_model")
    servo_tolerance: float = default_field(ACTIVE_SPECS, "fdi.servo_tolerance")
    #: the constrained law's robust adaptation (ftc_active is that law plus its monitor)
    adaptation: AdaptationBounds = field(default_factory=AdaptationBounds)

    @classmethod
    def from_values(cls, v: Mapping[str, Any]) -> "ActiveConfig":
        """From checked flat values named as in :data:`~.parameters.ACTIVE_SPECS` and ``ADAPTATION_SPECS``."""
        return cls(*(v[s.name] for s in ACTIVE_SPECS), adaptation=AdaptationBounds.from_values(v))
