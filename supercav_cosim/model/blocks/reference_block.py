"""The reference block: the loop's reference z_d, theta_d, w_d, q_d as signals (:mod:`..reference`), so that a
controller that is not the project's (a foreign FMU, ``[fmus.map.controller]``) reads it like any other input.

The project's controller computes the same reference inside (its ``reference.*`` parameters, the same
generator), so its runs do not need this block; a loop with a foreign controller has it first
(:func:`~...loop.description.with_foreign_controller`).
"""
from __future__ import annotations

from typing import Any, Mapping

from ..parameters import REFERENCE_KINDS, REFERENCE_SPECS, VEHICLE_SPECS
from ..reference import ReferenceConfig, reference_sample
from ..specs import ParameterError, ParameterSpec, SignalSpec, checked_values, prefixed, unprefixed
from .block import Block

_V = next(s for s in VEHICLE_SPECS if s.name == "V")


class ReferenceBlock(Block):
    """The built-in reference of the scenario's ``[reference]`` table at each communication point: setpoint,
    step, ramp or sine (:func:`~..reference.reference_sample`); no inputs, no memory."""

    # under the controller's names (reference.time: FMI 3.0's independent variable is "time")
    PARAMETERS = prefixed("reference", REFERENCE_SPECS) + [
        ParameterSpec(**{**_V.__dict__, "description": "Forward speed the pitch reference of a depth profile is "
                         "computed with, theta_d = (w_d - z_d')/V (the controller's nominal V)"})]
    INPUTS: list[SignalSpec] = []
    OUTPUTS = [SignalSpec("z_d", "Depth reference z_d", "m"),
               SignalSpec("theta_d", "Pitch reference theta_d", "rad"),
               SignalSpec("w_d", "Body-z velocity reference w_d", "m/s"),
               SignalSpec("q_d", "Pitch-rate reference q_d", "rad/s")]

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> tuple[ReferenceConfig, float]:
        v = checked_values(cls.table(), values)
        if v["reference.kind"] == REFERENCE_KINDS["external"]:
            raise ParameterError("reference.kind", v["reference.kind"], "the reference block generates the "
                                 "reference: expected setpoint, step, ramp or sine")
        return ReferenceConfig.from_values(unprefixed("reference", v)), v["V"]

    def reset(self) -> None:
        self.reference, self.speed = self.config

    def outputs(self, inputs: tuple, t: float) -> tuple:
        r = reference_sample(self.reference, t, self.speed)
        return r.x1d + r.x2d   # (z_d, theta_d, w_d, q_d)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        pass

    def state(self) -> dict:
        return {}

    def restore(self, state: Mapping[str, Any]) -> None:
        if not isinstance(state, Mapping) or state:
            raise ValueError(f"the reference block has no memory: expected {{}}, got {state!r:.80}")
