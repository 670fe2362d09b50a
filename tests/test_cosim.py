"""The fmpy master: equal to the monolithic engine (Gauss-Seidel), converging to it (Jacobi), wiring as data."""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from paths import ROOT

from supercav_cosim.cosim.execution import run_system
from supercav_cosim.cosim.system import Component, Connection, CosimError, System
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import COLUMNS, loop_system, simulate
from supercav_cosim.model.plant import rk4_step
from supercav_cosim.model.vehicle import VehicleParams
from supercav_cosim.runs.result_files import read_csv

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"


@pytest.fixture(scope="module")
def fmu_dir(fmus):
    return Path(fmus["SupercavitatingVehicle"]).parent


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_gauss_seidel_cosim_equals_monolithic(path, fmu_dir):
    """Every scenario, every law, every column: the same numbers.  The FMUs run the library's functions on
    the same floats in the same order, so the tolerance is round-off: 1e-12 relative to the column's scale
    (the observed difference is 0)."""
    s = load_scenario(path)
    for law in s.laws:
        mono = simulate(s, law, "monolithic")
        co = simulate(s, law, "cosim", fmu_dir=fmu_dir)
        assert co.columns == mono.columns == COLUMNS
        assert co.data.shape == mono.data.shape
        scale = np.maximum(1.0, np.max(np.abs(mono.data), axis=0))
        assert np.all(np.abs(co.data - mono.data) <= 1e-12 * scale), law


def test_jacobi_converges_to_monolithic_at_first_order(fmu_dir):
    """Jacobi steps every FMU on the previous point's outputs: the command reaches the plant two steps late
    (controller, then faults), so the gap to the monolithic loop is O(h); halving h halves it."""
    gaps = []
    for h in (2e-3, 1e-3, 5e-4):
        s = load_scenario(FAULTS, ["simulation.stop=1.0", f"simulation.step={h}"])
        mono = simulate(s, "ftc", "monolithic")
        jac = simulate(s, "ftc", "cosim", coupling="jacobi", fmu_dir=fmu_dir)
        gaps.append(np.max(np.abs(jac["plant.z"] - mono["plant.z"])))
    assert gaps[0] > gaps[1] > gaps[2]
    for a, b in zip(gaps, gaps[1:]):
        assert 1.6 < a / b < 2.5


def test_initialisation_exchange_lets_the_controller_see_the_plant(fmu_dir):
    """With Jacobi nothing is exchanged during stepping before the first step, so the first command can only
    be right if the master exchanged the plant's initial outputs during initialisation."""
    s = load_scenario(FAULTS, ["simulation.stop=0.01"])
    mono = simulate(s, "ftc", "monolithic")
    jac = simulate(s, "ftc", "cosim", coupling="jacobi", fmu_dir=fmu_dir)
    assert jac["controller.delta_f_cmd"][0] == mono["controller.delta_f_cmd"][0]
    assert jac["controller.z_d"][0] == -1.0


def test_communication_points_hit_the_fault_onset(fmu_dir):
    s = load_scenario(FAULTS, ["simulation.stop=5.5", "simulation.step=0.003",
                               "faults.fin.bias.onset=5.0005", "faults.cavitator.bias.onset=5.0005"])
    co = simulate(s, "ftc", "cosim", fmu_dir=fmu_dir)
    t = co.time
    assert 5.0005 in t and 5.0 in t
    k = int(np.nonzero(t == 5.0005)[0][0])
    assert co["faults.d_f"][k - 1] == 0.0 and co["faults.d_f"][k] != 0.0


