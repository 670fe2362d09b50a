"""FMU slave: the actuator block between controller and vehicle: saturation and faults, Eqs (18), (41), (42)."""
# pythonfmu (an FMI 2.0 exporter; the FMI 3.0 FMU wraps the same slave: fmi/native/fmi3_functions.c) finds the slave
# by the literal "class X(Fmi2Slave):": the project's base, BlockSlave, is a pythonfmu Fmi2Slave under that name.
from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave
from supercav_cosim.model.blocks.actuator_block import ActuatorBlock


class ActuatorFaultInjector(Fmi2Slave):
    """Sampled actuator block: at the start of each step it applies saturation, rate limit, stuck, multiplicative
    and additive faults to the command and holds the result over the step."""

    description = ("Actuator saturation and faults (Eq 18; multiplicative (41), additive (42), stuck, loss of "
                   "effectiveness, bias, rate limit) for the fin and the cavitator; zero-order hold over each step")
    block = ActuatorBlock
