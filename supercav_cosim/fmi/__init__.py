"""The FMI layer: a block of ``model/`` made into an FMI 2.0 or FMI 3.0 co-simulation FMU.

``slave`` (the pythonfmu base slave, which runs inside the FMUs), ``model_description`` (FMI 2.0's
modelDescription.xml completed from the block's declarations), ``model_description3`` (FMI 3.0's, from the
same), ``build`` (one FMU from one slave), ``native/`` (the FMU's binary: the runtime ``fmu_shim.c`` in front of
pythonfmu's export library, with the function table of its version, ``fmi2_functions.c`` or
``fmi3_functions.c``).  Nothing here names a specific block: the slaves
in ``fmu_src/`` do.  This file is vendored into the FMUs, so it imports nothing.
"""
