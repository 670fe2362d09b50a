"""The loop's FMUs: valid, equal to the library, robust to bad input, independent, resettable, restorable."""
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_helpers import BLOCKS, FMI_VERSIONS, INSTANCE, MODELS, REAL, Instance
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from paths import ROOT

from supercav_cosim.cosim.status import FMI2_ERROR, FMI2_OK
from supercav_cosim.loop.fmus import fmus_are_current
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.model.plant import rk4_step
from supercav_cosim.model.vehicle import VehicleParams


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validator_finds_no_problem(fmus, model):
    assert validate_fmu(str(fmus[model])) == []


@pytest.mark.parametrize("model", MODELS)
def test_model_description_is_complete(fmus, model):
    md = read_model_description(str(fmus[model]))
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.defaultExperiment.stopTime == "20.0" or float(md.defaultExperiment.stopTime) == 20.0
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real" and v.name not in ("m", "n", "C_x0", "sigma") and v.causality != "local":
            assert v.unit in units or v.unit == "1", v.name
    by_name = {v.name: v for v in md.modelVariables}
    assert {u.variable.name for u in md.outputs} == {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.initialUnknowns} == {u.variable.name for u in md.outputs}
    if model == "SupercavitatingVehicle":
        assert by_name["V"].unit == "m/s" and float(by_name["V"].min) == 0.1
        assert by_name["theta"].unit == "rad"
        deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
        assert deps["alpha_c"] == ["delta_c"] and deps["alpha_f"] == ["delta_f"] and deps["z"] == []
    if model == "ActuatorFaultInjector":
        assert by_name["fin.u_max"].start == "INF"


def test_build_marks_fmus_current_and_is_fast(fmus):
    assert fmus_are_current(Path(fmus["SupercavitatingVehicle"]).parent)
    names = zipfile.ZipFile(fmus["SupercavitatingVehicle"]).namelist()
    assert "binaries/linux64/SupercavitatingVehicle.so" in names
    assert "binaries/linux64/SupercavitatingVehicle-pythonfmu.so" in names
    assert not any(n.startswith("resources/supercav_cosim/") for n in names)  # vendored under a hashed name


# ---------------------------------------------------------------------------------------------
# Each FMU alone against the library
# ---------------------------------------------------------------------------------------------
def test_plant_fmu_equals_the_library(fmus):
    x0 = {"theta0": -0.0174533, "w0": 3.0, "q0": 0.0174533}
    inp = np.array([(0.0, 0.1, -0.03), (1.0, 0.1, -0.03)],
                   dtype=[("time", float), ("delta_f", float), ("delta_c", float)])
    r = simulate_fmu(str(fmus["SupercavitatingVehicle"]), stop_time=0.5, step_size=0.01, output_interval=0.01,
                     input=inp, start_values={**x0, "substeps": 2}, output=["z", "theta", "w", "q"])
    x = (0.0, x0["theta0"], x0["w0"], x0["q0"])
    expected = [x]
    for _ in range(50):
        x = rk4_step(x, 0.1, -0.03, 0.01, 2, VehicleParams(), "paper")
        expected.append(x)
    got = np.column_stack([r[c] for c in ("z", "theta", "w", "q")])
    # fmpy accumulates its communication times, so h differs from 0.01 in the last bits: round-off, ~1e-12
    assert np.max(np.abs(got - np.array(expected))) < 1e-11


@pytest.fixture(scope="module")
def reference_run():
    s = load_scenario(ROOT / "scenarios" / "paper_step_faults.toml", ["simulation.stop=6.0"])
    return s, simulate(s, "ftc", "monolithic")


def _table(traj, columns, names):
    n = len(traj.time) - 1  # the inputs at the communication points t_0 .. t_{N-1}
    dtype = [("time", float)] + [(nm, float) for nm in names]
    rows = [tuple([traj.time[k]] + [traj[c][k] for c in columns]) for k in range(n)]
    rows.append(tuple([traj.time[-1]] + [traj[c][-1] for c in columns]))
    return np.array(rows, dtype=dtype)


