"""Score a controller FMU on the fault-tolerance benchmark (docs/BENCHMARK.md).

    python -m supercav_cosim.score FMU [--map FILE] [--suite quick|full] [--out DIR] [--workers N]
        [--time-limit S] [--quiet]
    python -m supercav_cosim.score --shipped [--suite quick|full] [--out DIR] [--workers N]

FMU is a controller FMU (FMI 2.0 or 3.0 co-simulation) put in the loop in place of ours; FILE is a TOML file with
its variable map, ``[fmus.map.controller]`` (our signal = its variable), and optionally a ``[controller]`` table
of its parameters by its own names.  Each fault class of the suite is a campaign
(``scenarios/benchmark/<suite>/<class>.toml``) run with the FMU into ``DIR/<class>/`` (running the command again
resumes); then ``DIR/scorecard.md``, ``scorecard.json`` and ``scorecard.png``: per class the success rate with its
Wilson interval, the worst and median error, IAE, control effort, divergences and the cases that failed to run
(error, crashed, timed out), beside the shipped laws' cards.

``--shipped`` scores the shipped laws instead (the monolithic engine: the same numbers as their FMUs) and writes
their cards: ``scenarios/benchmark/<suite>/cards.json`` (which the FMU's card is compared with) and
``docs/benchmark/<suite>/`` (scorecard.md, scorecard.png); DIR holds the campaigns' runs
(default results/score/shipped-<suite>).

Exit status: 0 when the card is written (cases that failed to run are in it); 2 for a bad FMU, map or option (one
line, nothing run); 1 when the benchmark could not run.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .analysis.scoring import SCORING_VERSION, SUITES
from .campaigns.schema import CampaignError, checked_time_limit
from .cosim.system import CosimError
from .fmi.packaging import BuildError
from .loop import catalog
from .loop.scenario import ScenarioError
from .reports.benchmark import score_fmu, score_shipped


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.score") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("fmu", nargs="?", metavar="FMU", help="the controller FMU (FMI 2.0 or 3.0 co-simulation)")
    p.add_argument("--map", metavar="FILE", help="TOML file with [fmus.map.controller] (our signal = its variable) "
                   "and optionally [controller] (its parameters by its own names)")
    p.add_argument("--suite", choices=SUITES, default="quick",
                   help="quick (default; 27 cases, about a minute) or full (205 cases)")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/score/<FMU's model name>, "
                   "results/score/shipped-<suite> with --shipped)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="seconds a case may take before it is recorded 'timed out' (default: the campaigns')")
    p.add_argument("--shipped", action="store_true", help="score the shipped laws and write their cards")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    if bool(args.fmu) == args.shipped:
        p.error("give an FMU, or --shipped")
    try:
        if args.workers is not None and args.workers < 1:
            raise CampaignError("score", "--workers", args.workers, "expected a number >= 1")
        if args.time_limit is not None:
            checked_time_limit("score", "--time-limit", args.time_limit)
        if args.shipped:
            out = Path(args.out or catalog.RESULTS_DIR / "score" / f"shipped-{args.suite}")
            score_shipped(args.suite, out, args.workers, catalog.DOCS_DIR, args.quiet)
            where = catalog.DOCS_DIR / "benchmark" / args.suite
        else:
            from fmpy import read_model_description
            try:
                model = read_model_description(args.fmu).coSimulation.modelIdentifier if Path(args.fmu).is_file() \
                    else "controller"
            except Exception:  # noqa: BLE001 - the loop's check says what is wrong with it
                model = "controller"
            where = Path(args.out or catalog.RESULTS_DIR / "score" / model)
            document = score_fmu(args.fmu, args.map, args.suite, where, args.workers, args.time_limit, args.quiet)
            o = document["overall"]
            print(f"{document['controller']['name']}: {o['successes']}/{o['cases']} cases succeeded "
                  f"(suite {args.suite}, scoring version {SCORING_VERSION}); {where / 'scorecard.md'}")
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (CosimError, BuildError) as e:
        print(f"error: the benchmark could not run: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: finished cases are kept; run the same command again to resume", file=sys.stderr)
        return 130
    if not args.quiet and args.shipped:
        print(f"the shipped laws' cards: {where}/scorecard.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
