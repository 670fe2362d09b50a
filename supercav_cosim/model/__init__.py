"""The model layer: the paper's equations and the loop's blocks, standard library only.

``vehicle`` (Table 1, Eqs 2, 11, 12), ``plant`` (1)-(15), ``nominal`` (16)-(17), ``control`` (23), (25), (31),
(32), ``faults`` (18), (41), (42), ``reference`` (43), ``sensors`` (sensor faults, beyond the paper);
``parameters`` declares every parameter once, ``specs`` the declaration types, ``blocks`` the plant, sensor
block, controller and actuator block behind one interface.
This folder, copied whole, is what each FMU carries (``supercav_cosim/fmi/packaging.py``); nothing here imports
anything outside it but the standard library.
"""