def test_controller_fmu_equals_the_library(fmus, reference_run):
    """Fed with the monolithic run's states, the controller FMU computes the same commands.  fmpy records the
    outputs after each doStep(t_k, h): the command held over [t_k, t_k+1], i.e. the library's sample at t_k."""
    s, tr = reference_run
    params = {k: v for k, v in s.component_parameters("ftc")["controller"].items()}
    inp = _table(tr, ["plant.z", "plant.theta", "plant.w", "plant.q"], ["z", "theta", "w", "q"])
    out = ["delta_f_cmd", "delta_c_cmd", "rho_hat_1", "rho_hat_2", "epsilon", "z_d"]
    r = simulate_fmu(str(fmus["AdaptiveFTCController"]), stop_time=6.0, step_size=1e-3, output_interval=1e-3,
                     input=inp, start_values=params, output=out)
    for name in out:
        fmu_values = r[name][1:]
        lib_values = tr[f"controller.{name}"][:-1]
        assert np.max(np.abs(fmu_values - lib_values)) <= 1e-9 * max(1.0, np.max(np.abs(lib_values))), name


def test_fault_fmu_equals_the_library(fmus, reference_run):
    s, tr = reference_run
    params = s.component_parameters("ftc")["faults"]
    params = {k: v for k, v in params.items() if not (isinstance(v, float) and math.isinf(v))}
    inp = _table(tr, ["controller.delta_f_cmd", "controller.delta_c_cmd"], ["delta_f_cmd", "delta_c_cmd"])
    r = simulate_fmu(str(fmus["ActuatorFaultInjector"]), stop_time=6.0, step_size=1e-3, output_interval=1e-3,
                     input=inp, start_values=params, output=["delta_f", "delta_c", "g_f", "d_c"])
    for name in ["delta_f", "delta_c", "g_f", "d_c"]:
        assert np.max(np.abs(r[name][1:] - tr[f"faults.{name}"][:-1])) < 1e-12, name


# ---------------------------------------------------------------------------------------------
# A host with no Python in it
# ---------------------------------------------------------------------------------------------
def run_c_host(c_host, fmu, *commands):
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    try:
        # a native tool started from a desktop: no PYTHONPATH, no PYTHONHOME, a minimal PATH
        r = subprocess.run([str(c_host), d, md.coSimulation.modelIdentifier, md.guid, *map(str, commands)],
                           env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=120)
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return r, {v.name: v.valueReference for v in md.modelVariables}


def _gets(stdout):
    return {int(p[1]): (int(p[2]), float(p[3])) for p in (line.split() for line in stdout.splitlines())
            if p[0] == "get"}


def test_stock_export_library_alone_fails_in_a_c_host(fmus, c_host):
    """The trap the shim exists for: pythonfmu's export library, loaded directly, needs libpython's symbols."""
    r, _ = run_c_host(c_host, fmus["SupercavitatingVehicle"])
    assert "dlopen ok" in r.stdout
    md = read_model_description(str(fmus["SupercavitatingVehicle"]))
    d = extract(str(fmus["SupercavitatingVehicle"]))
    try:
        r = subprocess.run([str(c_host), d, "SupercavitatingVehicle-pythonfmu", md.guid], env={"PATH": "/usr/bin:/bin"},
                           capture_output=True, text=True, timeout=60)
    finally:
        shutil.rmtree(d, ignore_errors=True)
    assert "undefined symbol: _Py" in r.stdout


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_plant_runs_in_a_c_host(fmus_of, version, c_host):
    """Steps in a process with no Python and no PYTHON* variables; the plant imports math, an extension module
    of this interpreter (lib-dynload), so the libpython the shim loads is visible to extension modules too."""
    fmus = fmus_of[version]
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus["SupercavitatingVehicle"])).modelVariables}
    r, _ = run_c_host(c_host, fmus["SupercavitatingVehicle"], "instantiate", "p", "set", vr["theta0"], -0.0174533,
                      "set", vr["w0"], 3.0, "set", vr["q0"], 0.0174533, "init", 0, "set", vr["delta_f"], 0.1,
                      "set", vr["delta_c"], -0.03,
                      "step", 50, 0.01, *sum((["get", vr[n]] for n in ("z", "theta", "w", "q")), []), "free")
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"dlopen ok fmi{version}" in r.stdout and "step 0" in r.stdout
    x = (0.0, -0.0174533, 3.0, 0.0174533)
    for _ in range(50):
        x = rk4_step(x, 0.1, -0.03, 0.01, 1, VehicleParams(), "paper")
    got = _gets(r.stdout)
    for name, expected in zip(("z", "theta", "w", "q"), x):
        status, value = got[vr[name]]
        assert status == FMI2_OK and math.isfinite(value) and value == pytest.approx(expected, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("model,inputs,outputs", [
    ("AdaptiveFTCController", {"z": 0.0, "theta": -0.0174533, "w": 3.0, "q": 0.0174533},
     ["delta_f_cmd", "delta_c_cmd", "rho_hat_1", "epsilon"]),
    ("ActuatorFaultInjector", {"delta_f_cmd": 0.2, "delta_c_cmd": -0.1}, ["delta_f", "delta_c", "g_f"]),
])
@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_controller_and_faults_run_in_a_c_host(fmus_of, version, c_host, model, inputs, outputs):
    fmus = fmus_of[version]
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus[model])).modelVariables}
    cmds = ["instantiate", "a", "init", 0]
    for n, v in inputs.items():
        cmds += ["set", vr[n], v]
    cmds += ["step", 100, 0.001] + sum((["get", vr[n]] for n in outputs), []) + ["free"]
    r, _ = run_c_host(c_host, fmus[model], *cmds)
    assert r.returncode == 0, r.stdout + r.stderr
    got = _gets(r.stdout)
    assert all(got[vr[n]][0] == 0 and math.isfinite(got[vr[n]][1]) for n in outputs), r.stdout
    if model == "ActuatorFaultInjector":
        assert got[vr["delta_f"]][1] == 0.2


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_nan_input_in_a_c_host_is_an_error_that_is_logged(fmus_of, version, c_host):
    fmus = fmus_of[version]
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus["SupercavitatingVehicle"])).modelVariables}
    r, _ = run_c_host(c_host, fmus["SupercavitatingVehicle"], "instantiate", "p", "init", 0, "set", vr["delta_f"],
                      "nan", "set", vr["delta_c"], "inf", "step", 1, 0.01, "free")
    assert r.returncode == 0
    assert f"set {vr['delta_f']} 3" in r.stdout and f"set {vr['delta_c']} 3" in r.stdout  # fmi2Error, fmi3Error
    assert "log 3 logStatusError input delta_f = nan" in r.stdout
    assert "step 0" in r.stdout and "free" in r.stdout  # the instance goes on with the previous inputs


