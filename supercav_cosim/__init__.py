"""supercav-cosim: the supercavitating vehicle of "Adaptive Fault-Tolerant Control for Longitudinal Motion of
Supercavitating Vehicles", its actuator faults and its controllers, as a library and as FMI 2.0 and FMI 3.0
co-simulation FMUs.

Layers, each depending only on those below it (README.md, "Layout"; docs/MODEL.md cites the paper):

* the commands (this folder: ``build``, ``run``, ``campaign``, ``report``, ``tuning``, ``beyond``, ``trim``, and
  ``cli``, the console script) over the application's rooms: ``reports/``, ``campaigns/``, ``runs/``,
  ``analysis/``, ``loop/`` (the vehicle loop: its description, scenarios, both engines, its FMUs);
* ``cosim/``: a generic FMI 2.0 and 3.0 co-simulation master, its time grid and SSP/OSP files; knows no vehicle;
* ``fmi/``: a block made into an FMU (slave, variables table, modelDescriptions, build, native shim); knows no
  specific block;
* ``model/``: the equations, the control laws and the loop's blocks, standard library only; what each FMU carries.

This file is vendored into the FMUs, so it imports nothing.
"""
__version__ = "0.1.0"
