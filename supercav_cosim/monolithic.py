"""The monolithic (in-process, no FMI) closed loop: the reference the co-simulation must reproduce.

At each communication point t_k (fixed step h, with every fault onset/end on the grid):
1. the controller samples the plant state x_k and the reference, computes u_k (zero-order hold);
2. the actuator block applies saturation and faults to u_k, giving tau_k;
3. the plant integrates from t_k to t_k+1 with tau_k held; the adaptive state rho_hat is integrated too.
This is exactly the Gauss-Seidel order (controller, faults, plant) of the co-simulation master.
"""
from __future__ import annotations

import numpy as np

from .control import adaptive_gain, controller_output_values
from .faults import ActuatorState, fault_output_values
from .plant import plant_output_values, rk4_step
from .results import COLUMNS, Trajectory
from .scenario import Scenario
from .timegrid import communication_points


def simulate(scenario: Scenario, law: str) -> Trajectory:
    """Run the closed loop of ``scenario`` with control law ``law`` ('ftc' or 'backstepping')."""
    plant = scenario.plant
    ctrl = scenario.controller(law)
    faults = scenario.faults
    vehicle, planing, substeps = plant.vehicle, plant.planing_model, plant.substeps
    start = scenario.start
    grid = communication_points(start, scenario.stop, scenario.step, scenario.event_times())
    data = np.empty((len(grid), len(COLUMNS)))

    x = tuple(plant.initial)
    rho_hat = ctrl.gains.rho_hat0
    fstates = (ActuatorState(), ActuatorState())
    row = ()
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        ref = ctrl.reference_at(t)
        sample = ctrl.sample(x, ref, rho_hat)
        c_out = controller_output_values(sample, rho_hat, adaptive_gain(t, ctrl.gains, start), ref)
        (fin, cav), fstates = faults.output(sample.u, t, fstates)
        f_out = fault_output_values(fin, cav)
        row = (t,) + plant_output_values(x, fin.tau, cav.tau, plant) + c_out + f_out
        data[k] = row
        rho_hat = ctrl.advance(rho_hat, sample, t, h, start)
        x = rk4_step(x, fin.tau, cav.tau, h, substeps, vehicle, planing)
    # Final point: the new state; controller and faults hold the last step's values.
    p_out = plant_output_values(x, fin.tau, cav.tau, plant)
    data[-1] = (grid[-1],) + p_out + row[1 + len(p_out):]
    return Trajectory(list(COLUMNS), data)
