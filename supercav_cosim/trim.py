"""Level-flight trims with one actuator locked: the feasibility map over the lock angle (docs/BEYOND.md).

    python -m supercav_cosim.trim [SCENARIO] [--step DEG] [--plot FILE.png]

Prints the table of :func:`~.analysis.feasibility.table_rows` and the feasible ranges of each locked actuator;
``--plot`` draws the map (:mod:`.analysis.feasibility`).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .analysis.feasibility import TABLE_HEAD, feasibility_map, feasible_ranges, plot_map, table_rows
from .loop.scenario import ScenarioError, load_scenario

DEFAULT_SCENARIO = "limits_step_faults"


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.trim") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"a scenario file or a shipped name (default {DEFAULT_SCENARIO}): its plant and limits")
    p.add_argument("--step", type=float, default=1.0, metavar="DEG", help="lock-angle step, deg (default 1)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="also draw the map")
    args = p.parse_args(argv)
    if not (math.isfinite(args.step) and args.step > 0.0):
        print(f"error: --step = {args.step!r}: must be a finite number > 0", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    fmap = feasibility_map(scenario, args.step)
    print("\n".join(TABLE_HEAD))
    print("\n".join(table_rows(fmap, scenario, args.step)))
    for locked, points in fmap.items():
        ranges = ", ".join(f"{math.degrees(a):g} to {math.degrees(b):g}" for a, b in feasible_ranges(points))
        print(f"{locked} locked: a level trim exists for lock angles {ranges or 'none'} deg")
    if args.plot:
        print(f"map: {plot_map(fmap, scenario, args.plot)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
