"""Gains of a control law chosen by a seeded random search over fault cases (docs/BEYOND.md, "Tuning").

    python -m supercav_cosim.tuning [--scenario FILE] [--law LAW] [--candidates N] [--refine N] [--seed S]
        [--workers N] [--out FILE.csv] [--quiet]
    python -m supercav_cosim.tuning --robustness [--scenario FILE] [--law LAW]

The search and the check are :mod:`.analysis.gain_search`'s (:func:`~.analysis.gain_search.search`,
:func:`~.analysis.gain_search.robustness`); this command prints them and writes the candidates' CSV.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys

from .analysis.gain_search import DEFAULT_SCENARIO, SEARCH_SPACE, TUNING_CASES, robustness, search


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.tuning") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"a scenario file or a shipped scenario's name (default: {DEFAULT_SCENARIO})")
    p.add_argument("--law", default="ftc_constrained", choices=("ftc", "backstepping", "ftc_constrained"))
    p.add_argument("--candidates", type=int, default=96, help="random candidates (default 96)")
    p.add_argument("--refine", type=int, default=32, help="candidates drawn around the best (default 32)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", default=None, help="CSV of every candidate, ranked")
    p.add_argument("--robustness", action="store_true",
                   help="only check the scenario's gains: each -50 %% and +50 %%, one at a time")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)

    def report(checks) -> bool:
        for name, f, err in checks:
            print(f"  {name} x {f:g}: "
                  + ("LEFT THE ENVELOPE" if err == math.inf else f"max|e_z| 8-20 s = {err:.3e} m"))
        return all(err < math.inf for _, _, err in checks)

    if args.robustness:
        print(f"{args.scenario}: {args.law} with each gain -50 % and +50 %")
        return 0 if report(robustness(args.scenario, args.law, workers=args.workers)) else 1
    results = search(args.scenario, args.law, args.candidates, args.refine, args.seed, args.workers,
                     not args.quiet)
    runs = 1 + len(TUNING_CASES)
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(SEARCH_SPACE) + ["failed_runs", "error_sum"])
            w.writeheader()
            w.writerows({**g, "failed_runs": n, "error_sum": total} for g, n, total in results)
    for g, n, total in results[:5]:
        print(f"failed {n}/{runs}, error sum {total:.4f} m:", "  ".join(f"{k}={v:g}" for k, v in g.items()))
    for g, n, _ in results[:10]:
        print(f"robustness of the candidate with {n} failed runs:")
        if report(robustness(args.scenario, args.law, g, args.workers)):
            print(f"[controller.{args.law}]")
            print("\n".join(f"{k} = {v!r}" for k, v in g.items()))
            return 0
    print("no candidate among the best ten keeps the vehicle in the envelope under every -50 %/+50 % change")
    return 1


if __name__ == "__main__":
    sys.exit(main())
