"""Benchmark: the paper fault scenario (20 s at h = 1 ms, 20,000 communication steps) through the FMU
co-simulation (fmpy master, Gauss-Seidel) and through the monolithic engine, in one process.

    python benchmarks/bench_cosim.py [--repeat N] [--law ftc|backstepping]

Prints wall times, microseconds per step, FMI calls per step and the ratio.  Targets (issue 4): co-simulation
<= 1.5 x monolithic, monolithic <= 40 us per step.  The best of N repeats is reported for each engine (the
machine has two cores and other work on it; the best run is the least disturbed one).
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from supercav_cosim.fmus import build_fmus, fmus_are_current  # noqa: E402
from supercav_cosim.loop import simulate  # noqa: E402
from supercav_cosim.scenario import load_scenario  # noqa: E402


def best_of(n, fn):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--law", default="ftc", choices=("ftc", "backstepping"))
    args = p.parse_args()
    fmu_dir = ROOT / "build"
    if not fmus_are_current(fmu_dir):
        build_fmus(fmu_dir)
    s = load_scenario(ROOT / "scenarios" / "paper_step_faults.toml")
    steps = round((s.stop - s.start) / s.step)
    t_mono, mono = best_of(args.repeat, lambda: simulate(s, args.law, "monolithic"))
    loops = []

    def cosim():
        stats = {}
        out = simulate(s, args.law, "cosim", fmu_dir=fmu_dir, stats=stats)
        loops.append(stats)
        return out

    t_co, co = best_of(args.repeat, cosim)
    stats = min(loops, key=lambda st: st["loop_s"])
    same = bool((co.data == mono.data).all())
    print(f"scenario           paper_step_faults, law {args.law}, {steps} steps of {s.step:g} s")
    print(f"monolithic         {t_mono:8.3f} s   {1e6 * t_mono / steps:7.1f} us/step   (target <= 40 us/step)")
    print(f"co-simulation (GS) {t_co:8.3f} s   {1e6 * t_co / steps:7.1f} us/step   "
          f"{stats['fmi_calls_per_step']:.0f} FMI calls/step (3 FMUs)")
    print(f"  of which stepping {stats['loop_s']:7.3f} s   {1e6 * stats['loop_s'] / steps:7.1f} us/step   "
          f"(the rest: unzipping, loading, instantiating and initialising the three FMUs)")
    print(f"ratio cosim/mono   {t_co / t_mono:8.2f}        (target <= 1.5); stepping only: "
          f"{stats['loop_s'] / t_mono:.2f}")
    print(f"FMI overhead       {1e6 * (t_co - t_mono) / steps:7.1f} us/step, "
          f"{1e6 * (t_co - t_mono) / steps / stats['fmi_calls_per_step']:.2f} us per FMI call")
    print(f"results identical  {same}")


if __name__ == "__main__":
    main()
