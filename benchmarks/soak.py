"""Soak: paper_tracking_faults for 600 s (600,000 steps) through the FMUs (project master, Gauss-Seidel).

    python benchmarks/soak.py [--stop S]

Prints the wall time, whether every value is finite, the recorded table's size, and the process's memory
(resident set) before, at its peak and after, so that a leak (growth beyond the table) shows.
"""
import argparse
import gc
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from supercav_cosim.loop.fmus import build_fmus, fmus_are_current  # noqa: E402
from supercav_cosim.loop.scenario import load_scenario  # noqa: E402
from supercav_cosim.loop.simulation import simulate  # noqa: E402


def rss_mb() -> float:
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 2**20


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stop", type=float, default=600.0)
    args = p.parse_args()
    fmu_dir = ROOT / "build"
    if not fmus_are_current(fmu_dir):
        build_fmus(fmu_dir)
    s = load_scenario(ROOT / "scenarios" / "paper_tracking_faults.toml", [f"simulation.stop={args.stop}"])
    short = load_scenario(ROOT / "scenarios" / "paper_tracking_faults.toml", ["simulation.stop=1.0"])
    simulate(short, "ftc", "cosim", fmu_dir=fmu_dir)  # the FMUs loaded once
    gc.collect()
    before = rss_mb()
    stats = {}
    t0 = time.perf_counter()
    tr = simulate(s, "ftc", "cosim", fmu_dir=fmu_dir, stats=stats)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    table = tr.data.nbytes / 2**20
    finite = bool(np.all(np.isfinite(tr.data)))
    del tr
    gc.collect()
    after = rss_mb()
    print(f"paper_tracking_faults, {stats['steps']} steps ({args.stop:g} s), law ftc, Gauss-Seidel")
    print(f"wall time {wall:.1f} s ({1e6 * stats['loop_s'] / stats['steps']:.1f} us a step in the loop)")
    print(f"every value finite: {finite}")
    print(f"memory: {before:.0f} MB before, peak {peak:.0f} MB, {after:.0f} MB after the table is dropped; "
          f"the table is {table:.0f} MB (recorded once as bytes, once as the array)")


if __name__ == "__main__":
    main()
