"""FMU slave: the supercavitating vehicle's full nonlinear dive-plane model, Eqs (1)-(15)."""
# pythonfmu (an FMI 2.0 exporter; the FMI 3.0 FMU wraps the same slave: fmi/native/fmi3_functions.c) finds the slave
# by the literal "class X(Fmi2Slave):": the project's base, BlockSlave, is a pythonfmu Fmi2Slave under that name.
from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave
from supercav_cosim.model.blocks.plant_block import PlantBlock


class SupercavitatingVehicle(Fmi2Slave):
    """Plant: inputs delta_f, delta_c (held over each step); outputs the state and diagnostics."""

    description = ("Supercavitating vehicle, full nonlinear dive-plane model (Eqs 1-15 of 'Adaptive Fault-Tolerant "
                   "Control for Longitudinal Motion of Supercavitating Vehicles'), RK4 over each step")
    block = PlantBlock
