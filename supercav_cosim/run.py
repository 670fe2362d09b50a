"""Command line: run scenarios and write results.

    python -m supercav_cosim.run SCENARIO [SCENARIO ...] --out DIR
        [--engine cosim|monolithic] [--coupling gauss-seidel|jacobi] [--master c|python] [--set key=value ...]
        [--checkpoint FILE --checkpoint-at T | --resume FILE] [--quiet]
    python -m supercav_cosim.run --list

A SCENARIO is a file or the name of a shipped scenario (``--list`` shows them, with the campaigns).
Writes DIR/<scenario stem>/<law>.csv for each law and DIR/<scenario stem>/metrics.json.
Exit status: 0 on success; 3 when a vehicle left the model's envelope in some run (everything is written, a
line per such run on stderr, metrics.json says "outcome": "diverged"); 2 for a bad scenario or option (one line
on stderr, no traceback); 1 when a simulation fails.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from functools import partial
from pathlib import Path

from .catalog import listing
from .cosim.checkpoint import CheckpointError
from .cosim.checkpoint import read_file as read_checkpoints
from .cosim.checkpoint import write_file as write_checkpoints
from .cosim.master import MASTERS
from .cosim.system import CosimError
from .fmi.packaging import FMI_VERSIONS, BuildError
from .loop import ENGINES, Diverged, simulate
from .project import RESULTS_DIR
from .results import write_results
from .scenario import COUPLINGS, ScenarioError, load_scenario

EXIT_DIVERGED = 3


def _parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="scenario file(s), or the names of shipped scenarios (--list)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and campaigns, and exit")
    p.add_argument("--out", default=str(RESULTS_DIR), metavar="DIR", help="results folder (default: ./results)")
    p.add_argument("--engine", choices=ENGINES, default="cosim",
                   help="cosim: the loop's FMUs driven by the fmpy master (default; builds the FMUs in build/ when "
                        "they are missing or older than their sources); monolithic: the in-process library loop")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="where the FMUs are (default: ./build; ./build/fmi3 with --fmi 3)")
    p.add_argument("--coupling", choices=COUPLINGS, default=None,
                   help="co-simulation coupling order (default: the scenario's, else gauss-seidel)")
    p.add_argument("--master", choices=MASTERS, default="c",
                   help="the co-simulation's stepping loop: in C (default) or in Python (the reference); the same "
                        "results to the bit")
    p.add_argument("--checkpoint", metavar="FILE", help="with --checkpoint-at T: write FILE, a checkpoint of every "
                   "law's co-simulation at the first communication point at or after T s (the run goes on)")
    p.add_argument("--checkpoint-at", type=float, metavar="T", help="the time of --checkpoint, s")
    p.add_argument("--resume", metavar="FILE", help="go on from the checkpoint FILE (written by --checkpoint for "
                   "the same scenario, overrides and FMUs): the same results as the uninterrupted run")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set plant.sigma=0.031 (repeatable)")
    p.add_argument("--plot", action="store_true", help="also write DIR/<scenario>/<scenario>.png: the states "
                   "against their references, the deflections and rho_hat of every law, the fault onset marked")
    p.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2,
                   help="co-simulate the FMI 2.0 FMUs (default) or the FMI 3.0 ones (built into ./build/fmi3 "
                        "unless --fmu-dir says otherwise): the same blocks and the same results")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def run_scenario(path: str | Path, out: str | Path, engine: str = "cosim", coupling: str | None = None,
                 overrides: list[str] | tuple[str, ...] = (), quiet: bool = True,
                 fmu_dir: str | Path | None = None, plot: bool = False, source: str | None = None,
                 master: str = "c", csv: bool = True, checkpoint: tuple[str | Path, float] | None = None,
                 resume: str | Path | None = None, fmi_version: int = 2) -> Path:
    """Load a scenario, simulate every one of its laws and write the results.

    Parameters
    ----------
    path : str or Path
        The scenario file, or a shipped scenario's name.
    out : str or Path
        The results folder: ``out/<scenario>/<law>.csv`` and ``metrics.json`` are written there, atomically.
    engine : {"cosim", "monolithic"}
        See :func:`~.loop.simulate`.
    coupling : {"gauss-seidel", "jacobi"}, optional
        The co-simulation's coupling (default: the scenario's).
    overrides : sequence of str
        ``key=value`` assignments (``--set``), see :func:`~.scenario.load_scenario`.
    quiet : bool
        Print nothing but errors.
    fmu_dir : str or Path, optional
        Where the FMUs are (default ``build/``, ``build/fmi3/`` for FMI 3.0).
    plot : bool
        Also write ``<scenario>.png`` (report.scenario_figure) into the result folder.
    source : str, optional
        How metrics.json names the scenario (default: ``path`` as given, or the shipped name).
    master : {"c", "python"}
        The co-simulation's stepping loop (:func:`~.loop.simulate`).
    csv : bool
        Write each law's trajectory as ``<law>.csv`` (a campaign that keeps no trajectories does not).
    checkpoint : (path, time), optional
        Also write a checkpoint of every law's co-simulation at ``time`` to ``path``
        (:mod:`~.cosim.checkpoint`), once every law has run.
    resume : path, optional
        Start every law's co-simulation from its checkpoint in this file instead of from the start.
    fmi_version : {2, 3}
        Co-simulate the FMI 2.0 FMUs or the FMI 3.0 ones (:func:`~.loop.simulate`).

    Returns
    -------
    Path
        The result folder ``out/<scenario>``.  A law whose vehicle left the model's envelope is a result: its
        CSV ends there and metrics.json says ``"outcome": "diverged"``, when and why.

    Raises
    ------
    ScenarioError
        A bad scenario or override; nothing is written.
    CheckpointError
        A checkpoint that cannot be resumed here (another scenario, other FMUs, not a checkpoint); nothing is
        written.
    CosimError, BuildError
        The co-simulation failed; nothing is written.
    """
    scenario = load_scenario(path, overrides, source)
    if (checkpoint or resume) and engine != "cosim":
        raise ScenarioError(str(checkpoint[0] if checkpoint else resume), "--engine", engine,
                            "checkpoints are of co-simulations (--engine cosim)")
    taken, resumed = {}, read_checkpoints(resume) if resume else {}
    for law in scenario.laws if resume else ():
        if law not in resumed:
            raise CheckpointError(f"{resume}: no checkpoint of law {law!r} in it (it has {sorted(resumed)})")
    coupling = coupling or scenario.coupling
    trajectories, outcomes = {}, {}
    t0 = time.perf_counter()
    for law in scenario.laws:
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
    extra = {"engine": engine, "coupling": coupling if engine == "cosim" else None,
             "master": master if engine == "cosim" else None, "fmi": fmi_version if engine == "cosim" else None,
             "wall_time_s": round(time.perf_counter() - t0, 3)}
    def figure(folder: Path) -> None:
        from .report import scenario_figure
        scenario_figure(folder / f"{scenario.name}.png", scenario, trajectories, outcomes)
    if checkpoint:
        if set(taken) != set(scenario.laws):
            missing = sorted(set(scenario.laws) - set(taken))
            raise CheckpointError(f"{checkpoint[0]}: no checkpoint taken for {missing}: the run ended before "
                                  f"t = {checkpoint[1]!r}")
        write_checkpoints(checkpoint[0], taken)
    return write_results(out, scenario, trajectories, extra, outcomes, also=figure if plot else None, csv=csv)


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.run") -> int:
    parser = _parser(prog)
    args = parser.parse_args(argv)
    if args.list:
        print(listing())
        return 0
    if not args.scenarios:
        parser.error("give at least one SCENARIO (a file or a shipped name: --list)")
    if (args.checkpoint is None) != (args.checkpoint_at is None):
        parser.error("--checkpoint FILE and --checkpoint-at T go together")
    if (args.checkpoint or args.resume) and len(args.scenarios) > 1:
        parser.error("--checkpoint and --resume take one SCENARIO")
    if (args.checkpoint or args.resume) and args.master != "c":
        parser.error("--checkpoint and --resume are the C master's (--master c)")
    diverged = 0
    try:
        for path in args.scenarios:
            folder = run_scenario(path, args.out, args.engine, args.coupling, args.set, args.quiet, args.fmu_dir,
                                  args.plot, master=args.master, resume=args.resume,
                                  checkpoint=(args.checkpoint, args.checkpoint_at) if args.checkpoint else None,
                                  fmi_version=args.fmi)
            if not args.quiet:
                print(f"{path}: results in {folder}/")
            for law, m in json.loads((folder / "metrics.json").read_text(encoding="utf-8"))["laws"].items():
                if m["outcome"] == "diverged":
                    diverged += 1
                    print(f"diverged: {path}: {law}: at t = {m['diverged_at']:.6g} s: {m['reason']}", file=sys.stderr)
    except (ScenarioError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (CosimError, BuildError) as e:
        print(f"error: co-simulation failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - a bug, still reported in one line (the tests fail on exit 1)
        print(f"error: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    return EXIT_DIVERGED if diverged else 0


if __name__ == "__main__":
    sys.exit(main())
