"""Hardening: a vehicle leaving the model's envelope as an outcome, atomic results under SIGKILL, the one value
rule.  (The FMUs' own hardening, both versions: tests/fmi/.)"""
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from paths import ROOT

from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import Diverged, simulate

FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"


# ---------------------------------------------------------------------------------------------
# Divergence is an outcome
# ---------------------------------------------------------------------------------------------
LIMITS_25 = ["faults.fin.u_max=0.4363", "faults.cavitator.u_max=0.4363"]
LIMITS_50 = ["faults.fin.u_max=0.8727", "faults.cavitator.u_max=0.8727"]


def test_a_vehicle_that_leaves_the_envelope_is_reported_the_same_by_both_engines(fmus):
    s = load_scenario(FAULTS, LIMITS_25)
    fmu_dir = Path(fmus["SupercavitatingVehicle"]).parent
    with pytest.raises(Diverged) as mono:
        simulate(s, "ftc", "monolithic")
    with pytest.raises(Diverged) as co:
        simulate(s, "ftc", "cosim", fmu_dir=fmu_dir)
    assert mono.value.time == co.value.time and 0.0 < mono.value.time < 1.0
    assert "immersion h" in mono.value.reason and mono.value.reason == co.value.reason
    a, b = mono.value.trajectory, co.value.trajectory
    assert a.data.shape == b.data.shape and np.array_equal(a.data, b.data)  # up to t_k, bit for bit
    assert a.time[-1] < mono.value.time


@pytest.mark.parametrize("engine", ["monolithic", "cosim"])
@pytest.mark.parametrize("limits", [LIMITS_25, LIMITS_50], ids=["25deg", "50deg"])
def test_run_writes_everything_and_exits_3_when_a_vehicle_diverges(tmp_path, fmus, engine, limits):
    """Both findings of the issue: 50 deg limits ended in a traceback (math domain error), 25 deg in a
    'finished' run 8,783 m off."""
    fmu_dir = Path(fmus["SupercavitatingVehicle"]).parent
    sets = [a for kv in limits for a in ("--set", kv)]
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(tmp_path), "--engine",
                        engine, "--fmu-dir", str(fmu_dir), "--quiet", *sets], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if line.startswith("diverged:")]
    assert len(lines) == 2 and all("immersion h" in line for line in lines), r.stderr
    m = json.loads((tmp_path / "paper_step_faults" / "metrics.json").read_text())
    for law in ("ftc", "backstepping"):
        entry = m["laws"][law]
        assert entry["outcome"] == "diverged" and entry["diverged_at"] > 0 and "limit" in entry["reason"]
        rows = np.loadtxt(tmp_path / "paper_step_faults" / f"{law}.csv", delimiter=",", skiprows=1, ndmin=2)
        assert rows[-1, 0] < entry["diverged_at"] and np.all(np.isfinite(rows))


def test_a_run_that_stays_in_the_envelope_says_ok(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(tmp_path), "--engine",
                        "monolithic", "--quiet", "--set", "simulation.stop=1.0"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "paper_step_faults" / "metrics.json").read_text())
    assert {law: e["outcome"] for law, e in m["laws"].items()} == {"ftc": "ok", "backstepping": "ok"}


# ---------------------------------------------------------------------------------------------
# Atomic results
# ---------------------------------------------------------------------------------------------
def test_results_survive_a_sigkill_mid_run_and_the_leftovers_are_cleaned(tmp_path):
    out = tmp_path / "out"
    base = [sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(out), "--engine", "monolithic",
            "--quiet"]
    r = subprocess.run(base + ["--set", "simulation.stop=0.5"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    folder = out / "paper_step_faults"
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    # a long run, killed once it is writing (the temporary folder exists) or, failing that, mid-simulation
    proc = subprocess.Popen(base + ["--set", "simulation.stop=40.0"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(p.name.startswith(".paper_step_faults.") for p in out.iterdir()):
        if proc.poll() is not None:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # the previous results, intact
    assert [p.name for p in out.iterdir() if not p.name.startswith(".")] == ["paper_step_faults"]
    r = subprocess.run(base + ["--set", "simulation.stop=0.2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["paper_step_faults"]  # leftovers of the killed run gone


def test_the_one_value_rule_on_hand_made_declarations():
    """model/specs.py real_value_error: the rule the parameters' check, the slave's inputs and states and the
    FMUs' C side (held to it by tests/fmi/test_fmi_call_sequences.py) share."""
    from supercav_cosim.model.specs import ParameterError, ParameterSpec, SignalSpec, real_value_error
    rate = ParameterSpec("rate", float, math.inf, "a rate limit", "rad/s", min=0.0, min_exclusive=True,
                         allow_inf=True)
    gain = ParameterSpec("gain", float, 1.0, "a gain", min=0.5, max=2.0)
    flag = ParameterSpec("enabled", bool, False, "a switch")
    z = SignalSpec("z", "a depth", "m")
    assert [real_value_error(rate, v) for v in (1.0, math.inf, 0.0, -1.0, -math.inf, math.nan)] == [
        None, None, "must be > 0", "must be > 0", "must be finite", "NaN is not allowed"]
    assert [real_value_error(gain, v) for v in (0.5, 2.0, 0.49, 2.01, math.inf)] == [
        None, None, "must be >= 0.5", "must be <= 2", "must be finite"]
    assert [real_value_error(flag, v) for v in (0.0, 1.0, 0.5)] == [None, None, "expected a boolean"]
    assert [real_value_error(z, v) for v in (-1e9, 1e9, math.inf)] == [None, None, "must be finite"]
    # and the parameters' check says the same
    with pytest.raises(ParameterError, match="must be > 0"):
        rate.check(0.0)
