"""The loop's blocks, one file each behind one interface (``block``): the plant (``plant_block``), the sensor block
(``sensor_block``), the controller (``controller_block``, which holds a control law of ``model/laws/``) and the
actuator block (``actuator_block``).  The FMUs' slaves (``fmu_src/``), the monolithic engine and the scenario
loader all see a block through that interface."""
