"""FMU slave: the adaptive fault-tolerant controller (23)+(31)+(32), conventional backstepping (23)+(25), the
constrained FTC, or the active FTC with detection and isolation of a locked actuator (beyond the paper,
docs/MODEL.md)."""
# pythonfmu (an FMI 2.0 exporter; the FMI 3.0 FMU wraps the same slave: fmi/native/fmi3_functions.c) finds the slave
# by the literal "class X(Fmi2Slave):": the project's base, BlockSlave, is a pythonfmu Fmi2Slave under that name.
from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave
from supercav_cosim.model.blocks.controller_block import ControllerBlock


class AdaptiveFTCController(Fmi2Slave):
    """Sampled controller: at the start of each step it reads the states and the reference, computes u and
    holds it over the step (zero-order hold); rho_hat of (32) is integrated over the step."""

    description = ("Adaptive fault-tolerant backstepping controller (Eqs 23, 31, 32), conventional backstepping "
                   "(Eqs 23, 25), or the adaptive FTC with its command kept within the actuator limits by a command "
                   "filter (law 2, beyond the paper), or that law with detection and isolation of a locked actuator "
                   "from the servos' reported positions and reconfiguration to the other actuator (law 3, beyond the "
                   "paper) for the supercavitating vehicle; zero-order hold of the command over each step")
    block = ControllerBlock
