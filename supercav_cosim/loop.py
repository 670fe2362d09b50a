"""The vehicle loop: plant -> controller -> actuator block -> plant, run by either engine through :func:`simulate`.

* ``monolithic``: the three blocks of ``model/`` in this process, no FMI.  At each communication point t_k
  (fixed step h, with every fault onset/end on the grid) the controller samples the plant state and the
  reference and computes u_k (zero-order hold), the actuator block applies saturation and faults to u_k,
  giving tau_k, and the plant integrates from t_k to t_k+1 with tau_k held (rho_hat is integrated too).
* ``cosim``: the three FMUs driven by the co-simulation master (:mod:`.cosim.master`), wired by
  :func:`loop_system`; the FMUs are built first when they are missing or older than their sources.
  Its Gauss-Seidel order (controller, faults, plant) is the monolithic engine's zero-order hold, and gives
  the same numbers.

Both return a :class:`~.cosim.trajectory.Trajectory` with the columns :data:`COLUMNS`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import re

from .cosim.master import run_system
from .cosim.system import Component, Connection, StepFailed, System
from .cosim.timegrid import communication_points
from .cosim.trajectory import Trajectory
from .fmus import build_fmus, fmus_are_current
from .model.blocks import ControllerBlock, FaultBlock, PlantBlock
from .model.specs import EnvelopeError
from .project import BUILD_DIR
from .scenario import Scenario

ENGINES = ("cosim", "monolithic")
#: the loop's components: instance name -> (block, model identifier of its FMU), in Gauss-Seidel order
COMPONENTS = {"controller": (ControllerBlock, "AdaptiveFTCController"),
              "faults": (FaultBlock, "ActuatorFaultInjector"),
              "plant": (PlantBlock, "SupercavitatingVehicle")}
#: plant -> controller -> faults -> plant, by connector name
CONNECTIONS = [Connection.parse(c) for c in (
    "plant.z -> controller.z", "plant.theta -> controller.theta", "plant.w -> controller.w",
    "plant.q -> controller.q",
    "controller.delta_f_cmd -> faults.delta_f_cmd", "controller.delta_c_cmd -> faults.delta_c_cmd",
    "faults.delta_f -> plant.delta_f", "faults.delta_c -> plant.delta_c",
)]
#: result columns: time, then every output of the plant, the controller and the actuator block
COLUMNS: list[str] = ["time"] + [f"{name}.{s.name}" for name in ("plant", "controller", "faults")
                                 for s in COMPONENTS[name][0].OUTPUTS]


class Diverged(Exception):
    """The vehicle left the model's envelope (docs/MODEL.md, "Envelope"): an outcome of the run, not a failure.

    ``trajectory`` holds the rows up to the last communication point before it; ``time`` (s) is when it left,
    ``reason`` says how (variable, value, limit).
    """

    def __init__(self, trajectory: Trajectory, time: float, reason: str):
        super().__init__(f"diverged at t = {time:.6g} s: {reason}")
        self.trajectory, self.time, self.reason = trajectory, time, reason


#: how the plant FMU reports it (model/specs.py EnvelopeError's message, logged by fmi/slave.py)
_ENVELOPE_MESSAGE = re.compile(r"left the model's envelope at t = (\S+) s: (.*)")


def loop_system(scenario: Scenario, law: str, fmu_dir: str | Path) -> System:
    """The plant/controller/faults loop of ``scenario`` with control law ``law``, as a co-simulation system.

    FMUs come from ``fmu_dir`` unless the scenario's ``[fmus]`` table names others.
    """
    params = scenario.component_parameters(law)
    comps = [Component(name, Path(scenario.fmus.get(name, Path(fmu_dir) / f"{model}.fmu")), params[name])
             for name, (_, model) in COMPONENTS.items()]
    return System(comps, CONNECTIONS)


def simulate(scenario: Scenario, law: str, engine: str = "cosim", coupling: str | None = None,
             fmu_dir: str | Path | None = None, progress: bool = False, stats: dict | None = None) -> Trajectory:
    """Run the closed loop of ``scenario`` with control law ``law`` through ``engine``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`~.scenario.load_scenario`).
    law : str
        One of the scenario's laws: ``"ftc"``, ``"backstepping"`` or ``"ftc_constrained"``.
    engine : {"cosim", "monolithic"}
        The FMUs through the co-simulation master, or the blocks in this process.
    coupling : {"gauss-seidel", "jacobi"}, optional
        The co-simulation's coupling order (default: the scenario's); ignored by the monolithic engine.
    fmu_dir : str or Path, optional
        Where the FMUs are (default ``build/``); built there first when missing or stale.
    progress : bool
        Report progress (and FMU builds) on stderr.
    stats : dict, optional
        Filled by the co-simulation master (see :func:`~.cosim.master.run_system`).

    Returns
    -------
    Trajectory
        ``time`` and :data:`COLUMNS`, one row per communication point.

    Raises
    ------
    Diverged
        The vehicle left the model's envelope; it carries the trajectory up to then.
    ValueError
        An unknown engine or a law that is not one of the scenario's.
    supercav_cosim.cosim.system.CosimError
        The co-simulation could not be set up or an FMU failed.
    supercav_cosim.fmi.build.BuildError
        Stale FMUs could not be rebuilt.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r} (expected one of {ENGINES})")
    if law not in scenario.laws:
        raise ValueError(f"law {law!r} is not one of the scenario's laws {list(scenario.laws)}")
    if engine == "monolithic":
        return simulate_monolithic(scenario, law)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else BUILD_DIR
    if not fmus_are_current(fmu_dir):
        build_fmus(fmu_dir, quiet=not progress)
    try:
        return run_system(loop_system(scenario, law, fmu_dir), scenario.start, scenario.stop, scenario.step,
                          scenario.event_times(), coupling or scenario.coupling, record=COLUMNS[1:],
                          progress=progress, stats=stats)
    except StepFailed as e:
        for message in e.messages:
            found = _ENVELOPE_MESSAGE.search(message)
            if found and e.component == "plant":
                raise Diverged(e.partial, float(found.group(1)), found.group(2)) from None
        raise


def simulate_monolithic(scenario: Scenario, law: str) -> Trajectory:
    """The loop in this process: each block's ``outputs`` then ``advance``, in Gauss-Seidel order."""
    start = scenario.start
    grid = communication_points(start, scenario.stop, scenario.step, scenario.event_times())
    plant = PlantBlock(scenario.plant, start)
    controller = ControllerBlock(scenario.controller(law), start)
    faults = FaultBlock(scenario.faults, start)
    no_external_reference = (0.0,) * (len(ControllerBlock.INPUTS) - 4)
    data = np.empty((len(grid), len(COLUMNS)))
    c_out = f_out = p_in = ()
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        # the controller's inputs z, theta, w, q are the plant's first outputs, its state (no feedthrough)
        c_in = plant.x + no_external_reference
        c_out = controller.outputs(c_in, t)
        controller.advance(c_in, t, h)
        f_in = c_out[:2]
        f_out = faults.outputs(f_in, t)
        faults.advance(f_in, t, h)
        p_in = f_out[:2]
        data[k] = (t,) + plant.outputs(p_in, t) + c_out + f_out
        try:
            plant.advance(p_in, t, h)
        except EnvelopeError as e:
            raise Diverged(Trajectory(list(COLUMNS), data[:k + 1].copy()), e.time, e.reason) from None
    # final point: the new state; the controller and the actuator block hold the last step's values
    data[-1] = (grid[-1],) + plant.outputs(p_in, grid[-1]) + c_out + f_out
    return Trajectory(list(COLUMNS), data)
