"""The model layer: the paper's equations, the loop's blocks and the control laws, standard library only.

``vehicle`` (Table 1, Eqs 2, 11, 12), ``plant`` (1)-(15), ``nominal`` (16)-(17), ``reference`` (43),
``windows`` (the fault windows), ``actuators`` (18), (41), (42), ``sensors`` (sensor faults, beyond the paper),
``level_flight`` (trims with a locked actuator), ``linalg`` (the LQR design); ``laws/`` the control laws, one
file each behind one interface ((23), (25), (31), (32) and the laws beyond the paper); ``blocks/`` the plant,
sensor block, controller and actuator block behind one interface; ``parameters`` declares every parameter once,
``specs`` the declaration types.  This folder, copied whole, is what each FMU carries
(``supercav_cosim/fmi/packaging.py``); nothing here imports anything outside it but the standard library.
"""
