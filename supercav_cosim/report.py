"""The paper's figures and a claim-by-claim reproduction report.

    python -m supercav_cosim.report [--out DIR] [--engine cosim|monolithic]

Runs the paper's three scenarios (both laws), writes the figures of Section 4 (Figs 5-24; the FTC and the
conventional law side by side where the paper compares them) as PNG, and ``REPRODUCTION.md``, which puts
each claim of the paper beside the number measured here (:mod:`.reports.reproduction`).  The default ``--out``
is ``docs/``, where the current report is kept.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .loop.catalog import DOCS_DIR
from .reports.reproduction import run_paper, write_figures, write_report


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.report") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(DOCS_DIR), metavar="DIR", help="output folder (default: docs/)")
    p.add_argument("--engine", choices=("cosim", "monolithic"), default="cosim")
    args = p.parse_args(argv)
    out = Path(args.out)
    results = run_paper(args.engine)
    figures = write_figures(out, results)
    path = write_report(out, results, figures, args.engine)
    print(f"report: {path} ({len(figures)} figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