# ---------------------------------------------------------------------------------------------
# Error paths, instances, reset, state
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_nan_input_is_an_error_not_fatal(fmus_of, version):
    p = INSTANCE[version](fmus_of[version]["SupercavitatingVehicle"])
    p.initialize()
    with pytest.raises(FMICallException) as e:
        p.set(delta_f=math.nan)
    assert e.value.status == FMI2_ERROR   # fmi3Error: the same code
    assert p.errors() == ["input delta_f = nan: not finite; the previous value 0 is kept"]
    p.do_step(0.0, 0.01)  # still usable
    assert all(math.isfinite(v) for v in p.get("z", "theta", "w", "q"))
    p.free()


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model,name,value", [
    ("SupercavitatingVehicle", "sigma", -0.03), ("SupercavitatingVehicle", "V", math.inf),
    ("SupercavitatingVehicle", "m", -1.0),
    ("AdaptiveFTCController", "kappa1_1", 0.0), ("AdaptiveFTCController", "nominal.L", -1.0),
    ("ActuatorFaultInjector", "fin.u_max", -0.1),
])
def test_out_of_range_parameter_is_rejected_with_its_name(fmus_of, version, model, name, value):
    inst = INSTANCE[version](fmus_of[version][model])
    inst.enter_initialization()
    with pytest.raises(FMICallException) as e:
        inst.set(**{name.replace(".", "__"): value})
    assert e.value.status == FMI2_ERROR
    assert len(inst.errors()) == 1 and inst.errors()[0].startswith(f"parameter {name} = ")
    assert inst.errors()[0].endswith("; value not applied")
    inst.exit_initialization()  # the bad value was not applied: defaults are valid
    inst.free()


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_inconsistent_parameters_fail_initialisation_with_error(fmus_of, version):
    p = INSTANCE[version](fmus_of[version]["SupercavitatingVehicle"])
    p.enter_initialization()
    p.set(R=0.2)  # in range on its own, wider than the cavity R_c = 0.0902 m
    with pytest.raises(FMICallException) as e:
        p.exit_initialization()
    assert e.value.status == FMI2_ERROR
    assert any("parameter R = 0.2" in m and "cavity radius" in m for m in p.errors())
    with pytest.raises(FMICallException) as e:
        p.do_step(0.0, 0.01)
    assert e.value.status == FMI2_ERROR
    assert f"fmi{version}DoStep is not allowed in state error" in p.errors()[-1]
    p.free()  # the host can free the instance afterwards


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_fault_window_with_end_before_onset_fails_initialisation(fmus_of, version):
    f = INSTANCE[version](fmus_of[version]["ActuatorFaultInjector"])
    f.enter_initialization()
    f.set(fin__bias__onset=5.0, fin__bias__end=4.0)
    with pytest.raises(FMICallException):
        f.exit_initialization()
    assert any("fin.bias.end" in m for m in f.errors())
    f.free()


