"""The monolithic closed loop: results files, metrics, convergence in h, and the paper's qualitative claims."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from paths import ROOT

from supercav_cosim.analysis import metrics
from supercav_cosim.analysis.metrics import recovery_time
from supercav_cosim.cosim.trajectory import Trajectory
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.runs import result_files as results
from supercav_cosim.runs.result_files import read_csv, write_results
from supercav_cosim.runs.scenario_run import ScenarioRun

FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"
REQUIRED = ["time", "plant.z", "plant.theta", "plant.w", "plant.q", "controller.delta_f_cmd",
            "controller.delta_c_cmd", "faults.delta_f", "faults.delta_c", "controller.rho_hat_1",
            "controller.rho_hat_2", "controller.epsilon", "controller.z_d", "controller.theta_d",
            "controller.w_d", "controller.q_d"]


@pytest.fixture(scope="module")
def paper_runs():
    s = load_scenario(FAULTS)
    return s, {law: simulate(s, law, "monolithic") for law in s.laws}


def test_first_sample_is_the_paper_initial_command(paper_runs):
    # MODEL-NOTES: with the paper's gains the first command is about 114 deg of fin and -38 deg of cavitator
    _, runs = paper_runs
    tr = runs["ftc"]
    assert math.degrees(tr["controller.delta_f_cmd"][0]) == pytest.approx(114, abs=1)
    assert math.degrees(tr["controller.delta_c_cmd"][0]) == pytest.approx(-38, abs=1)
    assert tr["controller.epsilon"][0] == 20.0 and tr["controller.rho_hat_1"][0] == 10.0


def test_faults_reach_the_plant_from_5_s(paper_runs):
    _, runs = paper_runs
    tr = runs["ftc"]
    t = tr.time
    before, at = np.searchsorted(t, 4.999), np.searchsorted(t, 5.0)
    assert t[at] == 5.0
    assert tr["faults.delta_f"][before] == tr["controller.delta_f_cmd"][before]
    # t = 5: g = 0.7, d = 0.02 deg
    assert tr["faults.delta_f"][at] == pytest.approx(0.7 * tr["controller.delta_f_cmd"][at] + math.radians(0.02))
    assert tr["faults.g_c"][at] == pytest.approx(0.7)


def test_epsilon_follows_its_closed_form(paper_runs):
    _, runs = paper_runs
    tr = runs["ftc"]
    assert tr["controller.epsilon"][:-1] == pytest.approx(20 * np.exp(-2 * tr.time[:-1]), rel=1e-12)


def test_ftc_tracks_better_than_backstepping_after_the_fault(paper_runs):
    """The paper's claim of Figs 9-16, in the project's numbers: after the fault the FTC's depth error is
    smaller than the conventional law's, in the peak and in the integral."""
    s, runs = paper_runs
    m = {law: metrics.law_metrics(tr, s, law) for law, tr in runs.items()}
    after = {law: next(w for w in v["max_abs_error"] if w["window"] == [8.0, 20.0]) for law, v in m.items()}
    assert after["ftc"]["z"] < after["backstepping"]["z"]
    assert m["ftc"]["iae"]["z"] < m["backstepping"]["iae"]["z"]
    assert abs(m["ftc"]["final_error"]["z"]) < abs(m["backstepping"]["final_error"]["z"])


def test_halving_the_step_converges_at_first_order():
    """Halving h (and with it the RK4 sub-step) changes the paper fault run by less than 2.5 mm in z and
    1 mrad in theta, and halving again changes it half as much: the zero-order hold makes the loop first
    order in h.  Halving only the RK4 sub-step changes z by less than 1e-4 m, 25 times less than halving h
    (RK4's own error is ~1e-11 m here; the sign switching of (31) amplifies it at a few points)."""
    base = load_scenario(FAULTS)
    half = load_scenario(FAULTS, ["simulation.step=0.0005"])
    quarter = load_scenario(FAULTS, ["simulation.step=0.00025"])
    sub2 = load_scenario(FAULTS, ["plant.substeps=2"])
    a, b, c, d = (simulate(s, "ftc", "monolithic") for s in (base, half, quarter, sub2))
    dz1 = np.max(np.abs(a["plant.z"] - b["plant.z"][::2]))
    dz2 = np.max(np.abs(b["plant.z"] - c["plant.z"][::2]))
    dth1 = np.max(np.abs(a["plant.theta"] - b["plant.theta"][::2]))
    assert dz1 < 2.5e-3 and dth1 < 1e-3
    assert 1.6 < dz1 / dz2 < 2.5
    assert np.max(np.abs(a["plant.z"] - d["plant.z"])) < 1e-4


