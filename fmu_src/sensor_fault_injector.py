"""FMU slave: the sensor block between vehicle and controller: bias, drift, noise, freeze and scale faults of the
measured z, theta, w, q (beyond the paper, supercav_cosim/model/sensors.py)."""
# pythonfmu (an FMI 2.0 exporter; the FMI 3.0 FMU wraps the same slave: fmi/native/fmi3_functions.c) finds the slave
# by the literal "class X(Fmi2Slave):": the project's base, BlockSlave, is a pythonfmu Fmi2Slave under that name.
from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave
from supercav_cosim.model.blocks.sensor_block import SensorBlock


class SensorFaultInjector(Fmi2Slave):
    """Sampled sensor block: at the start of each step it reads the vehicle's true z, theta, w, q, applies each
    signal's faults and holds the measured values over the step."""

    description = ("Sensor faults of the supercavitating vehicle's measured depth, pitch, heave velocity and pitch "
                   "rate: scale, bias, drift, reproducible Gaussian noise and freeze, each per signal with its own "
                   "onset and end (beyond the paper); zero-order hold over each step")
    block = SensorBlock
