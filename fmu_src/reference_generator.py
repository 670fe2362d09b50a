"""FMU slave: the loop's reference z_d, theta_d, w_d, q_d (setpoint, step, ramp or sine;
supercav_cosim/model/reference.py), for a controller that reads its reference on inputs."""
# pythonfmu (an FMI 2.0 exporter; the FMI 3.0 FMU wraps the same slave: fmi/native/fmi3_functions.c) finds the slave
# by the literal "class X(Fmi2Slave):": the project's base, BlockSlave, is a pythonfmu Fmi2Slave under that name.
from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave
from supercav_cosim.model.blocks.reference_block import ReferenceBlock


class ReferenceGenerator(Fmi2Slave):
    """The reference of the supercavitating vehicle's dive plane at each communication point."""

    description = ("Reference of the supercavitating vehicle's dive plane: depth z_d, pitch theta_d, body-z velocity "
                   "w_d and pitch rate q_d of a set-point, a step, a ramp or a sine in depth (the pitch of a depth "
                   "profile kinematically consistent at the forward speed V); no inputs")
    block = ReferenceBlock
