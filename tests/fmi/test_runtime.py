"""Self-contained FMUs (fmi/runtime.py): each carries its Python runtime, runs where no Python is installed, loads
into a Python host of another minor version, and FMPy's own SSP runner gets the scenario from the SSP."""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_helpers import FMI_VERSIONS, MODELS
from fmpy import extract, read_model_description
from paths import ROOT

from supercav_cosim.model.blocks.actuator_block import ActuatorBlock
from supercav_cosim.model.blocks.controller_block import ControllerBlock
from supercav_cosim.model.blocks.plant_block import PlantBlock
from supercav_cosim.model.blocks.reference_block import ReferenceBlock
from supercav_cosim.model.blocks.sensor_block import SensorBlock

#: per FMU: its block, parameters (Real, Integer, Boolean) and inputs set in the hosts, the outputs compared
CASES = {
    "SupercavitatingVehicle": (PlantBlock, {"theta0": -0.0174533, "w0": 3.0, "q0": 0.0174533},
                               {"delta_f": 0.02, "delta_c": -0.01}),
    "AdaptiveFTCController": (ControllerBlock, {"reference.z": -1.0, "boundary_layer": 0.01},
                              {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02}),
    "ActuatorFaultInjector": (ActuatorBlock, {"fin.u_max": 0.2, "cavitator.rate_limit.rate": 0.5},
                              {"delta_f_cmd": 0.5, "delta_c_cmd": -0.3}),
    "SensorFaultInjector": (SensorBlock, {"z.bias.enabled": True, "z.bias.offset": 0.1, "theta.noise.enabled": True,
                                          "theta.noise.std": 0.001, "theta.noise.seed": 7, "q.freeze.enabled": True,
                                          "q.freeze.onset": 5.0},
                            {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02}),
    "ReferenceGenerator": (ReferenceBlock, {"reference.kind": 4, "reference.z": -1.0, "reference.amplitude": 0.5},
                           {}),
}
assert set(CASES) == set(MODELS), "every FMU of the loop needs its case here"
STEPS, H = 2000, 0.01   # 20 s


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_each_fmu_is_self_contained_and_small(fmus_of, version):
    for model, path in fmus_of[version].items():
        assert path.stat().st_size <= 5 * 2**20, (model, path.stat().st_size)
        md = read_model_description(str(path))
        assert md.coSimulation.needsExecutionTool is False
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            cfg = z.read("resources/python.cfg").decode()
        assert "runtime=bundled" in cfg and f"version={sys.version_info.major}.{sys.version_info.minor}" in cfg
        assert any(n.startswith("resources/python/lib/libpython") for n in names)
        assert f"resources/python/lib/python{sys.version_info.major}{sys.version_info.minor}.zip" in names


def _library_outputs(model):
    """The block in this process, stepped as the C host steps (t accumulated by t += h)."""
    block_cls, params, inputs = CASES[model]
    block = block_cls.from_values(params, 0.0)
    u = tuple(inputs.get(s.name, 0.0) for s in block_cls.INPUTS)
    t = 0.0
    held = None
    for _ in range(STEPS):
        held = block.outputs(u, t) if block_cls.SAMPLED else None
        block.advance(u, t, H)
        t += H
    out = held if block_cls.SAMPLED else block.outputs(u, t)
    return {s.name: float(v) for s, v in zip(block_cls.OUTPUTS, out) if s.kind is float}


def _hidden_pythons():
    """Every Python installation on this machine: folders to cover with a tmpfs, files to cover with /dev/null."""
    dirs = {str(Path(sys.base_prefix).resolve()), *glob.glob("/root/.pyenv"), *glob.glob("/usr/lib/python3*"),
            *glob.glob("/usr/local/lib/python3*"), *glob.glob("/opt/conda")}
    files = (glob.glob("/usr/lib/x86_64-linux-gnu/libpython*") + glob.glob("/usr/bin/python*")
             + glob.glob("/usr/local/bin/python*") + glob.glob("/usr/local/lib/libpython*"))
    dirs = sorted(d for d in dirs if os.path.isdir(d))
    dirs = [d for d in dirs if not any(Path(o) in Path(d).parents for o in dirs)]  # a cover hides what is below it
    files = {str(Path(f).resolve()) for f in files if os.path.exists(f)}  # a link is covered with its target
    return dirs, sorted(f for f in files if not any(Path(d) in Path(f).parents for d in dirs))


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("unshare") is None,
                    reason="needs root and unshare(1) for a private mount namespace (CI runs as root)")