def test_logging_honours_set_debug_logging_and_categories(fmus):
    p = Instance(fmus["ActuatorFaultInjector"], logging_on=False)
    p.initialize()
    p.fmu.setDebugLogging(True, ["logStatusWarning"])
    with pytest.raises(FMICallException):
        p.set(delta_f_cmd=math.inf)
    # errors are always reported, whatever the categories
    assert len(p.errors()) == 1 and p.log[-1][1] == "logStatusError"
    p.free()


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("t,h,expected", [
    (0.5, 0.01, "expected currentCommunicationPoint = 0.01 but was 0.5"),
    (0.0, 0.01, "expected currentCommunicationPoint = 0.01 but was 0.0"),
    (0.01, 0.0, "communicationStepSize must be finite and > 0 but was 0.0"),
    (0.01, -0.01, "communicationStepSize must be finite and > 0 but was -0.01"),
    (0.01, math.nan, "communicationStepSize must be finite and > 0 but was nan"),
    (0.01, math.inf, "communicationStepSize must be finite and > 0 but was inf"),
    (math.nan, 0.01, "expected currentCommunicationPoint = 0.01 but was nan"),
])
def test_do_step_at_another_time_or_with_a_bad_step_is_refused_with_both_numbers(fmus_of, version, model, t, h,
                                                                                 expected):
    """As the Modelica Reference-FMUs do: an error (fmi2Error, fmi3Error), a message with the numbers that names
    the version's call; the state is untouched, so the right step still runs and gives what an uninterrupted run
    gives."""
    inst, ref = (INSTANCE[version](fmus_of[version][model], name) for name in ("a", "b"))
    for i in (inst, ref):
        i.initialize()
        i.do_step(0.0, 0.01)
    with pytest.raises(FMICallException) as e:
        inst.do_step(t, h)
    assert e.value.status == FMI2_ERROR
    assert any(expected in m and f"fmi{version}DoStep" in m for m in inst.errors()), inst.errors()
    outs = [v.name for v in inst.md.modelVariables if v.causality == "output" and v.type == REAL[version]]
    inst.do_step(0.01, 0.01)
    ref.do_step(0.01, 0.01)
    assert inst.get(*outs) == ref.get(*outs)
    inst.free()
    ref.free()


def test_do_step_accepts_a_host_clock_a_few_ulps_off(fmus):
    """A host that adds h each step (Ecos) or converts integer nanoseconds (libcosim) is a few ulps away from
    the FMU's own t + h: that is the same communication point."""
    p = Instance(fmus["SupercavitatingVehicle"])
    p.initialize()
    t = 0.0
    for k in range(1000):
        p.fmu.doStep(t, 0.001)
        t = (k + 1) * 0.001  # differs from the accumulated sum by up to a few ulps
    assert p.errors() == []
    p.free()


def test_vendored_code_is_model_copied_whole_plus_the_slave(fmus):
    """Each FMU carries model/ byte for byte and the slave base; the slave module differs from fmu_src/ only by
    the package name in its imports."""
    from supercav_cosim.fmi.packaging import vendored_files
    for model, path in fmus.items():
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            package = next(n.split("/")[1] for n in names if n.startswith("resources/_supercav_"))
            vendored = sorted(n[len(f"resources/{package}/"):] for n in names
                              if n.startswith(f"resources/{package}/") and not n.endswith("/"))
            assert vendored == sorted(rel for _, rel in vendored_files())
            for src, rel in vendored_files():
                assert z.read(f"resources/{package}/{rel}") == src.read_bytes(), rel
            module = z.read("resources/slavemodule.txt").decode().strip()
            slave_text = z.read(f"resources/{module}.py").decode()
        original = next(p for p in (ROOT / "fmu_src").glob("*.py") if f"class {model}(" in p.read_text())
        assert slave_text == original.read_text().replace("supercav_cosim.", f"{package}.")