def test_a_second_vehicle_is_one_more_component(fmu_dir):
    """The wiring is data: a second plant (other speed) fed by the same actuator block, added to the lists."""
    s = load_scenario(FAULTS, ["simulation.stop=0.5"])
    base = loop_system(s, "ftc", fmu_dir)
    plant2 = Component("plant2", fmu_dir / "SupercavitatingVehicle.fmu", {**s.parameters("plant"), "V": 70.0})
    system = System(list(base.components) + [plant2], list(base.connections) + [
        Connection.parse("faults.delta_f -> plant2.delta_f"), Connection.parse("faults.delta_c -> plant2.delta_c")])
    tr = run_system(system, s.start, s.stop, s.step, s.event_times(),
                    record=["faults.delta_f", "faults.delta_c", "plant.z", "plant2.z", "plant2.q"])
    # independent path: the library integrating the recorded actuator outputs
    x = tuple(s.config("plant").initial)
    p70 = VehicleParams(V=70.0)
    for k in range(len(tr.time) - 1):
        x = rk4_step(x, tr["faults.delta_f"][k], tr["faults.delta_c"][k], tr.time[k + 1] - tr.time[k], 1, p70)
    assert tr["plant2.z"][-1] == pytest.approx(x[0], rel=1e-12) and tr["plant2.q"][-1] == pytest.approx(x[3], rel=1e-12)
    assert tr["plant2.z"][-1] != tr["plant.z"][-1]
    assert tr["plant.z"][-1] == simulate(s, "ftc", "monolithic")["plant.z"][-1]


def test_bad_wiring_is_a_clear_error(fmu_dir):
    s = load_scenario(FAULTS, ["simulation.stop=0.1"])
    base = loop_system(s, "ftc", fmu_dir)
    bad = System(base.components, list(base.connections) + [Connection.parse("plant.depth -> controller.z")])
    with pytest.raises(CosimError, match="plant has no output named 'depth'"):
        run_system(bad, 0.0, 0.1, 0.01)
    bad = System(base.components, [Connection.parse("radar.z -> controller.z")])
    with pytest.raises(CosimError, match="no component 'radar'"):
        run_system(bad, 0.0, 0.1, 0.01)


def test_run_cli_uses_the_cosim_engine_by_default(tmp_path, fmu_dir):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(out), "--fmu-dir",
                        str(fmu_dir), "--set", "simulation.stop=0.5", "--quiet"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == ""
    tr = read_csv(out / "paper_step_faults" / "ftc.csv")
    mono = simulate(load_scenario(FAULTS, ["simulation.stop=0.5"]), "ftc", "monolithic")
    assert np.array_equal(tr.data, mono.data)
    import json
    m = json.loads((out / "paper_step_faults" / "metrics.json").read_text())
    assert m["engine"] == "cosim" and m["coupling"] == "gauss-seidel"


def test_run_cli_coupling_option_and_progress(tmp_path, fmu_dir):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(out), "--fmu-dir",
                        str(fmu_dir), "--set", "simulation.stop=0.2", "--coupling", "jacobi"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "jacobi co-simulation" in r.stderr and "results in" in r.stdout


def _extract_in_child(fmu, queue):
    from supercav_cosim.cosim.fmi2_instance import extracted
    queue.put(extracted(Path(fmu)))


def test_processes_forked_after_an_extraction_extract_into_folders_of_their_own(fmus, tmp_path):
    """A campaign's pool forks its workers from a process that may have run a co-simulation already: each child
    extracts the FMUs it meets into a folder of its own, not into the parent's under the parent's count (two
    workers unzipping the same folder overwrote a shared library another had loaded: SIGBUS)."""
    import multiprocessing

    from supercav_cosim.cosim.fmi2_instance import extracted
    extracted(Path(fmus["SupercavitatingVehicle"]))   # the parent has extracted before it forks
    new = tmp_path / "Sensors.fmu"   # one it has not met (what it met, a child takes from its folder)
    shutil.copy(fmus["SensorFaultInjector"], new)
    fork = multiprocessing.get_context("fork")
    folders = []
    for _ in range(2):
        queue = fork.Queue()
        child = fork.Process(target=_extract_in_child, args=(new, queue))
        child.start()
        folders.append(queue.get(timeout=60))
        child.join()
    assert folders[0] != folders[1]
    assert extracted(new) not in folders
