"""supercav-cosim: the supercavitating vehicle of "Adaptive Fault-Tolerant Control for Longitudinal Motion of
Supercavitating Vehicles", its actuator faults and its controllers, as a library and as FMI 2.0 FMUs.

Physics and control: vehicle (Table 1), plant (Eqs 1-15), nominal (16-17), control (23, 25, 31, 32),
faults (18, 41, 42), reference (43).  Engines: monolithic (in-process) and master (FMI co-simulation).
This package's modules used inside the FMUs depend on the standard library only.
"""
__version__ = "0.1.0"
