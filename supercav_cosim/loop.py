"""The vehicle loop of :data:`~.loop_description.LOOP`, run by either engine through :func:`simulate`.

* ``monolithic``: the blocks of ``model/`` in this process, no FMI, walked in the loop's Gauss-Seidel order
  along its connections.  At each communication point t_k (fixed step h, with every fault onset/end on the
  grid) each block reads its inputs from the latest outputs of its sources: the sensor block samples the
  plant's state, the controller computes u_k from the measured state and the reference (zero-order hold),
  the actuator block applies saturation and faults to u_k, giving tau_k, and the plant integrates from t_k to
  t_k+1 with tau_k held (rho_hat is integrated too).
* ``cosim``: the FMUs driven by the co-simulation master (:mod:`.cosim.master`), wired by
  :func:`loop_system` from the same description; the FMUs are built first when they are missing or older
  than their sources.  Its Gauss-Seidel order is the monolithic engine's, and gives the same numbers.

Both return a :class:`~.cosim.trajectory.Trajectory` with the columns :data:`COLUMNS`.
"""
from __future__ import annotations

from operator import itemgetter
from pathlib import Path

import numpy as np

from .cosim.master import run_system
from .cosim.system import Component, StepFailed, System
from .cosim.timegrid import communication_points
from .cosim.trajectory import Trajectory
from .loop_description import LOOP, LoopDescription
from .loop_fmus import build_fmus, fmu_folder, fmus_are_current
from .model.specs import EnvelopeError
from .scenario import Scenario

ENGINES = ("cosim", "monolithic")
#: result columns: time, then every output of every component of the loop, in stepping order
COLUMNS: list[str] = LOOP.columns()


class Diverged(Exception):
    """The vehicle left the model's envelope (docs/MODEL.md, "Envelope"): an outcome of the run, not a failure.

    ``trajectory`` holds the rows up to the last communication point before it; ``time`` (s) is when it left,
    ``reason`` says how (variable, value, limit).
    """

    def __init__(self, trajectory: Trajectory, time: float, reason: str):
        super().__init__(f"diverged at t = {time:.6g} s: {reason}")
        self.trajectory, self.time, self.reason = trajectory, time, reason


def loop_system(scenario: Scenario, law: str, fmu_dir: str | Path, loop: LoopDescription = LOOP) -> System:
    """The loop of ``scenario`` with control law ``law``, as a co-simulation system.

    FMUs come from ``fmu_dir`` unless the scenario's ``[fmus]`` table names others.
    """
    params = scenario.component_parameters(law)
    comps = [Component(c.name, Path(scenario.fmus.get(c.name, Path(fmu_dir) / f"{c.model}.fmu")), params[c.name])
             for c in loop.components]
    return System(comps, list(loop.connections))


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
        One of the scenario's laws: ``"ftc"``, ``"backstepping"`` or ``"ftc_constrained"``.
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
        Filled by the co-simulation master (see :func:`~.cosim.master.run_system`).
    loop : LoopDescription, optional
        The loop to run (default :data:`~.loop_description.LOOP`; ``LOOP.without("sensors")`` is the loop
        without its sensor block).
    master : {"c", "python"}
        The co-simulation master's stepping loop (:func:`~.cosim.master.run_system`); the same bytes either way.
    checkpoint_at, on_checkpoint, resume
        Take a checkpoint of the co-simulation, or resume from one (:func:`~.cosim.master.run_system`).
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
    if law not in scenario.laws:
        raise ValueError(f"law {law!r} is not one of the scenario's laws {list(scenario.laws)}")
    if engine == "monolithic":
        if checkpoint_at is not None or resume is not None:
            raise ValueError("checkpoints are of co-simulations (engine 'cosim')")
        return simulate_monolithic(scenario, law, loop)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else fmu_folder(fmi_version)
    if not fmus_are_current(fmu_dir, fmi_version=fmi_version):
        build_fmus(fmu_dir, quiet=not progress, fmi_version=fmi_version)
    try:
        return run_system(loop_system(scenario, law, fmu_dir, loop), scenario.start, scenario.stop, scenario.step,
                          scenario.event_times(), coupling or scenario.coupling, record=loop.columns()[1:],
                          progress=progress, stats=stats, master=master, checkpoint_at=checkpoint_at,
                          on_checkpoint=on_checkpoint, resume=resume)
    except StepFailed as e:
        # the plant asks to terminate when the vehicle leaves the model's envelope (fmi/slave.py): fmi2DoStep
        # returns fmi2Discard with fmi2Terminated (FMI 3.0: terminateSimulation), its time and its reason
        if e.terminated_at is not None and e.component == "plant":
            raise Diverged(e.partial, e.terminated_at, e.reason or "") from None
        raise


