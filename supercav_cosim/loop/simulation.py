"""The vehicle loop of :data:`~.description.LOOP`, run by either engine through :func:`simulate`.

* ``monolithic``: the blocks of ``model/`` in this process, no FMI (:mod:`.monolithic`).
* ``cosim``: the FMUs driven by the co-simulation master (:mod:`..cosim.execution`), wired by
  :func:`loop_system` from the same description; the FMUs are built first when they are missing or older
  than their sources.  Its Gauss-Seidel order is the monolithic engine's, and gives the same numbers.

Both return a :class:`~..cosim.trajectory.Trajectory` with the columns :data:`COLUMNS`, under one recording rule
(:mod:`..cosim.observer`).
"""
from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from ..cosim.execution import run_system
from ..cosim.system import Component, StepFailed, System
from ..cosim.trajectory import Trajectory
from .description import LOOP, LoopDescription
from .fmus import build_fmus, fmu_folder, fmus_are_current
from .foreign import OUTPUT_SIGNALS
from .monolithic import Diverged, simulate_monolithic
from .scenario import Scenario

ENGINES = ("cosim", "monolithic")
#: result columns: time, then every output of every component of the loop, in stepping order
COLUMNS: list[str] = LOOP.columns()


def loop_system(scenario: Scenario, law: str, fmu_dir: str | Path, loop: LoopDescription = LOOP) -> System:
    """The loop of ``scenario`` with control law ``law``, as a co-simulation system.

    FMUs come from ``fmu_dir`` unless the scenario's ``[fmus]`` table names others.
    """
    params = scenario.component_parameters(law)
    comps = [Component(c.name, Path(scenario.fmus.get(c.name, Path(fmu_dir) / f"{c.model}.fmu")), params[c.name])
             for c in loop.components]
    return System(comps, list(loop.connections))


def _foreign_columns(traj: Trajectory, scenario: Scenario) -> Trajectory:
    """A foreign controller's trajectory with the loop's usual command columns (``controller.delta_f_cmd``,
    ``controller.delta_c_cmd``) beside its own outputs, when its commands have other names."""
    extra = [(f"controller.{ours}", f"controller.{theirs}") for ours, theirs in scenario.foreign.mapping.items()
             if ours in OUTPUT_SIGNALS and f"controller.{ours}" not in traj.columns]
    if not extra:
        return traj
    data = np.column_stack([traj.data] + [traj[theirs] for _, theirs in extra])
    return Trajectory(traj.columns + [ours for ours, _ in extra], data)


def simulate(scenario: Scenario, law: str, engine: str = "cosim", coupling: str | None = None,
             fmu_dir: str | Path | None = None, progress: bool = False, stats: dict | None = None,
             loop: LoopDescription = LOOP, master: str = "c", checkpoint_at: float | None = None,
             on_checkpoint=None, resume=None, fmi_version: int = 2) -> Trajectory:
    """Run the closed loop of ``scenario`` with control law ``law`` through ``engine``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`~.scenario.load_scenario`).
    law : str
        One of the scenario's runs (``Scenario.runs``): a law (``"ftc"``, ``"backstepping"``,
        ``"ftc_constrained"``, ``"ftc_active"``), or with a foreign controller (:mod:`.foreign`) its model name: its
        loop (``Scenario.loop``, the reference block first) is run, by the co-simulation only.
    engine : {"cosim", "monolithic"}
        The FMUs through the co-simulation master, or the blocks in this process.
    coupling : {"gauss-seidel", "jacobi"}, optional
        The co-simulation's coupling order (default: the scenario's); ignored by the monolithic engine.
    fmu_dir : str or Path, optional
        Where the FMUs are (default ``build/``, ``build/fmi3/`` for FMI 3.0); built there first when missing or
        stale.
    progress : bool
        Report progress (and FMU builds) on stderr.
    stats : dict, optional
        Filled by the co-simulation master (see :func:`~..cosim.execution.run_system`).
    loop : LoopDescription, optional
        The loop to run (default :data:`~.description.LOOP`; ``LOOP.without("sensors")`` is the loop
        without its sensor block).
    master : {"c", "python"}
        The co-simulation master's stepping loop (:func:`~..cosim.execution.run_system`); the same bytes either way.
    checkpoint_at, on_checkpoint, resume
        Take a checkpoint of the co-simulation, or resume from one (:func:`~..cosim.execution.run_system`).
    fmi_version : {2, 3}
        Co-simulate the FMI 2.0 FMUs or the FMI 3.0 ones (the same blocks; the same bytes).

    Returns
    -------
    Trajectory
        ``time`` and the loop's columns (:data:`COLUMNS`), one row per communication point.

    Raises
    ------
    Diverged
        The vehicle left the model's envelope; it carries the trajectory up to then.
    ValueError
        An unknown engine or a law that is not one of the scenario's.
    supercav_cosim.cosim.system.CosimError
        The co-simulation could not be set up or an FMU failed.
    supercav_cosim.fmi.packaging.BuildError
        Stale FMUs could not be rebuilt.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r} (expected one of {ENGINES})")
    if law not in scenario.runs:
        raise ValueError(f"law {law!r} is not one of the scenario's laws {list(scenario.runs)}")
    if scenario.foreign:
        if engine != "cosim":
            raise ValueError(f"a foreign controller ({scenario.foreign.fmu.name}) runs in the co-simulation "
                             "(engine 'cosim'), not in the monolithic engine")
        loop = scenario.loop
    if engine == "monolithic":
        if checkpoint_at is not None or resume is not None:
            raise ValueError("checkpoints are of co-simulations (engine 'cosim')")
        return simulate_monolithic(scenario, law, loop)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else fmu_folder(fmi_version)
    if not fmus_are_current(fmu_dir, fmi_version=fmi_version):
        build_fmus(fmu_dir, quiet=not progress, fmi_version=fmi_version)
    finish = partial(_foreign_columns, scenario=scenario) if scenario.foreign else (lambda traj: traj)
    try:
        return finish(run_system(loop_system(scenario, law, fmu_dir, loop), scenario.start, scenario.stop,
                                 scenario.step, scenario.event_times(), coupling or scenario.coupling,
                                 record=loop.columns()[1:], progress=progress, stats=stats, master=master,
                                 checkpoint_at=checkpoint_at, on_checkpoint=on_checkpoint, resume=resume))
    except StepFailed as e:
        # the plant asks to terminate when the vehicle leaves the model's envelope (fmi/slave.py): fmi2DoStep
        # returns fmi2Discard with fmi2Terminated (FMI 3.0: terminateSimulation), its time and its reason
        if e.terminated_at is not None and e.component == "plant":
            raise Diverged(finish(e.partial), e.terminated_at, e.reason or "") from None
        raise
