"""A scenario's run: every one of its laws simulated, through either engine, with what each run ended in.

:func:`run_scenario` returns a :class:`ScenarioRun` (the trajectories, the outcomes, how it was run, the
checkpoints taken); nothing is written.  ``python -m supercav_cosim.run`` writes it
(:func:`~.result_files.write_results`), a campaign's runner writes its cases from it.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from ..cosim.checkpoint import Checkpoint, CheckpointError
from ..cosim.checkpoint import read_file as read_checkpoints
from ..cosim.trajectory import Trajectory
from ..loop.scenario import Scenario, ScenarioError, load_scenario
from ..loop.simulation import Diverged, simulate


@dataclass
class ScenarioRun:
    """Every law of ``scenario``, run: ``trajectories`` and ``outcomes`` by law (``{"outcome": "ok"}``, or
    ``"diverged"`` with ``diverged_at`` and ``reason`` for a vehicle that left the model's envelope: its trajectory
    ends there), how it was run (``settings``: engine, coupling, master, FMI version, wall time, as metrics.json
    records them) and, with ``checkpoint``, each law's checkpoint."""

    scenario: Scenario
    trajectories: dict[str, Trajectory]
    outcomes: dict[str, dict[str, Any]]
    settings: dict[str, Any]
    checkpoints: dict[str, Checkpoint] = field(default_factory=dict)

    def diverged(self) -> dict[str, dict[str, Any]]:
        """The outcomes of the laws whose vehicle left the model's envelope."""
        return {law: o for law, o in self.outcomes.items() if o["outcome"] == "diverged"}


def _resumed(resume: str | Path | None, laws: tuple[str, ...]) -> dict[str, Checkpoint]:
    """Each law's checkpoint from the file ``resume`` (none without one)."""
    if not resume:
        return {}
    resumed = read_checkpoints(resume)
    for law in laws:
        if law not in resumed:
            raise CheckpointError(f"{resume}: no checkpoint of law {law!r} in it (it has {sorted(resumed)})")
    return resumed


def run_scenario(path: str | Path, engine: str = "cosim", coupling: str | None = None,
                 overrides: list[str] | tuple[str, ...] = (), quiet: bool = True,
                 fmu_dir: str | Path | None = None, source: str | None = None, master: str = "c",
                 checkpoint: tuple[str | Path, float] | None = None, resume: str | Path | None = None,
                 fmi_version: int = 2) -> ScenarioRun:
    """Load a scenario and simulate every one of its laws.

    Parameters
    ----------
    path : str or Path
        The scenario file, or a shipped scenario's name.
    engine : {"cosim", "monolithic"}
        See :func:`~..loop.simulation.simulate`.
    coupling : {"gauss-seidel", "jacobi"}, optional
        The co-simulation's coupling (default: the scenario's).
    overrides : sequence of str
        ``key=value`` assignments (``--set``), see :func:`~..loop.scenario.load_scenario`.
    quiet : bool
        Print nothing but errors; otherwise a line per law and the co-simulation's progress on stderr.
    fmu_dir : str or Path, optional
        Where the FMUs are (default ``build/``, ``build/fmi3/`` for FMI 3.0).
    source : str, optional
        How results name the scenario (default: ``path`` as given, or the shipped name).
    master : {"c", "python"}
        The co-simulation's stepping loop.
    checkpoint : (path, time), optional
        Take a checkpoint of every law's co-simulation at ``time``, for the file ``path`` (which errors name);
        they are the result's ``checkpoints`` (``run --checkpoint`` writes them).
    resume : path, optional
        Start every law's co-simulation from its checkpoint in this file instead of from the start.
    fmi_version : {2, 3}
        Co-simulate the FMI 2.0 FMUs or the FMI 3.0 ones.

    Returns
    -------
    ScenarioRun
        The laws' trajectories and outcomes.  A law whose vehicle left the model's envelope is a result, not an
        error.

    Raises
    ------
    ScenarioError
        A bad scenario or override.
    CheckpointError
        A checkpoint that cannot be taken or resumed here (another scenario, other FMUs, not a checkpoint, a run
        that ended before the checkpoint's time).
    CosimError, BuildError
        The co-simulation failed.
    """
    scenario = load_scenario(path, overrides, source)
    if (checkpoint or resume) and engine != "cosim":
        raise ScenarioError(str(checkpoint[0] if checkpoint else resume), "--engine", engine,
                            "checkpoints are of co-simulations (--engine cosim)")
    if scenario.foreign and engine != "cosim":
        raise ScenarioError(scenario.source, "--engine", engine, f"a foreign controller "
                            f"({scenario.foreign.fmu.name}) runs in the co-simulation (--engine cosim)")
    resumed = _resumed(resume, scenario.runs)
    coupling = coupling or scenario.coupling
    taken: dict[str, Checkpoint] = {}
    trajectories, outcomes = {}, {}
    t0 = time.perf_counter()
    if scenario.foreign_note and not quiet:
        print(f"note: {scenario.foreign_note}", file=sys.stderr)
    for law in scenario.runs:
        if engine == "cosim" and not quiet:
            print(f"{scenario.name}: {law}, {coupling} co-simulation", file=sys.stderr)
        try:
            trajectories[law] = simulate(
                scenario, law, engine, coupling=coupling, fmu_dir=fmu_dir, progress=not quiet, master=master,
                checkpoint_at=checkpoint[1] if checkpoint else None, on_checkpoint=partial(taken.__setitem__, law),
                resume=resumed.get(law), fmi_version=fmi_version)
            outcomes[law] = {"outcome": "ok"}
        except CheckpointError as e:
            raise CheckpointError(f"{checkpoint[0] if checkpoint else resume}: {e}") from None
        except Diverged as d:
            trajectories[law] = d.trajectory
            outcomes[law] = {"outcome": "diverged", "diverged_at": d.time, "reason": d.reason}
    settings = {"engine": engine, "coupling": coupling if engine == "cosim" else None,
                "master": master if engine == "cosim" else None, "fmi": fmi_version if engine == "cosim" else None,
                "wall_time_s": round(time.perf_counter() - t0, 3)}
    if checkpoint and set(taken) != set(scenario.runs):
        missing = sorted(set(scenario.runs) - set(taken))
        raise CheckpointError(f"{checkpoint[0]}: no checkpoint taken for {missing}: the run ended before "
                              f"t = {checkpoint[1]!r}")
    return ScenarioRun(scenario, trajectories, outcomes, settings, taken)
