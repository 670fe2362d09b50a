"""supercav-cosim: the supercavitating vehicle of "Adaptive Fault-Tolerant Control for Longitudinal Motion of
Supercavitating Vehicles", its actuator faults and its controllers, as a library and as FMI 2.0 FMUs.

Layers, each depending only on those below it (docs/MODEL.md cites the paper and says how it is read):

* the application (this folder): the vehicle loop (``loop``), scenarios, results, metrics, the report and
  the command-line entry points ``build``, ``run``, ``report``;
* ``cosim/``: a generic FMI co-simulation master, its time grid and SSP/OSP files; knows no vehicle;
* ``fmi/``: a block made into an FMU (slave base, modelDescription, build, native shim); knows no vehicle;
* ``model/``: the equations and the loop's blocks, standard library only; what each FMU carries.

This file is vendored into the FMUs, so it imports nothing.
"""
__version__ = "0.1.0"
