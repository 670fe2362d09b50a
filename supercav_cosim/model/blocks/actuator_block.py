"""The actuator block: saturation and faults (18), (41), (42) between the controller's command and the vehicle, per
actuator (:mod:`..actuators`), and the servos' reported positions."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from ..actuators import POSITION_STREAMS, ActuatorFaults, ActuatorState, actuator_output
from ..parameters import ACTUATOR_SPECS, ACTUATORS
from ..specs import SignalSpec, checked_values, prefixed, unprefixed
from ..windows import window_times
from .block import Block


@dataclass(frozen=True)
class ActuatorConfig:
    """The actuator block: the faults of the fin and of the cavitator."""

    fin: ActuatorFaults = field(default_factory=ActuatorFaults)
    cavitator: ActuatorFaults = field(default_factory=ActuatorFaults)

    def event_times(self) -> list[float]:
        """Onset and end times of every enabled fault: the master puts a communication point on each."""
        return window_times(w for f in (self.fin, self.cavitator) for w in f.windows())

    def fault_onsets(self, start: float) -> dict[str, float]:
        """``actuator.fault`` -> onset of every fault of either actuator
        (:meth:`~..actuators.ActuatorFaults.fault_onsets`)."""
        return {f"{a}.{name}": t for a, f in zip(ACTUATORS, (self.fin, self.cavitator))
                for name, t in f.fault_onsets(start).items()}

    def fault_onset(self, start: float) -> float | None:
        """The earliest onset of a fault (:meth:`fault_onsets`), or None when there is none."""
        return min(self.fault_onsets(start).values(), default=None)

    def output(self, u: tuple, t: float, states: tuple[ActuatorState, ActuatorState]):
        """((fin sample, cavitator sample), new states) for u = (delta_f_cmd, delta_c_cmd) sampled at t."""
        fin, sf = actuator_output(u[0], t, self.fin, states[0], POSITION_STREAMS[0])
        cav, sc = actuator_output(u[1], t, self.cavitator, states[1], POSITION_STREAMS[1])
        return (fin, cav), (sf, sc)


class ActuatorBlock(Block):
    """Sampled actuator block: at the start of each step it applies saturation, rate limit, stuck,
    multiplicative and additive faults to the command and holds the result over the step."""

    PARAMETERS = (prefixed("fin", ACTUATOR_SPECS, what="Fin: ")
                  + prefixed("cavitator", ACTUATOR_SPECS, what="Cavitator: "))
    INPUTS = [
        SignalSpec("delta_f_cmd", "Commanded fin deflection", "rad"),
        SignalSpec("delta_c_cmd", "Commanded cavitator deflection", "rad"),
    ]
    OUTPUTS = [
        SignalSpec("delta_f", "Fin deflection tau_1 reaching the vehicle (Eq 18), held over the step", "rad"),
        SignalSpec("delta_c", "Cavitator deflection tau_2 reaching the vehicle (Eq 18), held over the step", "rad"),
        SignalSpec("g_f", "Fin effectiveness Gamma_g,1 at the sample (Eqs 18, 41)", "1", start=1.0),
        SignalSpec("g_c", "Cavitator effectiveness Gamma_g,2 at the sample (Eqs 18, 41)", "1", start=1.0),
        SignalSpec("d_f", "Fin additive fault Gamma_d,1 at the sample (Eqs 18, 42)", "rad"),
        SignalSpec("d_c", "Cavitator additive fault Gamma_d,2 at the sample (Eqs 18, 42)", "rad"),
        SignalSpec("delta_f_pos", "Fin servo position at the sample, as the servo reports it: after saturation, servo "
                   "(rate limit) and lock, through its position sensor, before Gamma_g and Gamma_d; held over the "
                   "step", "rad"),
        SignalSpec("delta_c_pos", "Cavitator servo position at the sample, as the servo reports it: after "
                   "saturation, servo (rate limit) and lock, through its position sensor, before Gamma_g and "
                   "Gamma_d; held over the step", "rad"),
    ]
    SAMPLED = True

    @classmethod
    def configure(cls, values: Mapping[str, Any]) -> ActuatorConfig:
        v = checked_values(cls.table(), values)
        return ActuatorConfig(*(ActuatorFaults.from_values(a, unprefixed(a, v)) for a in ACTUATORS))

    def reset(self) -> None:
        self.memory = (ActuatorState(), ActuatorState())
        self._last: tuple | None = None

    def _compute_sample(self, inputs: tuple, t: float):
        return self.config.output(inputs, t, self.memory)

    def outputs(self, inputs: tuple, t: float) -> tuple:
        (fin, cav), _ = self._sample(inputs, t)
        return (fin.tau, cav.tau, fin.g, cav.g, fin.d, cav.d, fin.position, cav.position)

    def advance(self, inputs: tuple, t: float, h: float) -> None:
        _, self.memory = self._sample(inputs, t)
        self._last = None

    def state(self) -> dict:
        return {"memory": [list(m) for m in self.memory]}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.memory = tuple(ActuatorState(*m) for m in state["memory"])
        self._last = None
