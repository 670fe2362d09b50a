"""FMU slave: the adaptive fault-tolerant controller (23)+(31)+(32), or conventional backstepping (23)+(25)."""
# pythonfmu finds the slave by the literal "class X(Fmi2Slave):", so the project's base is imported under that name.
from supercav_cosim.control import (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, CONTROLLER_SPECS, ControllerConfig,
                                    adaptive_gain, controller_output_values)
from supercav_cosim.fmu_support import SupercavFmu as Fmi2Slave
from supercav_cosim.reference import external_sample


class AdaptiveFTCController(Fmi2Slave):
    """Sampled controller: at the start of each step it reads the states and the reference, computes u and
    holds it over the step (zero-order hold); rho_hat of (32) is integrated over the step."""

    description = ("Adaptive fault-tolerant backstepping controller (Eqs 23, 31, 32) or conventional backstepping "
                   "(Eqs 23, 25) for the supercavitating vehicle; zero-order hold of the command over each step")
    PARAMETERS = CONTROLLER_SPECS
    INPUTS = CONTROLLER_INPUTS
    OUTPUTS = CONTROLLER_OUTPUTS
    SAMPLED = True

    def configure(self, values):
        self.config = ControllerConfig.from_values(values)
        self.rho_hat = self.config.gains.rho_hat0
        self.last = None

    def reference(self, t):
        if self.config.reference.kind == "external":
            i = self.inputs
            return external_sample(i["z_ref"], i["theta_ref"], i["w_ref"], i["q_ref"], i["z_ref_dot"],
                                   i["theta_ref_dot"], i["z_ref_ddot"], i["theta_ref_ddot"], i["w_ref_dot"],
                                   i["q_ref_dot"])
        return self.config.reference_at(t)

    def sample_outputs(self, t, commit):
        i = self.inputs
        ref = self.reference(t)
        sample = self.config.sample((i["z"], i["theta"], i["w"], i["q"]), ref, self.rho_hat)
        if commit:
            self.last = sample
        return controller_output_values(sample, self.rho_hat, adaptive_gain(t, self.config.gains, self.start_time),
                                        ref)

    def advance(self, t, h):
        self.rho_hat = self.config.advance(self.rho_hat, self.last, t, h, self.start_time)

    def internal_state(self):
        return {"rho_hat": list(self.rho_hat)}

    def restore_internal_state(self, state):
        self.rho_hat = tuple(state["rho_hat"])
