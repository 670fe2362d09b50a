"""The plant block: the vehicle's full nonlinear dive-plane model (1)-(15), integrated with RK4 over each step."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from ..parameters import ENVELOPE_SPECS, PLANT_OPTION_SPECS, VEHICLE_SPECS
from ..plant import Envelope, State, plant_outputs, rk4_step_in_envelope
from ..specs import SignalSpec, checked_values
from ..vehicle import VehicleParams
from .block import Block


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant block is parameterised by."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    planing_model: str = "paper"
    substeps: int = 1
    initial: State = State(0.0, 0.0, 0.0, 0.0)
    envelope: Envelope = field(default_factory=Envelope)


class PlantBlock(Block):
    """The vehicle: inputs delta_f, delta_c (held over each step); outputs the state and diagnostics.

    Continuous: the outputs at t are those of the state at t and the current input (alpha_c and alpha_f
    depend on the input: direct feedthrough).  ``advance`` integrates (1)-(15) with RK4 and raises
    :class:`~..specs.EnvelopeError` when the vehicle leaves the model's envelope.
    """

    PARAMETERS = VEHICLE_SPECS + PLANT_OPTION_SPECS + ENVELOPE_SPECS
    INPUTS = [
        # no bounds: the model takes any finite deflection (the paper's own first command is 114 deg of fin);
        # the actuator block's u_max is where limits live
        SignalSpec("delta_f", "Fin deflection delta_f reaching the vehicle (Eq 15)", "rad"),
        SignalSpec("delta_c", "Cavitator deflection delta_c reaching the vehicle (Eq 7)", "rad"),
    ]
    OUTPUTS = [
        SignalSpec("z", "Depth z, positive down (Eq 1)", "m"),
        SignalSpec("theta", "Pitch angle theta (Eq 1)", "rad"),
        SignalSpec("w", "Body-z velocity w (Eq 2)", "m/s"),
        SignalSpec("q", "Pitch rate q (Eq 2)", "rad/s"),
        SignalSpec("alpha_c", "Cavitator angle of attack (Eq 7), from the state and the current input", "rad"),
        SignalSpec("alpha_f", "Fin angle of attack (Eq 15), from the state and the current input", "rad"),
        SignalSpec("F_plane", "Planing force on the body z axis (Eq 9, selected reading)", "N"),
        SignalSpec("M_plane", "Planing moment about the cavitator (Eq 9, selected reading)", "N.m"),
        SignalSpec("planing_contact", "True while the tail touches the cavity wall (Eqs 10, 13)", kind=bool,
                   start=False),
    ]
    FEEDTHROUGH = {"alpha_c": ["delta_c"], "alpha_f": ["delta_f"]}

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> PlantConfig:
        table = cls.table()
        v = checked_values(table, values)
        vehicle = VehicleParams.from_values({s.name: v[s.name] for s in VEHICLE_SPECS})
        return PlantConfig(vehicle=vehicle, planing_model=table["planing_model"].choice_name(v["planing_model"]),
                           substeps=v["substeps"], initial=State(v["z0"], v["theta0"], v["w0"], v["q0"]),
                           envelope=Envelope(v["envelope.immersion_ratio"], v["envelope.attack_angle_max"],
                                             v["envelope.depth_max"]))

    def reset(self) -> None:
        self.x = self.config.initial

    def outputs(self, inputs: tuple, t: float) -> tuple:
        c = self.config
        return self.x + plant_outputs(self.x, inputs[0], inputs[1], c.vehicle, c.planing_model)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        c = self.config
        self.x = rk4_step_in_envelope(self.x, inputs[0], inputs[1], t, h, c.substeps, c.vehicle, c.planing_model,
                                      c.envelope)

    def state(self) -> dict:
        return {"x": list(self.x)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.x = State(*(float(v) for v in state["x"]))
