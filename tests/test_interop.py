"""The same loop in two independent co-simulation engines, DNV's libcosim and Ecos, from the files the
build writes: SupercavLoop.ssp (SSP 1.0) and OspSystemStructure.xml (libcosim's own format).

Both engines step every FMU on the outputs of the previous communication point, so the project's master
in Jacobi order is the matching reference.  One difference in bookkeeping, not in numbers: an engine
records a sampled FMU's output after the step that produced it, at t_k+1, while the project's row k holds
the value applied from t_k; the controller's columns are therefore compared one row shifted.
"""
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from paths import ROOT

from supercav_cosim.cosim.execution import run_system
from supercav_cosim.cosim.ssp import read_ssp, validate_ssd
from supercav_cosim.fmi.packaging import build_fmu
from supercav_cosim.loop.description import LOOP
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import Diverged, simulate
from supercav_cosim.loop.system_files import write_system_files

FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"
STOP = 20.0
H = 1e-3


@pytest.fixture(scope="module")
def system_dir(fmus):
    d = Path(fmus["SupercavitatingVehicle"]).parent
    write_system_files(d, FAULTS, "ftc")
    return d


@pytest.fixture(scope="module")
def jacobi(system_dir):
    return simulate(load_scenario(FAULTS), "ftc", "cosim", coupling="jacobi", fmu_dir=system_dir)


def _compare(engine_t, engine, reference):
    """engine: dict of arrays recorded after each step at engine_t (t_1 .. t_N)."""
    t = reference.time
    n = len(engine_t)
    assert n == len(t) - 1
    assert np.max(np.abs(np.asarray(engine_t) - t[1:])) < 1e-9
    for name in ("plant.z", "plant.theta"):
        diff = np.max(np.abs(np.asarray(engine[name]) - reference[name][1:]))
        assert diff < 1e-9 * max(1.0, np.max(np.abs(reference[name]))), (name, diff)
    # the sampled controller: the engine's value at t_k+1 is the project's row k
    diff = np.max(np.abs(np.asarray(engine["controller.delta_f_cmd"]) - reference["controller.delta_f_cmd"][:-1]))
    assert diff < 1e-9 * np.max(np.abs(reference["controller.delta_f_cmd"])), diff


def test_ssp_validates_against_the_ssp_1_0_schema(system_dir):
    ssd = zipfile.ZipFile(system_dir / "SupercavLoop.ssp").read("SystemStructure.ssd")
    assert validate_ssd(ssd) == []
    names = zipfile.ZipFile(system_dir / "SupercavLoop.ssp").namelist()
    assert {f"resources/{m}.fmu" for m in LOOP.models} <= set(names)
    text = ssd.decode()
    for needle in [f'name="{n}"' for n in LOOP.names] + [
            'startConnector="delta_f_cmd"', 'startElement="sensors" startConnector="z_meas"',
            'baseStepSize="0.001"', 'stopTime="20.0"', 'name="theta0"']:
        assert needle in text