def simulate_monolithic(scenario: Scenario, law: str, loop: LoopDescription = LOOP) -> Trajectory:
    """The loop in this process: in stepping order, each block reads its inputs from the latest outputs of
    its sources (unconnected inputs at their start values), then ``outputs`` and ``advance``.

    The sampling rules are the master's (:mod:`.cosim.master`): a sampled block's outputs are its sample at
    t_k, held over the step; a continuous block's row at t_k is its outputs with its new inputs, and what the
    blocks after it read are its outputs after the step, at t_k+1 with those inputs.
    """
    start = scenario.start
    grid = communication_points(start, scenario.stop, scenario.step, scenario.event_times())
    blocks = [c.block(c.block.configure(scenario.parameters(c.name, law)), start) for c in loop.components]
    # every output of every block, then the start values of the unconnected inputs, in one flat list; each
    # block's inputs are picked out of it by index
    offsets, n = [], 0
    for c in loop.components:
        offsets.append(n)
        n += len(c.block.OUTPUTS)
    values = [s.start for c in loop.components for s in c.block.OUTPUTS]
    where = {(c.name, s.name): offsets[i] + j for i, c in enumerate(loop.components)
             for j, s in enumerate(c.block.OUTPUTS)}
    sources = loop.sources()
    pickers = []
    for c in loop.components:
        fed = {inp: (src, out) for inp, src, out in sources[c.name]}
        index = []
        for s in c.block.INPUTS:
            if s.name in fed:
                index.append(where[fed[s.name]])
            else:
                index.append(len(values))
                values.append(s.start)
        pickers.append(itemgetter(*index) if len(index) > 1 else (lambda v, i=index[0]: (v[i],)))
    spans = [slice(offsets[i], offsets[i] + len(c.block.OUTPUTS)) for i, c in enumerate(loop.components)]
    steps = list(zip(blocks, pickers, spans, [c.block.SAMPLED for c in loop.components]))
    # initialisation: the outputs at the start, passed along the connections once per block (as the master
    # does), so that every block sees its sources' initial outputs
    for _ in blocks:
        for block, pick, span, _sampled in steps:
            values[span] = block.outputs(pick(values), start)
    record = [tuple(values[span]) for span in spans]   # each block's row values, as last recorded
    data = np.empty((len(grid), 1 + n))
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        for i, (block, pick, span, sampled) in enumerate(steps):
            inputs = pick(values)
            out = block.outputs(inputs, t)
            record[i] = out
            try:
                block.advance(inputs, t, h)
            except EnvelopeError as e:
                data[k] = (t,) + sum(record, ())
                raise Diverged(Trajectory(loop.columns(), data[:k + 1].copy()), e.time, e.reason) from None
            values[span] = out if sampled else block.outputs(inputs, t + h)
        data[k] = (t,) + sum(record, ())
    # final point: continuous blocks at the new time with the last step's inputs; sampled blocks hold the last
    # step's values
    data[-1] = (grid[-1],) + sum((tuple(values[span]) if not sampled else record[i]
                                  for i, (_, _, span, sampled) in enumerate(steps)), ())
    return Trajectory(loop.columns(), data)
