"""Benchmark of the campaign runner: cases per second with 1 and 2 local workers, and the cost per case
beyond the run itself.

    python benchmarks/bench_campaign.py [--cases N] [--stop S] [--engine cosim|monolithic] [--markdown FILE]

A grid of N cases of paper_step_faults (fin effectiveness offsets, S simulated seconds, both laws) is run by
the campaign runner with 1 and then 2 workers into fresh folders, and the same cases one after another
in-process through runs.scenario_run.run_scenario (the run and its metrics.json, as a campaign that keeps no
trajectories); with the cosim engine, also 2 workers with the master's
stepping loop in Python (``--master python``) against the default C loop.  Targets: speed-up with 2 workers
>= 1.8 x; overhead per case <= 5 %; the C loop's campaign throughput on 2 workers >= 1.3 x the Python loop's.
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from markdown_section import machine, write_section  # noqa: E402

from supercav_cosim.campaigns.cases import cases, overrides  # noqa: E402
from supercav_cosim.campaigns.runner import run_campaign  # noqa: E402
from supercav_cosim.campaigns.schema import load_campaign  # noqa: E402
from supercav_cosim.loop.catalog import BUILD_DIR  # noqa: E402
from supercav_cosim.loop.fmus import build_fmus, fmus_are_current  # noqa: E402
from supercav_cosim.reports.campaign_summary import summarise  # noqa: E402
from supercav_cosim.runs.result_files import write_results  # noqa: E402
from supercav_cosim.runs.scenario_run import run_scenario  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=16)
    p.add_argument("--stop", type=float, default=5.0)
    p.add_argument("--engine", choices=("cosim", "monolithic"), default="cosim")
    p.add_argument("--markdown", type=Path, metavar="FILE",
                   help="also write the figures as a section of FILE (docs/PERFORMANCE.md)")
    args = p.parse_args()
    if args.engine == "cosim" and not fmus_are_current(BUILD_DIR):
        build_fmus(BUILD_DIR)
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaign_"))

    def grid(n, name):
        offsets = [round(0.3 + 0.7 * k / max(1, n - 1), 6) for k in range(n)]
        (tmp / name).write_text(
            f'scenario = "{ROOT / "scenarios" / "paper_step_faults.toml"}"\n[grid]\n"simulation.stop" = [{args.stop}]\n'
            f'"faults.fin.effectiveness.offset" = {offsets}\n'
            '[success]\n"max_abs_error.z" = { window = [4.0, 5.0], below = 0.05 }\n', encoding="utf-8")
        return load_campaign(tmp / name)

    campaign, double = grid(args.cases, "c.toml"), grid(2 * args.cases, "d.toml")
    walls = {}
    runs = [(1, campaign, 1, "c"), (2, campaign, 2, "c"), (1, double, "1x2", "c")]
    if args.engine == "cosim":
        runs.append((2, campaign, "2 python", "python"))
    for workers, c, key, master in runs:
        t0 = time.perf_counter()
        run_campaign(c, tmp / f"w{key}", workers=workers, engine=args.engine, master=master)
        summarise(tmp / f"w{key}", c)
        walls[key] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k, values in enumerate(cases(campaign)):
        run = run_scenario(campaign.scenario, args.engine, overrides=overrides(campaign, values),
                           fmu_dir=str(BUILD_DIR) if args.engine == "cosim" else None)
        write_results(tmp / "alone" / str(k), run, csv=False)
    alone = time.perf_counter() - t0
    n = len(cases(campaign))
    per_case = (walls["1x2"] - walls[1]) / n   # what one more case costs the campaign
    fixed = walls[1] - n * per_case             # what the campaign costs once (pool, imports, summary)
    rows = [("runs alone, one after another", alone, n)] + [
        (f"campaign, {w} worker{'s' if w > 1 else ''}", walls[w], n) for w in (1, 2)] + [
        (f"campaign, 1 worker, {2 * n} cases", walls["1x2"], 2 * n)]
    if "2 python" in walls:
        rows.append(("campaign, 2 workers, --master python", walls["2 python"], n))
    lines = [f"{n} cases of paper_step_faults ({args.stop:g} s, ftc and backstepping), engine {args.engine}"]
    lines += [f"{name:32s} {t:7.2f} s   {k / t:6.2f} cases/s" for name, t, k in rows]
    lines += [f"speed-up with 2 workers        {walls[1] / walls[2]:7.2f} x   (target >= 1.8 x)",
              f"a case in the campaign         {per_case:7.3f} s, run alone {alone / n:.3f} s: overhead per case "
              f"{100 * (per_case * n / alone - 1):.1f} % (target <= 5 %); once per campaign {fixed:.2f} s (the worker "
              f"processes, their imports, cases.csv, summary.md and its plot)"]
    c_loop = (f"the C loop's throughput on 2 workers {walls['2 python'] / walls[2]:.2f} x the Python loop's "
              "(target >= 1.3 x)") if "2 python" in walls else ""
    lines.append(c_loop)
    print("\n".join(lines))
    if args.markdown:
        md = [f"## Campaign throughput\n\n`python benchmarks/bench_campaign.py` ({machine()}): {n} cases of "
              f"paper_step_faults ({args.stop:g} s, ftc and backstepping), engine {args.engine}.\n",
              "| how | wall s | cases/s |", "|---|---|---|"]
        md += [f"| {name} | {t:.2f} | {k / t:.2f} |" for name, t, k in rows]
        md.append(f"\nSpeed-up with 2 workers {walls[1] / walls[2]:.2f} x (target >= 1.8 x). A case costs the "
                  f"campaign {per_case:.3f} s against {alone / n:.3f} s alone: overhead per case "
                  f"{100 * (per_case * n / alone - 1):.1f} % (target <= 5 %); the campaign costs {fixed:.2f} s once "
                  f"(the worker processes, their imports, cases.csv, summary.md and its plot). {c_loop[:1].upper()}"
                  f"{c_loop[1:]}{'.' if c_loop else ''}")
        write_section(args.markdown, "bench_campaign", "\n".join(md))

if __name__ == "__main__":
    main()