def test_many_instantiations_keep_the_slave_module_alive(fmus, tmp_path):
    """pythonfmu's export library drops a reference to the slave module's globals on every fmi2Instantiate;
    without the slave base's compensation (fmi/slave.py) the module's __dict__ is freed and the garbage
    collector crashes the process within a few instantiations."""
    script = tmp_path / "cycles.py"
    script.write_text("\n".join([
        "import gc, sys",
        f"sys.path.insert(0, {str(ROOT / 'tests')!r})",
        "from fmi_helpers import Instance",
        f"for path in {[str(fmus[m]) for m in MODELS]!r}:",
        "    for k in range(40):",
        "        i = Instance(path)",
        "        i.initialize()",
        "        i.fmu.doStep(0.0, 0.001)",
        "        i.free()",
        "        gc.collect()",
        "print('ok')",
    ]))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stdout[-500:], r.stderr[-2000:])


def test_two_instances_in_one_process_are_independent(fmus):
    a = Instance(fmus["SupercavitatingVehicle"], "a")
    b = Instance(fmus["SupercavitatingVehicle"], "b")
    a.initialize(w0=3.0)
    b.initialize(w0=-1.0, V=60.0)
    for inst in (a, b):
        inst.set(delta_f=0.1, delta_c=-0.03)
    for k in range(20):
        a.fmu.doStep(k * 0.01, 0.01)
        b.fmu.doStep(k * 0.01, 0.01)
    xa, xb = (0.0, 0.0, 3.0, 0.0), (0.0, 0.0, -1.0, 0.0)
    for _ in range(20):
        xa = rk4_step(xa, 0.1, -0.03, 0.01, 1, VehicleParams(), "paper")
        xb = rk4_step(xb, 0.1, -0.03, 0.01, 1, VehicleParams(V=60.0), "paper")
    assert a.get("z", "theta", "w", "q") == pytest.approx(xa, rel=1e-12)
    assert b.get("z", "theta", "w", "q") == pytest.approx(xb, rel=1e-12)
    a.free()
    b.free()
    # and the values the shim holds on the C side: parameters, inputs, outputs; freeing one leaves the other's
    a = Instance(fmus["ActuatorFaultInjector"], "a")
    b = Instance(fmus["ActuatorFaultInjector"], "b")
    a.initialize(fin__u_max=0.2)
    b.initialize()
    a.set(delta_f_cmd=0.5, delta_c_cmd=0.1)
    b.set(delta_f_cmd=-0.3, delta_c_cmd=0.0)
    assert a.get("fin.u_max", "delta_f_cmd") == [0.2, 0.5]
    assert b.get("fin.u_max", "delta_f_cmd") == [math.inf, -0.3]
    a.fmu.doStep(0.0, 0.01)
    b.fmu.doStep(0.0, 0.01)
    assert a.get("delta_f") == [0.2] and b.get("delta_f") == [-0.3]
    a.free()
    assert b.get("delta_f_cmd") == [-0.3]
    b.free()


def test_fmus_load_one_after_another_in_a_fresh_process(fmus):
    """fmpy's simulate_fmu extracts an FMU to a temporary folder and deletes it afterwards.  Each FMU must
    still load after that: its Python modules must not be shared by name with an FMU loaded before it."""
    script = "; ".join([
        "import sys, numpy as np",
        "from fmpy import simulate_fmu",
        *[f"r = simulate_fmu({str(fmus[m])!r}, stop_time=0.01, step_size=0.001)" for m in MODELS * 2],
        "print('ok', len(r))",
    ])
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("ok")


