"""docs/BEYOND.md: the three laws under actuator limits, with the figures, the tuning and the robustness results, and
what sensor faults do to each law.

    python -m supercav_cosim.beyond [--out DIR] [--campaign DIR]

Runs (monolithic engine; the co-simulation gives the same numbers, tests/test_cosim.py) the scenario
``limits_step_faults`` with its laws, the cliffs of the hand-retuned paper FTC, the robustness checks, and the
paper's scenarios without actuator limits; reads the limits fault-grid campaign's ``cases.csv`` (``--campaign``,
default ``docs/campaigns/limits_fault_grid``; the other campaigns' beside it) and the tuning's candidates
(:mod:`.reports.beyond_the_paper`).  Writes ``BEYOND.md`` and its figures under ``--out`` (default ``docs/``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .loop.catalog import DOCS_DIR
from .reports.beyond_the_paper import write_beyond


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.beyond") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(DOCS_DIR), metavar="DIR", help="output folder (default: docs/)")
    p.add_argument("--campaign", default=None, metavar="DIR",
                   help="the limits fault-grid campaign's results (default: OUT/campaigns/limits_fault_grid)")
    args = p.parse_args(argv)
    out = Path(args.out)
    path = write_beyond(out, Path(args.campaign) if args.campaign else out / "campaigns" / "limits_fault_grid")
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
