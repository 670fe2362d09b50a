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

The run is :func:`~.runs.scenario_run.run_scenario`'s, its files :func:`~.runs.result_files.write_results`'.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cosim.checkpoint import CheckpointError
from .cosim.checkpoint import write_file as write_checkpoints
from .cosim.execution import MASTERS
from .cosim.system import CosimError
from .fmi.packaging import FMI_VERSIONS, BuildError
from .loop.catalog import RESULTS_DIR, listing
from .loop.scenario import COUPLINGS, ScenarioError
from .loop.simulation import ENGINES
from .runs.result_files import write_results
from .runs.scenario_run import ScenarioRun, run_scenario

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


def _check_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if not args.scenarios:
        parser.error("give at least one SCENARIO (a file or a shipped name: --list)")
    if (args.checkpoint is None) != (args.checkpoint_at is None):
        parser.error("--checkpoint FILE and --checkpoint-at T go together")
    if (args.checkpoint or args.resume) and len(args.scenarios) > 1:
        parser.error("--checkpoint and --resume take one SCENARIO")
    if (args.checkpoint or args.resume) and args.master != "c":
        parser.error("--checkpoint and --resume are the C master's (--master c)")


def write_run(out: str | Path, run: ScenarioRun, plot: bool = False, checkpoint: str | Path | None = None) -> Path:
    """The files of ``run``: the checkpoints it took (to ``checkpoint``), then its results in ``out`` (and with
    ``plot`` its figure); returns the result folder."""
    def figure(folder: Path) -> None:
        from .reports.figures import scenario_figure
        scenario_figure(folder / f"{run.scenario.name}.png", run.scenario, run.trajectories, run.outcomes)
    if checkpoint:
        write_checkpoints(checkpoint, run.checkpoints)
    return write_results(out, run, also=figure if plot else None)


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.run") -> int:
    parser = _parser(prog)
    args = parser.parse_args(argv)
    if args.list:
        print(listing())
        return 0
    _check_options(parser, args)
    diverged = 0
    try:
        for path in args.scenarios:
            run = run_scenario(path, args.engine, args.coupling, args.set, args.quiet, args.fmu_dir,
                               master=args.master, resume=args.resume,
                               checkpoint=(args.checkpoint, args.checkpoint_at) if args.checkpoint else None,
                               fmi_version=args.fmi)
            folder = write_run(args.out, run, args.plot, args.checkpoint)
            if not args.quiet:
                print(f"{path}: results in {folder}/")
            for law, outcome in run.diverged().items():
                diverged += 1
                print(f"diverged: {path}: {law}: at t = {outcome['diverged_at']:.6g} s: {outcome['reason']}",
                      file=sys.stderr)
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