def _child_error(stderr: str) -> str:
    """The child's own error (its traceback) out of valgrind's report, else the report's end."""
    lines = [line for line in stderr.splitlines() if not line.startswith("==")]
    start = next((i for i, line in enumerate(lines) if line.startswith("Traceback")), None)
    return "\n".join(lines[start:]) if start is not None else stderr[-3000:]


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_no_use_after_free_at_process_exit(fmus, tmp_path):
    """pythonfmu 0.7's export library resets its static interpreter state in a library destructor that runs
    after the state was destroyed, a use-after-free that corrupted the heap at exit now and then.  The shim
    resets it first; valgrind must find no invalid access in that destructor."""
    script = tmp_path / "load.py"
    script.write_text("\n".join([
        "import tempfile",
        "from fmpy import extract, read_model_description",
        "from fmpy.fmi2 import FMU2Slave",
        f"for path in {[str(fmus[m]) for m in MODELS]!r}:",
        "    md = read_model_description(path)",
        "    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, tempfile.mkdtemp()),",
        "                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName='x')",
        "    f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()",
        "    f.exitInitializationMode(); f.doStep(0.0, 1e-3); f.terminate(); f.freeInstance()",
        "print('done')",
    ]))
    # sys.executable itself, not its realpath: in a virtual environment the realpath is the base interpreter,
    # which has none of the venv's packages
    r = subprocess.run(["valgrind", "-q", "--num-callers=8", sys.executable, str(script)],
                       capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert "done" in r.stdout, _child_error(r.stderr)
    assert "finalizePythonInterpreter" not in r.stderr, r.stderr[-4000:]


def test_all_three_fmus_load_into_one_process(fmus):
    insts = [Instance(fmus[m], m) for m in MODELS]
    for i in insts:
        i.initialize()
        i.fmu.doStep(0.0, 0.001)
    assert insts[0].get("z") == [0.0] or math.isfinite(insts[0].get("z")[0])
    assert insts[1].get("epsilon")[0] == 20.0
    assert insts[2].get("g_f")[0] == 1.0
    for i in insts:
        i.free()


def test_reset_returns_to_the_instantiated_state(fmus):
    c = Instance(fmus["AdaptiveFTCController"])

    def run():
        c.initialize()
        c.set(z=0.0, theta=-0.0174533, w=3.0, q=0.0174533)
        for k in range(50):
            c.fmu.doStep(k * 1e-3, 1e-3)
        return c.get("delta_f_cmd", "rho_hat_1", "rho_hat_2")

    first = run()
    c.fmu.reset()
    assert run() == first
    c.free()


@pytest.mark.parametrize("model,inputs,params", [
    ("SupercavitatingVehicle", {"delta_f": 0.1, "delta_c": -0.03}, {}),
    ("AdaptiveFTCController", {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02}, {}),
    # the constrained law's filter memory (command, its time, chi) is part of the state
    ("AdaptiveFTCController", {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02},
     {"law": 2, "limits__fin__u_max": 0.05, "limits__fin__rate": 1.0, "limits__cavitator__u_max": 0.02,
      "limits__cavitator__rate": 1.0}),
    ("ActuatorFaultInjector", {"delta_f_cmd": 0.3, "delta_c_cmd": -0.1},
     {"fin__stuck__enabled": True, "fin__stuck__onset": 0.02, "cavitator__rate_limit__rate": 2.0}),
], ids=["plant", "controller", "controller-constrained", "faults"])
@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_fmu_state_round_trip_restores_everything(fmus_of, version, model, inputs, params):
    """Both versions: the state got in memory and the one serialized (with the runtime's header) each bring back
    the C side's values, inputs included, and the run from there, bit for bit; an FMI 3.0 FMU's time too."""
    inst = INSTANCE[version](fmus_of[version][model])
    inst.initialize(**params)
    inst.set(**inputs)
    real = REAL[version]
    outs = [v.name for v in inst.md.modelVariables if v.causality == "output" and v.type == real]
    for k in range(10):
        inst.do_step(k * 0.005, 0.005)
    state = inst.get_state()
    serialized = inst.serialize(state)
    assert serialized.startswith(b"supercav-state\n\0")
    t = 10 * 0.005

    def advance(n):
        for k in range(n):
            inst.set(**{n_: v * (1 + 0.1 * k) for n_, v in inputs.items()})
            inst.do_step(t + k * 0.005, 0.005)
        return inst.get(*outs)

    ins = [v.name for v in inst.md.modelVariables if v.causality == "input" and v.type == real]
    ins += ["time"] if version == 3 else []   # FMI 3.0's independent variable can be read
    held = inst.get(*ins, *outs)   # the C side's values at the state, inputs included
    after = advance(10)
    inst.set_state(state)
    assert inst.get(*ins, *outs) == held
    assert advance(10) == after
    restored = inst.deserialize(serialized)
    inst.set_state(restored)
    assert inst.get(*ins, *outs) == held
    assert advance(10) == after
    inst.free_state(state)
    inst.free_state(restored)
    inst.free()


@pytest.mark.parametrize("model", MODELS)
def test_every_real_start_value_reads_back_as_the_declared_double(fmus, model):
    """pythonfmu writes 16 significant digits: envelope.attack_angle_max = 0.17453292519943295 (10 deg) was
    0.1745329251994329 in modelDescription.xml, another double.  Found comparing with the FMI 3.0
    description (tests/fmi/test_fmi3_description.py)."""
    block = BLOCKS[model]
    declared = {s.name: s.default for s in block.PARAMETERS} | {s.name: s.start for s in block.INPUTS}
    md = read_model_description(str(fmus[model]))
    for v in md.modelVariables:
        if v.type == "Real" and v.name in declared and v.start is not None:
            assert float(v.start) == float(declared[v.name]), (v.name, v.start, declared[v.name])
