"""FMU slave: the supercavitating vehicle's full nonlinear dive-plane model, Eqs (1)-(15)."""
# pythonfmu finds the slave by the literal "class X(Fmi2Slave):", so the project's base is imported under that name.
from supercav_cosim.fmu_support import SupercavFmu as Fmi2Slave
from supercav_cosim.plant import PLANT_INPUTS, PLANT_OUTPUTS, PLANT_SPECS, PlantConfig, plant_output_values, rk4_step


class SupercavitatingVehicle(Fmi2Slave):
    """Plant: inputs delta_f, delta_c (held over each step); outputs the state and diagnostics."""

    description = ("Supercavitating vehicle, full nonlinear dive-plane model (Eqs 1-15 of 'Adaptive Fault-Tolerant "
                   "Control for Longitudinal Motion of Supercavitating Vehicles'), RK4 over each step")
    PARAMETERS = PLANT_SPECS
    INPUTS = PLANT_INPUTS
    OUTPUTS = PLANT_OUTPUTS
    FEEDTHROUGH = {"alpha_c": ["delta_c"], "alpha_f": ["delta_f"]}

    def configure(self, values):
        self.config = PlantConfig.from_values(values)
        self.state = tuple(self.config.initial)

    def sample_outputs(self, t, commit):
        return plant_output_values(self.state, self.inputs["delta_f"], self.inputs["delta_c"], self.config)

    def advance(self, t, h):
        c = self.config
        self.state = tuple(rk4_step(self.state, self.inputs["delta_f"], self.inputs["delta_c"], h, c.substeps,
                                    c.vehicle, c.planing_model))

    def internal_state(self):
        return {"state": list(self.state)}

    def restore_internal_state(self, state):
        self.state = tuple(state["state"])
