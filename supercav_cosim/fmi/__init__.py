"""The FMI layer: a block of ``model/`` made into an FMI 2.0 or FMI 3.0 co-simulation FMU.

``slave`` (the pythonfmu slave, which runs inside the FMUs of both versions), with ``slave_states`` (its FMU
states, checked whole) and ``state_machine`` (its modes and FMI 2.0's table of legal calls); ``variables`` (one
table of a block's FMU variables, from its declarations), which renders ``fmi2_description`` and
``fmi3_description`` (the modelDescription.xml of each version) and the native shim's ``variables.tsv``;
``packaging`` (one FMU from one slave), ``runtime`` (the interpreter an FMU runs on: bundled into it or the
system's), ``errors``; ``native/`` (the FMU's binary: the shim, ``shim_*.c``, in front of pythonfmu's export
library, with the function table of its version, ``fmi2_functions.c`` or ``fmi3_*.c``).  Nothing here names a
specific block: the slaves in ``fmu_src/`` do.  This file is vendored into the FMUs, so it imports nothing.
"""
