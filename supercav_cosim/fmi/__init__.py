"""The FMI layer: a block of ``model/`` made into an FMI 2.0 co-simulation FMU.

``slave`` (the pythonfmu base slave, which runs inside the FMUs), ``model_description`` (modelDescription.xml
completed from the block's declarations), ``build`` (one FMU from one slave), ``native/fmu_shim.c`` (the FMU's
binary: the loader in front of pythonfmu's export library).  Nothing here names a specific block: the slaves
in ``fmu_src/`` do.  This file is vendored into the FMUs, so it imports nothing.
"""