def test_recovery_time_by_hand():
    t = np.arange(0, 10.0, 1.0)
    e = np.array([5, 5, 5, 3, 0.5, 2, 0.5, 0.1, 0.1, 0.1])
    # after onset 3, |e| > 1 last at t = 5, so it stays within 1 from t = 6: recovery 3 s
    assert recovery_time(t, e, 3.0, 1.0) == 3.0
    assert recovery_time(t, e, 7.0, 1.0) == 0.0
    assert recovery_time(t, np.ones(10) * 9, 3.0, 1.0) is None


def test_cli_writes_csv_and_metrics(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(out), "--engine",
                        "monolithic", "--set", "simulation.stop=6.0"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    folder = out / "paper_step_faults"
    assert sorted(p.name for p in folder.iterdir()) == ["backstepping.csv", "ftc.csv", "metrics.json"]
    tr = read_csv(folder / "ftc.csv")
    assert all(c in tr.columns for c in REQUIRED)
    assert tr.time[0] == 0.0 and tr.time[-1] == 6.0 and len(tr.time) == 6001
    again = simulate(load_scenario(FAULTS, ["simulation.stop=6.0"]), "ftc", "monolithic")
    assert np.array_equal(tr.data, again.data)  # 17 significant digits round-trip exactly
    m = json.loads((folder / "metrics.json").read_text())
    assert set(m["laws"]) == {"ftc", "backstepping"}
    ftc = m["laws"]["ftc"]
    assert ftc["fault_onset"] == 5.0 and set(ftc["final_error"]) == {"z", "theta", "w", "q"}
    assert [w["window"] for w in ftc["max_abs_error"]] == [[5.0, 6.0]]
    peak = np.max(np.abs(tr["controller.delta_f_cmd"]))
    assert ftc["peak_deflection"]["controller.delta_f_cmd"] == pytest.approx(peak)
    assert ftc["finite"] is True


def test_failed_run_leaves_nothing_half_written(tmp_path, monkeypatch):
    s = load_scenario(FAULTS, ["simulation.stop=0.1"])
    good = simulate(s, "ftc", "monolithic")
    out = tmp_path / "out"
    write_results(out, ScenarioRun(s, {"ftc": good}, {"ftc": {"outcome": "ok"}}, {}))
    before = (out / s.name / "ftc.csv").read_bytes()

    def broken(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(results, "law_metrics", broken)
    with pytest.raises(RuntimeError):
        write_results(out, ScenarioRun(s, {"ftc": Trajectory(good.columns, good.data * 2)}, {"ftc": {"outcome": "ok"}},
                                       {}))
    assert [p.name for p in out.iterdir()] == [s.name]  # no temporary folder left
    assert (out / s.name / "ftc.csv").read_bytes() == before


def test_a_trajectory_is_indexed_by_column_name_only():
    """Trajectory was a NamedTuple whose __getitem__ took names: traj[0] searched the columns for 0, and
    tuple unpacking still worked beside it.  Now a name is the only index."""
    tr = Trajectory(["time", "plant.z"], np.array([[0.0, 1.0], [0.1, 2.0]]))
    assert list(tr["plant.z"]) == [1.0, 2.0] and list(tr.time) == [0.0, 0.1]
    assert not isinstance(tr, tuple)
    with pytest.raises(TypeError, match="column name"):
        tr[0]


def test_a_run_returns_its_result_and_writes_nothing(tmp_path, monkeypatch):
    """run_scenario is a library function: the trajectories and outcomes come back; the command writes them."""
    from supercav_cosim.runs.scenario_run import run_scenario
    monkeypatch.chdir(tmp_path)
    run = run_scenario(FAULTS, "monolithic", overrides=["simulation.stop=0.01"])
    assert list(tmp_path.iterdir()) == []
    assert list(run.trajectories) == ["ftc", "backstepping"] and run.diverged() == {}
    assert run.outcomes == {"ftc": {"outcome": "ok"}, "backstepping": {"outcome": "ok"}}
    assert run.settings["engine"] == "monolithic" and run.settings["coupling"] is None
    assert len(run.trajectories["ftc"].time) == 11   # 0, 1 ms, ..., 10 ms
