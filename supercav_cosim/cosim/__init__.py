"""The co-simulation layer: an FMI 2.0 and FMI 3.0 co-simulation master and the files other engines read.

``system`` (components and connections), ``fmi2_instance`` and ``fmi3_instance`` (an FMU instance of each
version, on fmpy's low-level API), ``status`` (FMI status codes, checked in one place), ``algorithm`` (wiring,
initialisation, Gauss-Seidel and Jacobi steps), ``observer`` (the recording rule), ``execution`` (a run:
``run_system``, its stepping loop in C, ``stepper`` and ``native/stepper.c``, or in Python; interrupts,
progress), ``checkpoint`` (a run's checkpoints), ``timegrid`` (communication points), ``trajectory`` (the recorded
table), ``ssp`` (SSP 1.0 archives and OSP configurations, written and read).  It imports nothing from ``model/``
or the application: it runs any FMUs, not only this project's.
"""
