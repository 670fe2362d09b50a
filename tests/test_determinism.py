"""Determinism and long runs: every scenario, run twice in two processes with different PYTHONHASHSEED, writes
the same bytes; a long co-simulation stays finite and its memory grows only with the table it records."""
import os
import subprocess
import sys
from pathlib import Path

from paths import ROOT

from supercav_cosim.loop.scenario import load_scenario

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def test_every_scenario_is_bit_identical_across_processes_and_hash_seeds(tmp_path, fmus):
    fmu_dir = Path(fmus["SupercavitatingVehicle"]).parent
    procs = []
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        procs.append(subprocess.Popen([sys.executable, "-m", "supercav_cosim.run", *map(str, SCENARIOS), "--out",
                                       str(tmp_path / seed), "--fmu-dir", str(fmu_dir), "--quiet"], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    files = sorted(p.relative_to(tmp_path / "1") for p in (tmp_path / "1").rglob("*.csv"))
    assert len(files) == sum(len(load_scenario(s).laws) for s in SCENARIOS)
    for f in files:
        assert (tmp_path / "1" / f).read_bytes() == (tmp_path / "2" / f).read_bytes(), f


def test_a_long_co_simulation_stays_finite_and_its_memory_is_the_table(fmus, tmp_path):
    """paper_tracking_faults for 120 s (120,000 steps) through the FMUs: finite, and the process grows by no more
    than the recorded table (twice: the per-buffer records and the assembled array) and 30 MB (benchmarks/soak.py
    runs the issue's 600 s)."""
    fmu_dir = Path(fmus["SupercavitatingVehicle"]).parent
    script = tmp_path / "long.py"
    script.write_text("\n".join([
        "import resource, sys, numpy as np",
        "from supercav_cosim.loop.simulation import simulate",
        "from supercav_cosim.loop.scenario import load_scenario",
        f"s = load_scenario({str(ROOT / 'scenarios' / 'paper_tracking_faults.toml')!r}, ['simulation.stop=120.0'])",
        "simulate(s, 'ftc', 'cosim', fmu_dir=sys.argv[1])  # warm: FMUs loaded once",
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss",
        "tr = simulate(s, 'ftc', 'cosim', fmu_dir=sys.argv[1])",
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss",
        "print(bool(np.all(np.isfinite(tr.data))), tr.data.nbytes, (after - before) * 1024, len(tr.time))",
    ]))
    r = subprocess.run([sys.executable, str(script), str(fmu_dir)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    finite, table, growth, rows = r.stdout.split()
    assert finite == "True" and int(rows) == 120001
    assert int(growth) <= 2 * int(table) + 30 * 2**20, (growth, table)
