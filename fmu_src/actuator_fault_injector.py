"""FMU slave: the actuator block between controller and vehicle: saturation and faults, Eqs (18), (41), (42)."""
# pythonfmu finds the slave by the literal "class X(Fmi2Slave):", so the project's base is imported under that name.
from supercav_cosim.faults import (FAULT_INPUTS, FAULT_OUTPUTS, FAULT_SPECS, ActuatorState, FaultConfig,
                                   fault_output_values)
from supercav_cosim.fmu_support import SupercavFmu as Fmi2Slave


class ActuatorFaultInjector(Fmi2Slave):
    """Sampled actuator block: at the start of each step it applies saturation, rate limit, stuck, multiplicative
    and additive faults to the command and holds the result over the step."""

    description = ("Actuator saturation and faults (Eq 18; multiplicative (41), additive (42), stuck, loss of "
                   "effectiveness, bias, rate limit) for the fin and the cavitator; zero-order hold over each step")
    PARAMETERS = FAULT_SPECS
    INPUTS = FAULT_INPUTS
    OUTPUTS = FAULT_OUTPUTS
    SAMPLED = True

    def configure(self, values):
        self.config = FaultConfig.from_values(values)
        self.memory = (ActuatorState(), ActuatorState())

    def sample_outputs(self, t, commit):
        (fin, cav), memory = self.config.output((self.inputs["delta_f_cmd"], self.inputs["delta_c_cmd"]), t,
                                                self.memory)
        if commit:
            self.memory = memory
        return fault_output_values(fin, cav)

    def internal_state(self):
        return {"memory": [list(m) for m in self.memory]}

    def restore_internal_state(self, state):
        self.memory = tuple(ActuatorState(*m) for m in state["memory"])