@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_fmu_runs_where_no_python_is_installed(fmus_of, model, version, tmp_path, c_host):
    """The C host (FMI 2.0 or FMI 3.0, by the FMU) in a private mount namespace where the Python that built the
    FMU, and every other Python on the machine, is covered (a tmpfs over each installation, /dev/null over each
    interpreter and libpython), with an empty environment: it instantiates, steps 20 s and gives the library's
    outputs, bit for bit."""
    fmus = fmus_of[version]
    host = c_host
    unzipped = tmp_path / "fmu"
    extract(str(fmus[model]), str(unzipped))
    md = read_model_description(str(fmus[model]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    block_cls, params, inputs = CASES[model]
    setter = {bool: "setb", int: "seti", float: "set"}
    init_sets = [c for name, v in params.items()
                 for c in (setter[block_cls.table()[name].kind], vr[name], repr(int(v) if isinstance(v, bool) else v))]
    commands = ["instantiate", "x"] + init_sets + ["init", "0"]
    commands += [c for name, v in inputs.items() for c in ("set", vr[name], repr(v))]
    outputs = [s.name for s in block_cls.OUTPUTS if s.kind is float]
    commands += ["step", str(STEPS), repr(H)] + [c for n in outputs for c in ("get", vr[n])] + ["free"]
    dirs, files = _hidden_pythons()
    assert any(Path(d) == Path(sys.base_prefix).resolve() or Path(d) in Path(sys.base_prefix).resolve().parents
               for d in dirs)
    script = "\n".join(["set -e"] + [f"mount -t tmpfs none '{d}'" for d in dirs]
                       + [f"mount --bind /dev/null '{f}'" for f in files]
                       + [f"test ! -e '{Path(sys.base_prefix).resolve() / 'lib'}'"]
                       + ["exec env -i PATH=/usr/bin:/bin " + " ".join(
                           f"'{c}'" for c in [str(host), str(unzipped), md.coSimulation.modelIdentifier, md.guid,
                                              *map(str, commands)])])
    # tmp_path must stay visible: it is not under any hidden folder
    assert not any(str(tmp_path).startswith(d) for d in dirs)
    r = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert f"dlopen ok fmi{version}" in r.stdout and "instantiate x ok" in r.stdout, r.stdout[-3000:]
    got = {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if parts[0] == "get":
            assert parts[2] == "0", line
            got[int(parts[1])] = float(parts[3])
    expected = _library_outputs(model)
    for name in outputs:
        assert got[vr[name]] == expected[name], (name, got[vr[name]], expected[name])


def _other_python():
    """An interpreter of another minor version (3.10-3.13) than this one, from pyenv, or None."""
    mine = f"{sys.version_info.major}.{sys.version_info.minor}"
    for version in ("3.12", "3.10", "3.13"):
        if version == mine:
            continue
        found = sorted(glob.glob(f"/root/.pyenv/versions/{version}.*/bin/python{version}")) or \
            ([shutil.which(f"python{version}")] if shutil.which(f"python{version}") else [])
        if found:
            return found[-1], version
    return None, None


def test_fmus_load_in_fmpy_in_a_python_of_another_minor_version(fmus, tmp_path):
    """fmpy in another minor version's interpreter: the shim uses that interpreter (never a second libpython in
    the process); each FMU steps and gives the library's outputs."""
    python, version = _other_python()
    if python is None:
        pytest.skip("no Python 3.10-3.13 of another minor version than this one is installed (pyenv)")
    venv = Path(tempfile.gettempdir()) / f"supercav-test-fmpy-{version}"
    if not (venv / "bin" / "python").exists() or subprocess.run([str(venv / "bin" / "python"), "-c", "import fmpy"],
                                                                capture_output=True).returncode != 0:
        shutil.rmtree(venv, ignore_errors=True)
        subprocess.run([python, "-m", "venv", str(venv)], check=True)
        r = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "fmpy"],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            pytest.fail(f"installing fmpy into a Python {version} venv failed: {r.stderr[-2000:]}")
    expected, cases = {}, {}
    for model in MODELS:
        block_cls, params, inputs = CASES[model]
        expected[model] = _library_outputs(model)
        cases[model] = {"fmu": str(fmus[model]), "params": params, "inputs": inputs,
                        "outputs": list(expected[model])}
    script = tmp_path / "host.py"
    script.write_text("\n".join([
        "import json, sys, tempfile",
        "from fmpy import extract, read_model_description",
        "from fmpy.fmi2 import FMU2Slave",
        "cases = json.loads(sys.argv[1]); out = {}",
        "for model, c in cases.items():",
        "    md = read_model_description(c['fmu'])",
        "    vr = {v.name: v.valueReference for v in md.modelVariables}",
        "    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(c['fmu'], tempfile.mkdtemp()),",
        "                  modelIdentifier=model, instanceName='x')",
        "    f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()",
        "    for n, v in c['params'].items():",
        "        {bool: f.setBoolean, int: f.setInteger, float: f.setReal}[type(v)]([vr[n]], [v])",
        "    f.exitInitializationMode()",
        "    f.setReal([vr[n] for n in c['inputs']], list(c['inputs'].values()))",
        "    t = 0.0",
        f"    for k in range({STEPS}):",
        f"        f.doStep(t, {H!r}); t += {H!r}",
        "    out[model] = dict(zip(c['outputs'], f.getReal([vr[n] for n in c['outputs']])))",
        "    f.terminate(); f.freeInstance()",
        "print(sys.version_info[:2], json.dumps(out))",
    ]))
    r = subprocess.run([str(venv / "bin" / "python"), str(script), json.dumps(cases)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    line = r.stdout.strip().splitlines()[-1]
    assert line.startswith(f"({version.split('.')[0]}, {version.split('.')[1]})"), line
    got = json.loads(line.split(" ", 2)[2])
    for model in MODELS:
        assert got[model] == expected[model], model


def test_fmpy_simulate_ssp_gets_the_scenario_from_the_shipped_parameter_set(fmus):
    """FMPy's runner applies only a parameter set passed to it; resources/scenario.ssv is that set.  FMPy
    exchanges nothing at initialisation (its connectors start at 0), so the first steps differ from the
    Jacobi master's; by 20 s the depth agrees within 1 mm (without the set the vehicle stays at z = 0)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import simulate
    from supercav_cosim.loop.system_files import write_system_files

    fmu_dir = Path(fmus["SupercavitatingVehicle"]).parent
    scenario = ROOT / "scenarios" / "paper_step_faults.toml"
    ssp, _ = write_system_files(fmu_dir, scenario, "ftc")
    parameters = read_ssv(str(ssp), resource="resources/scenario.ssv")
    assert {p.name for p in parameters.parameters} >= {"plant.theta0", "plant.w0", "controller.reference.z"}
    r = simulate_ssp(str(ssp), stop_time=20.0, step_size=1e-3, parameter_set=parameters)
    jacobi = simulate(load_scenario(scenario), "ftc", "cosim", coupling="jacobi", fmu_dir=fmu_dir)
    assert abs(r["plant.z"][-1] - jacobi["plant.z"][-1]) < 1e-3
    assert abs(r["plant.z"][-1] - (-1.0)) < 0.01
    assert np.all(np.isfinite(r["plant.z"]))


def test_runtime_system_keeps_the_recorded_interpreter(tmp_path):
    """--runtime system: no bundle; python.cfg names this interpreter; needsExecutionTool="true"; it runs here."""
    from fmpy import simulate_fmu

    r = subprocess.run([sys.executable, "-m", "supercav_cosim.build", "--out", str(tmp_path), "--runtime", "system",
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    fmu = tmp_path / "SupercavitatingVehicle.fmu"
    with zipfile.ZipFile(fmu) as z:
        cfg = z.read("resources/python.cfg").decode()
        assert not any(n.startswith("resources/python/") for n in z.namelist())
    assert "runtime=system" in cfg and f"home={sys.base_prefix}" in cfg
    assert read_model_description(str(fmu)).coSimulation.needsExecutionTool is True
    out = simulate_fmu(str(fmu), stop_time=0.1, step_size=0.01, start_values={"w0": 3.0})
    assert np.all(np.isfinite(out["z"])) and out["w"][0] == 3.0


@pytest.mark.skipif(shutil.which("objdump") is None, reason="objdump (binutils) is not installed")
def test_the_documented_glibc_is_what_the_bundled_binaries_need(fmus, tmp_path):
    """docs/FMUS.md: "glibc >= 2.35" and GCC 12's C++ runtime.  Every binary in an FMU asks for no newer symbol
    version (a build on a newer machine would, and this test then says docs/FMUS.md must change)."""
    import re
    extract(str(fmus["SupercavitatingVehicle"]), str(tmp_path))
    newest = {"GLIBC": (0,), "GLIBCXX": (0,)}
    for so in [p for p in tmp_path.rglob("*.so*") if p.is_file()]:
        out = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True).stdout
        for kind, version in re.findall(r"\b(GLIBCXX|GLIBC)_([0-9.]+)\b", out):
            newest[kind] = max(newest[kind], tuple(int(x) for x in version.split(".")))
    assert newest["GLIBC"] <= (2, 35), newest
    assert newest["GLIBCXX"] <= (3, 4, 30), newest
