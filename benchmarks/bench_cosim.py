"""Benchmark: the paper fault scenario (20 s at h = 1 ms, 20,000 communication steps) through every engine, side
by side in one run, and the cost of single FMI calls in a C host.

    python benchmarks/bench_cosim.py [--repeat N] [--law ftc|backstepping] [--stop S] [--skip-external]
                                     [--markdown docs/PERFORMANCE.md]

Engines: the monolithic engine (the blocks in-process, no FMI); the project's fmpy master, Gauss-Seidel and
Jacobi, with its stepping loop in C (the default, supercav_cosim/cosim/native/stepper.c) and in Python
(``--master python``, the reference); DNV libcosim (libcosimpy, ``from_ssp_file(ssp)`` as a user loads it, so
the SSP's ``numWorkerThreads="0"`` applies) and Ecos (ecospy) on build/SupercavLoop.ssp; FMPy's own
simulate_ssp on the same file.  Each is timed as the best of N runs (the machine has two cores and other work
on it; the best run is the least disturbed one) and printed per step and as a ratio to the monolithic engine.
For the project's master the stepping loop alone is also given (without unzipping, loading and initialising
the FMUs), which is what the ratio targets are about.  Targets (stepping, x monolithic): Gauss-Seidel with the
C loop <= 1.4, Jacobi <= 1.5, libcosim <= 1.5, Ecos <= 2.0; an fmi2GetReal of all outputs or fmi2SetReal of
all inputs <= 0.2 us in a C host; the sensor block, every sensor fault off, <= 15 % of the Gauss-Seidel
stepping (the same run without it, ``LOOP.without``).

The last tables split a Gauss-Seidel step into its parts, measured in this run: for the C loop each FMU's FMI
calls timed in C (a doStep is the model's Python plus the call into it), and for the Python loop each call of
the master's methods.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from markdown_section import machine, write_section  # noqa: E402

from supercav_cosim.cosim.fmi2_instance import Fmi2Instance  # noqa: E402
from supercav_cosim.loop.description import LOOP  # noqa: E402
from supercav_cosim.loop.fmus import build_fmus, fmus_are_current  # noqa: E402
from supercav_cosim.loop.scenario import load_scenario  # noqa: E402
from supercav_cosim.loop.simulation import simulate  # noqa: E402
from supercav_cosim.loop.system_files import write_system_files  # noqa: E402
from supercav_cosim.model.parameters import LAWS  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_step_faults.toml"


def best_of(n, fn):
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def run_libcosim(ssp: Path, stop: float):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)  # its default, debug, writes lines to stderr as it runs
    ex = CosimExecution.from_ssp_file(str(ssp))
    t0 = time.perf_counter()
    ex.simulate_until(round(stop * 1e9))
    return time.perf_counter() - t0


def run_ecos(ssp: Path, stop: float, h: float):
    from ecospy.EcosSimulation import EcosSimulation
    sim = EcosSimulation(step_size=h, ssp_path=str(ssp))
    sim.init(0.0, "scenario")
    t0 = time.perf_counter()
    sim.step(round(stop / h))
    elapsed = time.perf_counter() - t0
    sim.terminate()
    return elapsed


def run_fmpy_ssp(ssp: Path, stop: float, h: float):
    from fmpy.ssp.simulation import simulate_ssp
    t0 = time.perf_counter()
    simulate_ssp(str(ssp), stop_time=stop, step_size=h)
    return time.perf_counter() - t0


def on_one_core(engine: str, stop: float, repeat: int) -> float:
    """Seconds for ``engine`` (libcosim or ecos) in a process confined to one core: its worker threads then
    never wait for each other across cores."""
    r = subprocess.run([sys.executable, __file__, "--one-engine", engine, "--stop", str(stop), "--repeat",
                        str(repeat)], capture_output=True, text=True, preexec_fn=lambda: os.sched_setaffinity(0, {0}),
                       timeout=900)
    if r.returncode != 0:
        raise SystemExit(f"{engine} on one core failed: {r.stderr[-2000:]}")
    return float(r.stdout.split()[-1])


def estimator_settings() -> dict:
    """The controller's estimator parameters as realistic_sensors sets them (scenarios/realistic_sensors.toml, with
    the beliefs it takes from the sensor block): its cost per step."""
    values = load_scenario("realistic_sensors").controller_parameters("ftc_constrained")
    return {k: int(v) if isinstance(v, bool) else v for k, v in values.items() if k.startswith("estimator.")}


def c_call_costs(fmu_dir: Path) -> dict:
    """Microseconds per fmi2SetReal (all inputs), fmi2GetReal (all outputs), fmi2DoStep, per FMU, in a C host."""
    import fmpy
    from fmpy import extract, read_model_description
    exe = Path(tempfile.mkdtemp()) / "fmi_calls"
    subprocess.run(["gcc", "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(ROOT / "benchmarks" / "fmi_calls.c"), "-o", str(exe), "-ldl"], check=True)
    out = {}
    settings = estimator_settings()
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        md = read_model_description(str(fmu))
        ins = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        d = extract(str(fmu))
        variants = {md.coSimulation.modelIdentifier: ""}
        if settings.keys() <= {v.name for v in md.modelVariables}:
            # the controller once more with the state estimator on, as realistic_sensors flies it
            vr = {v.name: (v.type, v.valueReference) for v in md.modelVariables}
            variants[f"{md.coSimulation.modelIdentifier} + estimator"] = ",".join(
                f"{vr[k][0][0].lower()}{vr[k][1]}={v!r}" for k, v in settings.items())
        for label, parameters in variants.items():
            r = subprocess.run([str(exe), d, md.coSimulation.modelIdentifier, md.guid, "200000",
                                ",".join(map(str, ins)), ",".join(map(str, outs)), parameters],
                               capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}, timeout=300)
            if r.returncode != 0:
                raise SystemExit(f"fmi_calls {fmu.name} failed: {r.stderr}")
            figures = dict(line.split() for line in r.stdout.splitlines())
            out[label] = {k: float(v) for k, v in figures.items()} | {"n_in": len(ins), "n_out": len(outs)}
    return out


def gauss_seidel_breakdown(scenario, law, fmu_dir, steps):
    """Per step of the Gauss-Seidel loop, microseconds in each kind of master method (timed around each call,
    so each figure includes about 0.1 us of the timer itself)."""
    acc = {}
    originals = {}
    for name in ("pull", "set_inputs", "keep_for_record", "do_step", "read_outputs"):
        originals[name] = orig = getattr(Fmi2Instance, name)

        def timed(self, *a, _orig=orig, _name=name):
            t0 = time.perf_counter()
            r = _orig(self, *a)
            key = (self.name, _name)
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0
            return r
        setattr(Fmi2Instance, name, timed)
    stats = {}
    try:
        simulate(scenario, law, "cosim", fmu_dir=fmu_dir, stats=stats, master="python")
    finally:
        for name, orig in originals.items():
            setattr(Fmi2Instance, name, orig)
    per_step = {k: 1e6 * v / steps for k, v in acc.items()}
    return per_step, 1e6 * stats["loop_s"] / steps


def c_loop_breakdown(scenario, law, fmu_dir, steps):
    """Per step of the C loop (Gauss-Seidel), microseconds in each instance's FMI functions, timed in C."""
    stats = {"time_calls": True}
    simulate(scenario, law, "cosim", fmu_dir=fmu_dir, stats=stats)
    per_step = {k: 1e6 * v / steps for k, v in stats["call_s"].items() if v > 0}
    return per_step, 1e6 * stats["loop_s"] / steps


