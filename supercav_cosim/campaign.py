"""Fault campaigns: many runs of one scenario over a grid of values and random draws, locally or on Dask.

    python -m supercav_cosim.campaign CAMPAIGN --out DIR [--workers N] [--scheduler ADDRESS]
        [--engine cosim|monolithic] [--master c|python] [--time-limit S] [--keep-trajectories] [--quiet]
    python -m supercav_cosim.campaign [CAMPAIGN] --summary DIR
    python -m supercav_cosim.campaign --list

CAMPAIGN is a campaign file or the name of a shipped campaign (``--list``).  A campaign file::

    description = "..."
    scenario = "../paper_step_faults.toml"     # the base scenario: a path relative to this file, or a shipped name
    laws = ["ftc", "backstepping"]             # optional: default the scenario's laws
    time_limit = 600                           # optional: seconds a case may run (default 600; --time-limit)
    [grid]                                     # optional: the cartesian product; keys as `run --set` takes them
    "faults.fin.effectiveness.offset" = [0.4, 0.6, 0.8]
    [[grid.also]]                              # optional: more products, their cases after the grid's
    "faults.cavitator.stuck.angle" = [0.0, 0.1]
    [sweep]                                    # optional: more cases, each one key at one value, the rest as the
    "sensors.theta.noise.std" = [1e-4, 1e-3]   # base scenario has it
    [sweep.with]                               # optional: values every sweep case also sets
    "sensors.z.bias.enabled" = false
    [random]                                   # optional: samples drawn per grid point, from the seed
    samples = 100
    seed = 1
    "plant.sigma" = { uniform = [0.0285, 0.0315] }
    "faults.fin.bias.offset" = { normal = [0.0, 0.01] }
    "faults.fin.stuck.enabled" = { choice = [true, false] }
    [success]                                  # a case succeeds when every bound holds and it did not diverge
    "max_abs_error.z" = { window = [8.0, 20.0], below = 0.05 }

A case is one set of values; it runs every law through :func:`~.runs.scenario_run.run_scenario` with the values
as ``--set`` overrides (and the success windows as ``metrics.windows``), so its metrics are those of ``run``.
Results: ``DIR/cases/<case>/metrics.json`` (and the CSVs with ``--keep-trajectories``), each case written
atomically as it finishes; ``DIR/cases.csv``, a row per case and law; ``DIR/summary.md`` and its plots.
Each case runs in a process of its own (a local pool's worker; on Dask, a child of the worker), so a case that
fails costs that case only and the others go on: its rows' ``outcome`` is ``error`` (it raised: an FMU's
fmi2Error, a NaN), ``crashed`` (its process died: an FMU's segfault, a kill) or ``timed out`` (it ran longer
than ``time_limit``; its process was killed), with a column ``reason`` (one line; the column is there only when
a row has one), from ``DIR/cases/<case>.error`` (:mod:`.campaigns.isolation`).  Running the same command again
resumes: finished cases are not run again, failed ones are (``DIR/campaign.json`` records the campaign as it was
named, and refuses another one in the same folder).  Exit status 0; 2 for a bad campaign file (one line, nothing
written); 1 when cases failed (error, crashed or timed out).

The jobs live in ``campaigns/``: :mod:`.campaigns.schema` (the file and its checks), :mod:`.campaigns.cases` (the
cases' values), :mod:`.campaigns.runner` (running and resuming them), :mod:`.campaigns.isolation` (one case in
a process of its own, and the record of a failed one), :mod:`.campaigns.table` (cases.csv) and
:mod:`.reports.campaign_summary` (summary.md and the plots); this module is the command line.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .campaigns.runner import run_campaign
from .campaigns.schema import CampaignError, checked_time_limit, load_campaign
from .cosim.execution import MASTERS
from .loop import catalog
from .loop.scenario import ScenarioError
from .reports.campaign_summary import summarise


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.campaign") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("campaign", nargs="?", metavar="CAMPAIGN",
                   help="a campaign file, or the name of a shipped campaign (--list)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and campaigns, and exit")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask distributed cluster")
    p.add_argument("--engine", choices=("cosim", "monolithic"), default="cosim")
    p.add_argument("--master", choices=MASTERS, default="c",
                   help="the co-simulation's stepping loop: in C (default) or in Python (the reference)")
    p.add_argument("--time-limit", type=float, metavar="S", help="seconds a case may run before its process is "
                   "killed and the case recorded 'timed out' (default: the campaign's time_limit, else 600)")
    p.add_argument("--keep-trajectories", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--summary", metavar="DIR", help="redraw DIR/summary.md and its plots from DIR/cases.csv (of "
                   "CAMPAIGN, or of the campaign DIR/campaign.json names)")
    args = p.parse_args(argv)
    if args.list:
        print(catalog.listing())
        return 0
    try:
        if args.summary:
            print(summarise(args.summary, load_campaign(args.campaign) if args.campaign else None))
            return 0
        if not args.campaign or not args.out:
            p.error("CAMPAIGN and --out DIR are needed (or --summary DIR)")
        if args.workers is not None and args.workers < 1:
            raise CampaignError(args.campaign, "--workers", args.workers, "expected a number >= 1")
        if args.time_limit is not None:
            checked_time_limit(args.campaign, "--time-limit", args.time_limit)
        campaign = load_campaign(args.campaign)
        done, failed = run_campaign(campaign, args.out, args.workers, args.scheduler, args.engine,
                                    args.keep_trajectories, args.quiet, args.master, args.time_limit)
        summarise(args.out, campaign)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished cases are kept; run the same command again to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        out = Path(args.out)
        print(f"{done} cases finished, {failed} failed; {out / 'cases.csv'}, {out / 'summary.md'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