def test_the_ssp_asks_libcosim_for_no_worker_threads(system_dir):
    """libcosim's fixed-step algorithm hands each step to a worker thread unless numWorkerThreads="0"
    (docs/FMUS.md); the annotation and the comment saying why are in the SSD that from_ssp_file(path) reads."""
    from lxml import etree
    root = etree.fromstring(zipfile.ZipFile(system_dir / "SupercavLoop.ssp").read("SystemStructure.ssd"))
    ns = {"osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    [algorithm] = root.findall(".//osp:Algorithm", ns)
    [fixed] = algorithm.findall("osp:FixedStepAlgorithm", ns)
    assert fixed.get("numWorkerThreads") == "0" and fixed.get("baseStepSize") == "0.001"
    assert any(isinstance(c, etree._Comment) and "numWorkerThreads" in c.text for c in algorithm)


def test_project_master_runs_the_same_ssp(system_dir, jacobi, tmp_path):
    system, start, stop, step = read_ssp(system_dir / "SupercavLoop.ssp", tmp_path / "x")
    assert [c.name for c in system.components] == LOOP.names
    assert (start, stop, step) == (0.0, STOP, H)
    s = load_scenario(FAULTS)
    tr = run_system(system, start, 6.0, step, s.event_times(), coupling="jacobi",
                    record=["plant.z", "plant.theta", "controller.delta_f_cmd"])
    n = len(tr.time)
    for c in ("plant.z", "plant.theta"):
        assert np.array_equal(tr[c], jacobi[c][:n])
    # a sampled component's final row repeats its last held value, so the rows agree up to n - 1
    assert np.array_equal(tr["controller.delta_f_cmd"][:-1], jacobi["controller.delta_f_cmd"][:n - 1])


def _libcosim_run(execution, stop):
    from libcosimpy.CosimObserver import CosimObserver
    obs = CosimObserver.create_last_value()
    execution.add_observer(obs)
    idx = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {}
    for inst, var in (("plant", "z"), ("plant", "theta"), ("controller", "delta_f_cmd")):
        vr = {v.name.decode(): v.reference for v in execution.slave_variables(idx[inst])}
        refs[f"{inst}.{var}"] = (idx[inst], vr[var])
    out = {k: [] for k in refs}
    times = []
    steps = round(stop / H)
    for _ in range(steps):
        assert execution.step()
        times.append(execution.status().current_time * 1e-9)
        for name, (i, vr) in refs.items():
            out[name].append(obs.last_real_values(i, [vr])[0])
    return times, out


def test_libcosim_runs_the_ssp_like_the_jacobi_master(system_dir, jacobi):
    from libcosimpy.CosimExecution import CosimExecution
    ex = CosimExecution.from_ssp_file(str(system_dir / "SupercavLoop.ssp"))
    times, out = _libcosim_run(ex, STOP)
    _compare(times, out, jacobi)


def test_libcosim_runs_the_osp_configuration_like_the_jacobi_master(system_dir, jacobi):
    from libcosimpy.CosimExecution import CosimExecution
    ex = CosimExecution.from_osp_config_file(str(system_dir / "OspSystemStructure.xml"))
    times, out = _libcosim_run(ex, STOP)
    _compare(times, out, jacobi)


def test_ecos_runs_the_ssp_like_the_jacobi_master(system_dir, jacobi):
    from ecospy.EcosSimulation import EcosSimulation
    sim = EcosSimulation(step_size=H, ssp_path=str(system_dir / "SupercavLoop.ssp"))
    sim.init(0.0, "scenario")
    times = []
    out = {"plant.z": [], "plant.theta": [], "controller.delta_f_cmd": []}
    for _ in range(round(STOP / H)):
        times.append(sim.step(1))
        for name in out:
            out[name].append(sim.get_real(name.replace(".", "::")))
    sim.terminate()
    # Ecos adds h to its time at every step; the fault onset is still hit (the fault block's 1e-9 s tolerance)
    _compare(times, out, jacobi)


def test_a_user_built_plant_in_the_ssp_still_runs_in_libcosim(system_dir, tmp_path):
    """Replace the plant in the SSP by a plant built by a user: another default density ratio (2.1) and an extra
    parameter declared first, so every value reference differs.  libcosim wires by connector name, so the
    loop still runs, and gives what the project's master gives with that plant."""
    slave = tmp_path / "my_vehicle.py"
    slave.write_text("\n".join([
        "from supercav_cosim.fmi.slave import BlockSlave as Fmi2Slave",
        "from supercav_cosim.model.blocks.plant_block import PlantBlock",
        "from supercav_cosim.model.specs import ParameterSpec",
        "",
        "",
        "class UserPlant(PlantBlock):",
        "    PARAMETERS = [ParameterSpec('hull_id', float, 7.0, 'A parameter of the user, first in the list')] + [",
        "        ParameterSpec(**{**s.__dict__, 'default': 2.1}) if s.name == 'm' else s "
        "for s in PlantBlock.PARAMETERS]",
        "",
        "    @classmethod",
        "    def configure(cls, values):",
        "        return PlantBlock.configure({k: v for k, v in values.items() if k != 'hull_id'})",
        "",
        "",
        "class SupercavitatingVehicle(Fmi2Slave):",
        "    description = 'A plant built by a user'",
        "    block = UserPlant",
        ""]))
    user_fmu = build_fmu(slave, tmp_path / "user")
    from fmpy import read_model_description
    vr_user = {v.name: v.valueReference for v in read_model_description(str(user_fmu)).modelVariables}
    vr_ours = {v.name: v.valueReference for v in read_model_description(
        str(system_dir / "SupercavitatingVehicle.fmu")).modelVariables}
    assert vr_user["z"] != vr_ours["z"] and vr_user["delta_f"] != vr_ours["delta_f"]

    ssp = tmp_path / "UserLoop.ssp"
    with zipfile.ZipFile(system_dir / "SupercavLoop.ssp") as zin, zipfile.ZipFile(ssp, "w") as zout:
        for item in zin.infolist():
            if item.filename == "resources/SupercavitatingVehicle.fmu":
                zout.write(user_fmu, item.filename)
            else:
                zout.writestr(item, zin.read(item.filename))
    from libcosimpy.CosimExecution import CosimExecution
    times, out = _libcosim_run(CosimExecution.from_ssp_file(str(ssp)), 1.0)

    system, start, _, step = read_ssp(ssp, tmp_path / "x")
    ref = run_system(system, start, 1.0, step, coupling="jacobi", record=["plant.z", "plant.theta",
                                                                         "controller.delta_f_cmd"])
    _compare(times, out, ref)
    ours = simulate(load_scenario(FAULTS, ["simulation.stop=1.0"]), "ftc", "cosim", coupling="jacobi",
                    fmu_dir=system_dir)
    assert abs(ours["plant.z"][-1] - ref["plant.z"][-1]) > 1e-3  # the user's plant really is another one


def test_libcosim_stops_a_diverging_loop_at_the_step_the_plant_discards(fmus, tmp_path, capfd):
    """The paper's gains with 25 deg limits lose the vehicle in the first 0.04 s.  The plant's step that leaves
    the envelope returns fmi2Discard and asks to terminate (tests/fmi/test_fmi_state_machine.py); libcosim stops
    there: its last completed step ends where the project's master's rows end, and it shows the reason the plant
    logged with status discard (libcosim turns the FMUs' debug logging on)."""
    import shutil
    for fmu in fmus.values():
        shutil.copy(fmu, tmp_path)
    scenario = tmp_path / "diverging.toml"
    scenario.write_text(FAULTS.read_text() + "\n[actuators.fin]\nu_max = 0.4363\n[actuators.cavitator]\n"
                        "u_max = 0.4363\n")
    write_system_files(tmp_path, scenario, "ftc")
    with pytest.raises(Diverged) as ours:
        simulate(load_scenario(scenario), "ftc", "cosim", coupling="jacobi", fmu_dir=tmp_path)
    from libcosimpy.CosimExecution import CosimExecution
    execution = CosimExecution.from_ssp_file(str(tmp_path / "SupercavLoop.ssp"))
    steps = 0
    while steps < 1000 and execution.step():
        steps += 1
    assert 0 < steps < 1000
    assert execution.status().current_time * 1e-9 == pytest.approx(ours.value.trajectory.time[-1], abs=1e-12)
    assert ours.value.time == pytest.approx((steps + 1) * H, abs=1e-12)
    logged = capfd.readouterr()
    assert f"category=logStatusDiscard] {ours.value.reason}" in logged.out + logged.err


def test_build_cli_writes_the_system_files_for_a_chosen_scenario(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.build", "--out", str(tmp_path), "--scenario",
                        str(ROOT / "scenarios" / "paper_tracking_faults.toml"), "--law", "backstepping", "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    ssd = zipfile.ZipFile(tmp_path / "SupercavLoop.ssp").read("SystemStructure.ssd").decode()
    assert "paper_tracking_faults, law backstepping" in ssd and 'name="reference.kind"' in ssd
    assert (tmp_path / "OspSystemStructure.xml").is_file()
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.build", "--out", str(tmp_path / "x"), "--law", "pid"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "--law" in r.stderr and "pid" in r.stderr