TARGETS = ("stepping, x monolithic: Gauss-Seidel (C loop) <= 1.4, Jacobi (C loop) <= 1.5, libcosim <= 1.5, "
           "Ecos <= 2.0")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--law", default="ftc", choices=tuple(LAWS))
    p.add_argument("--stop", type=float, default=20.0, help="simulated seconds (default 20)")
    p.add_argument("--skip-external", action="store_true", help="only the project's engines")
    p.add_argument("--markdown", type=Path, metavar="FILE",
                   help="also write the tables as a section of FILE (docs/PERFORMANCE.md)")
    p.add_argument("--one-engine", choices=("libcosim", "ecos"), help=argparse.SUPPRESS)
    args = p.parse_args()
    fmu_dir = ROOT / "build"
    ssp = fmu_dir / "SupercavLoop.ssp"
    if args.one_engine:  # a child of on_one_core: the best time only
        run = {"libcosim": lambda: run_libcosim(ssp, args.stop), "ecos": lambda: run_ecos(ssp, args.stop, 1e-3)}
        print(min(run[args.one_engine]() for _ in range(args.repeat)))
        return
    fmu_dir3 = ROOT / "build" / "fmi3"
    if not fmus_are_current(fmu_dir):
        build_fmus(fmu_dir)
    if not fmus_are_current(fmu_dir3, fmi_version=3):
        build_fmus(fmu_dir3, fmi_version=3)
    ssp, _ = write_system_files(fmu_dir, SCENARIO, args.law)
    ssp3, _ = write_system_files(fmu_dir3, SCENARIO, args.law, fmi_version=3)
    s = load_scenario(SCENARIO, [f"simulation.stop={args.stop}"])
    steps = round((s.stop - s.start) / s.step)

    t_mono, mono = best_of(args.repeat, lambda: simulate(s, args.law, "monolithic"))
    without = LOOP.without("sensors")
    t_mono3, _ = best_of(args.repeat, lambda: simulate(s, args.law, "monolithic", loop=without))
    rows = [("monolithic (blocks in-process)", t_mono, None),
            ("  the same without the sensor block", t_mono3, None)]
    loop_s, identical = {}, {}
    for coupling, loop, name, master_loop, fmi in (
            ("gauss-seidel", LOOP, "gauss-seidel", "c", 2),
            ("gauss-seidel", without, "  gauss-seidel without the sensor block", "c", 2),
            ("jacobi", LOOP, "jacobi", "c", 2),
            ("gauss-seidel", LOOP, "gauss-seidel, Python loop (--master python)", "python", 2),
            ("gauss-seidel", without, "  gauss-seidel, Python loop, without the sensor block", "python", 2),
            ("jacobi", LOOP, "jacobi, Python loop", "python", 2),
            ("gauss-seidel", LOOP, "gauss-seidel, FMI 3.0 FMUs (--fmi 3)", "c", 3),
            ("gauss-seidel", LOOP, "gauss-seidel, FMI 3.0 FMUs, Python loop", "python", 3)):
        loops = []

        def cosim(coupling=coupling, loop=loop, master_loop=master_loop, fmi=fmi, loops=loops):
            stats = {}
            out = simulate(s, args.law, "cosim", coupling=coupling, fmu_dir=fmu_dir if fmi == 2 else fmu_dir3,
                           stats=stats, loop=loop, master=master_loop, fmi_version=fmi)
            loops.append(stats["loop_s"])
            return out
        t, out = best_of(args.repeat, cosim)
        if loop is LOOP and coupling == "gauss-seidel":
            identical[f"{master_loop}{'' if fmi == 2 else ', FMI 3.0'}"] = bool((out.data == mono.data).all())
        loop_s[name] = min(loops)
        rows.append((f"project master, {name.strip()}" if loop is LOOP else name, t, min(loops)))
    sensor_cost = loop_s["gauss-seidel"] / loop_s["  gauss-seidel without the sensor block"] - 1
    if not args.skip_external:
        rows.append(("libcosim on SupercavLoop.ssp", min(run_libcosim(ssp, args.stop) for _ in range(args.repeat)),
                     None))
        rows.append(("  the same on one core", on_one_core("libcosim", args.stop, args.repeat), None))
        rows.append(("Ecos on SupercavLoop.ssp", min(run_ecos(ssp, args.stop, s.step) for _ in range(args.repeat)),
                     None))
        rows.append(("  the same on one core", on_one_core("ecos", args.stop, args.repeat), None))
        rows.append(("Ecos on the FMI 3.0 SupercavLoop.ssp", min(run_ecos(ssp3, args.stop, s.step)
                                                                  for _ in range(args.repeat)), None))
        rows.append(("FMPy simulate_ssp", min(run_fmpy_ssp(ssp, args.stop, s.step) for _ in range(args.repeat)), None))

    md = [f"## Engines side by side\n\n`python benchmarks/bench_cosim.py` ({machine()}): paper_step_faults, "
          f"law {args.law}, {steps} steps of {s.step:g} s, best of {args.repeat}. The project's wall time includes "
          "unzipping, loading and initialising the FMUs; its stepping loop alone is what the ratio targets are "
          "about (libcosim, Ecos and FMPy are timed for stepping only).\n",
          "| engine | wall s | us per step | ratio to monolithic | stepping only, us per step | ratio |",
          "|---|---|---|---|---|---|"]
    print(f"paper_step_faults, law {args.law}, {steps} steps of {s.step:g} s, best of {args.repeat}")
    print(f"{'engine':34s} {'wall s':>8s} {'us/step':>8s} {'ratio':>6s}   {'stepping only':>14s}")
    for name, t, loop in rows:
        extra = f"{1e6 * loop / steps:8.1f} us {loop / t_mono:5.2f} x" if loop else ""
        print(f"{name:34s} {t:8.3f} {1e6 * t / steps:8.1f} {t / t_mono:6.2f}   {extra}")
        md.append(f"| {name.strip()} | {t:.3f} | {1e6 * t / steps:.1f} | {t / t_mono:.2f} | "
                  + (f"{1e6 * loop / steps:.1f} | {loop / t_mono:.2f} |" if loop else " | |"))
    same = ", ".join(f"{m} loop {v}" for m, v in identical.items())
    print(f"Gauss-Seidel results identical to the monolithic engine: {same}")
    print(f"the sensor block (every sensor fault off) adds {100 * sensor_cost:.1f} % to the Gauss-Seidel stepping "
          f"(target <= 15 %) and {100 * (t_mono / t_mono3 - 1):.1f} % to the monolithic engine")
    print(f"targets: {TARGETS} (libcosim, Ecos and FMPy are timed for stepping only; the project's wall time "
          "includes loading the FMUs)")
    md.append(f"\nGauss-Seidel results identical to the monolithic engine: {same}. Targets: {TARGETS}. "
              "The sensor block, every sensor fault off, adds "
              f"{100 * sensor_cost:.1f} % to the Gauss-Seidel stepping (target <= 15 %) and "
              f"{100 * (t_mono / t_mono3 - 1):.1f} % to the monolithic engine.\n")

    print("\nFMI calls in a C host (us per call; set = all inputs, get = all outputs; target <= 0.2 us)")
    md += ["## FMI calls in a C host\n\n`benchmarks/fmi_calls.c`, microseconds per call (set = all inputs, "
           "get = all outputs; target <= 0.2 us).\n", "| FMU | fmi2SetReal | inputs | fmi2GetReal | outputs | "
           "fmi2DoStep |", "|---|---|---|---|---|---|"]
    costs = c_call_costs(fmu_dir)
    for model, f in costs.items():
        print(f"  {model:24s} set {f['set']:6.3f} ({f['n_in']} values)  get {f['get']:6.3f} ({f['n_out']} values)"
              f"  doStep {f['step']:6.2f}")
        md.append(f"| {model} | {f['set']:.3f} | {f['n_in']} | {f['get']:.3f} | {f['n_out']} | {f['step']:.2f} |")
    for model in [m for m in costs if m.endswith(" + estimator")]:
        plain, with_estimator = costs[model.removesuffix(" + estimator")]["step"], costs[model]["step"]
        line = (f"The state estimator (as realistic_sensors sets it) adds {100 * (with_estimator / plain - 1):.0f} % "
                f"to the controller's fmi2DoStep ({plain:.2f} -> {with_estimator:.2f} us; target <= 30 %).")
        print("  " + line)
        md.append(f"\n{line}")

    c_per_step, c_loop_us = c_loop_breakdown(s, args.law, fmu_dir, steps)
    print(f"\nWhere a step of the C loop goes (us per step; each FMI call timed in C: the loop took {c_loop_us:.1f} us "
          f"a step so, against {1e6 * loop_s['gauss-seidel'] / steps:.1f} untimed)")
    md += [f"\n## Where a step of the C loop goes\n\nMicroseconds per step, Gauss-Seidel, each FMI call timed in "
           f"stepper.c (the loop took {c_loop_us:.1f} us a step so, against {1e6 * loop_s['gauss-seidel'] / steps:.1f} "
           "untimed). A doStep is the FMU's model in Python plus the call into it; an fmi2GetReal includes the "
           "re-read, after the inputs are set, of outputs with direct feedthrough (the plant's alpha_c and alpha_f), "
           "which runs the FMU's output function in Python; the rest is the C loop's own work and its return to "
           "Python between chunks.\n", "| instance | call | us per step |", "|---|---|---|"]
    for (inst, function), us in c_per_step.items():
        print(f"  {inst:10s} {function:16s} {us:6.2f}")
        md.append(f"| {inst} | {function} | {us:.2f} |")
    in_calls = sum(c_per_step.values())
    print(f"  {'all FMI calls':27s} {in_calls:6.2f}; the rest {c_loop_us - in_calls:6.2f}; the monolithic step "
          f"{1e6 * t_mono / steps:.2f}")
    do_step_us = sum(v for k, v in c_per_step.items() if k[1] == 'fmi2DoStep')
    md.append(f"\nAll FMI calls {in_calls:.2f} us, of which doStep {do_step_us:.2f} us; "
              f"the rest {c_loop_us - in_calls:.2f} us; the monolithic step {1e6 * t_mono / steps:.2f} us.")

    per_step, loop_us = gauss_seidel_breakdown(s, args.law, fmu_dir, steps)
    python_untimed = 1e6 * loop_s["gauss-seidel, Python loop (--master python)"] / steps
    print(f"\nWhere a step of the Python loop goes (us per step, each call timed: the loop took {loop_us:.1f} us a "
          f"step so, against {python_untimed:.1f} untimed)")
    md += [f"\n## Where a step of the Python loop goes\n\n`--master python`, microseconds per step, each call timed "
           f"(which adds about 1 us a call: the loop took {loop_us:.1f} us a step so, against {python_untimed:.1f} "
           "untimed).\n", "| instance | call | us per step |", "|---|---|---|"]
    for (inst, kind), us in sorted(per_step.items()):
        print(f"  {inst:10s} {kind:16s} {us:6.2f}")
        md.append(f"| {inst} | {kind} | {us:.2f} |")
    timed = sum(per_step.values())
    print(f"  {'all FMI calls and copies':27s} {timed:6.2f}; the master's loop around them {loop_us - timed:6.2f}; "
          f"the monolithic step {1e6 * t_mono / steps:.2f}")
    md.append(f"\nAll FMI calls and copies {timed:.2f} us; the master's loop around them {loop_us - timed:.2f} us; "
              f"the monolithic step {1e6 * t_mono / steps:.2f} us.")
    if args.markdown:
        write_section(args.markdown, "bench_cosim", "\n".join(md))


if __name__ == "__main__":
    main()
