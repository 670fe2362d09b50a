"""Hardening: a vehicle leaving the model's envelope as an outcome, no leak per instantiation, atomic results
under SIGKILL.  (The FMI state machines of both versions: test_fmi_state_machine.py.)"""
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmi_helpers import FMI_VERSIONS, Instance, Instance3
from fmpy import extract, read_model_description
from paths import ROOT

from supercav_cosim.cosim.fmi2 import FMI2_OK
from supercav_cosim.loop import Diverged, simulate
from supercav_cosim.scenario import load_scenario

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
# Memory
# ---------------------------------------------------------------------------------------------
#: one cycle's life cycle calls, by FMI version (fmpy's FMU2Slave, FMU3Slave)
_CYCLE = {2: ("FMU2Slave", "f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()"),
          3: ("FMU3Slave", "f.instantiate(); f.enterInitializationMode(startTime=0.0)")}


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", ["SupercavitatingVehicle", "SensorFaultInjector"])
def test_instantiate_and_free_in_a_loop_keeps_memory_flat(fmus_of, tmp_path, model, version):
    """Measured before the fix: 11 KB a cycle (6.4 KB with C-side values), from pythonfmu's findClass running the
    slave module again on every fmi2Instantiate.  Budget: 1 KB a cycle (the issue's 10 MB for 10,000)."""
    slave, start = _CYCLE[version]
    script = tmp_path / "cycles.py"
    script.write_text("\n".join([
        "import gc, sys, tempfile",
        "from fmpy import extract, read_model_description",
        f"from fmpy.fmi{version} import {slave}",
        f"path = {str(fmus_of[version][model])!r}",
        "md = read_model_description(path); d = extract(path, tempfile.mkdtemp())",
        "def rss():",
        "    return int(open('/proc/self/statm').read().split()[1]) * 4096",
        "def cycle():",
        f"    f = {slave}(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,",
        "                  instanceName='x')",
        f"    {start}",
        "    f.exitInitializationMode()",
        "    for k in range(10): f.doStep(k * 1e-3, 1e-3)",
        "    f.terminate(); f.freeInstance()",
        "for _ in range(200): cycle()",
        "gc.collect(); before = rss()",
        "for _ in range(2000): cycle()",
        "gc.collect(); print(rss() - before)",
    ]))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    growth = int(r.stdout.split()[-1])
    assert growth <= 2000 * 1024, f"{growth / 2000:.0f} bytes a cycle"


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("folder", ["a b", "ü#x", "a%41b"])
def test_an_fmu_in_a_folder_whose_uri_must_be_encoded_instantiates(fmus_of, version, folder, tmp_path):
    """fmpy hands an FMI 2.0 FMU its resources as a percent-encoded URI (file:///.../%C3%BC%23x/resources);
    pythonfmu's export library decodes only %20, did not find its slave module and dereferenced a NULL class
    (a segmentation fault of the host, found while testing FMI 3.0; every folder here crashed it but "a b").
    The runtime now decodes the URI itself (FMI 3.0 passes a plain path)."""
    path = fmus_of[version]["SupercavitatingVehicle"]
    unzipped = extract(str(path), str(tmp_path / folder))
    inst = (Instance if version == 2 else Instance3)(path, unzip_dir=unzipped)
    if version == 2:
        inst.initialize()
        inst.fmu.doStep(0.0, 1e-3)
    else:
        inst.initialize()
        assert inst.step(0.0, 1e-3)[0] == FMI2_OK
    inst.free()


def _refused_instantiation(md, guid: str, unzipped: str, version: int) -> list[str]:
    """Instantiate the FMU unzipped in ``unzipped`` with ``guid`` through fmpy, which must fail; the messages it
    logged (an FMI 2.0 message is a format string, '%' doubled, which fmpy passes on unformatted)."""
    logged = []
    if version == 2:
        from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        fmu = FMU2Slave(guid=guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="x")
        logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: logged.append(message.decode()))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = (
            logger, defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory)
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(callbacks=callbacks)
        return [m.replace("%%", "%") for m in logged]
    from fmpy.fmi3 import FMU3Slave
    fmu = FMU3Slave(guid=guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, message: logged.append(message.decode()))
    return logged


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_an_fmu_in_a_folder_named_with_percent_20_is_refused_with_a_message(fmus_of, version, tmp_path):
    """A literal "%20" in the folder's name: pythonfmu would read it as a space, whatever it is given, so the
    runtime refuses the instantiation, says why, and the host goes on (it crashed before)."""
    path = fmus_of[version]["SupercavitatingVehicle"]
    unzipped = extract(str(path), str(tmp_path / "a%20b"))
    md = read_model_description(str(path))
    logged = _refused_instantiation(md, md.guid, unzipped, version)
    assert any('has "%20" in its name' in m and "unzip the FMU elsewhere" in m for m in logged), logged


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_an_instantiation_with_another_builds_guid_is_refused_with_a_message(fmus_of, version, tmp_path):
    """The GUID (FMI 3.0: the instantiation token) says which modelDescription.xml the host read; one of another
    build is refused, as the Reference-FMUs refuse theirs (pythonfmu does not check it: the FMU ran)."""
    path = fmus_of[version]["SensorFaultInjector"]
    unzipped = extract(str(path), str(tmp_path / "fmu"))
    md = read_model_description(str(path))
    logged = _refused_instantiation(md, "{00000000-0000-0000-0000-000000000000}", unzipped, version)
    assert any(f"is not this FMU's, {md.guid}" in m for m in logged), logged
    # the right one still instantiates
    inst = (Instance if version == 2 else Instance3)(path, unzip_dir=unzipped)
    inst.free()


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
    FMUs' C side (held to it by tests/test_fmi_call_sequences.py) share."""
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
