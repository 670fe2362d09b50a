"""A controller FMU that is not the loop's own, through [fmus.map.controller]: the map checked against its
modelDescription before anything runs, the reference from the loop's reference block, our own controller FMU
through the map giving the shipped law's numbers to the bit."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from supercav_cosim.campaigns.schema import toml_literal
from supercav_cosim.loop.scenario import ScenarioError, load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.model.blocks.reference_block import ReferenceBlock


def _own(fmus, law, scenario="limits_step_faults", stop=2.0, extra=()):
    """Overrides that put our controller FMU in the loop through the map, with the parameters of ``law``."""
    base = load_scenario(scenario, [f"simulation.stop={stop}"])
    fmu = fmus["AdaptiveFTCController"]
    sets = [f"simulation.stop={stop}", f"fmus.controller={json.dumps(str(fmu))}",
            'fmus.map.controller.delta_f_cmd="delta_f_cmd"', *extra]
    sets += [f"controller.{k}={toml_literal(v)}" for k, v in base.controller_parameters(law).items()]
    return base, sets


@pytest.mark.parametrize("law", ["ftc_constrained", "ftc_active"])
def test_our_controller_fmu_through_the_map_is_the_shipped_law_to_the_bit(fmus, law):
    base, sets = _own(fmus, law)
    foreign = load_scenario("limits_step_faults", sets)
    assert foreign.runs == ("AdaptiveFTCController",)
    assert foreign.loop.names == ["reference", "sensors", "controller", "faults", "plant"]
    ran = simulate(foreign, foreign.runs[0], "cosim", fmu_dir=Path(fmus["AdaptiveFTCController"]).parent)
    shipped = simulate(base, law, "monolithic")
    assert [c for c in shipped.columns if c not in ran.columns] == []
    assert [c for c in ran.columns if c not in shipped.columns] == [f"reference.{s.name}"
                                                                   for s in ReferenceBlock.OUTPUTS]
    for column in shipped.columns:
        assert np.array_equal(ran[column], shipped[column]), column


def test_the_reference_block_gives_the_papers_tracking_reference(fmus):
    """paper_tracking_faults' reference (MODEL-NOTES): z_d = cos t - 1, theta_d = sin(t)/V, w_d = 0,
    q_d = cos(t)/V with V = 75 m/s (from the depth profile: theta_d = (w_d - z_d')/V = sin(t)/V,
    q_d = -z_d''/V = cos(t)/V); the controller's own reference in use (law ftc: no prefilter) is the same."""
    _, sets = _own(fmus, "ftc", "paper_tracking_faults", stop=1.0)
    s = load_scenario("paper_tracking_faults", sets)
    ran = simulate(s, s.runs[0], "cosim", fmu_dir=Path(fmus["AdaptiveFTCController"]).parent)
    t = ran.time
    assert np.allclose(ran["reference.z_d"], np.cos(t) - 1.0, rtol=0, atol=1e-12)
    assert np.allclose(ran["reference.theta_d"], np.sin(t) / 75.0, rtol=0, atol=1e-12)
    assert np.allclose(ran["reference.q_d"], np.cos(t) / 75.0, rtol=0, atol=1e-12)
    assert np.all(ran["reference.w_d"] == 0.0)
    for s_ in ("z_d", "theta_d", "w_d", "q_d"):  # the sampled controller takes no sample at the last point
        assert np.array_equal(ran[f"reference.{s_}"][:-1], ran[f"controller.{s_}"][:-1]), s_


@pytest.mark.parametrize("assignment, key, reason", [
    ('fmus.map.controller.z="no_such"', "fmus.map.controller.z", "AdaptiveFTCController has no variable 'no_such'"),
    ('fmus.map.controller.z="delta_f_cmd"', "fmus.map.controller.z", "has causality 'output', expected 'input'"),
    ('fmus.map.controller.z="theta"', "fmus.map.controller.z", "is in 'rad', expected 'm'"),
    ('fmus.map.controller.delta_f_cmd="z"', "fmus.map.controller.delta_f_cmd",
     "has causality 'input', expected 'output'"),
    ('fmus.map.controller.altitude="z"', "fmus.map.controller.altitude", "unknown signal"),
    ('fmus.map.controller.fin_locked="fin_locked"', "fmus.map.controller.fin_locked", "unknown signal"),
    ("controller.no_such_gain=1.0", "controller.no_such_gain", "neither a parameter of AdaptiveFTCController.fmu"),
    ('controller.kappa1_1="high"', "controller.kappa1_1", "AdaptiveFTCController's 'kappa1_1' is of type Real"),
    ("controller.law=1.5", "controller.law", "is of type Integer"),
])
def test_a_wrong_map_or_parameter_is_one_line_naming_it(fmus, assignment, key, reason):
    fmu = fmus["AdaptiveFTCController"]
    with pytest.raises(ScenarioError) as e:
        load_scenario("limits_step_faults", [f"fmus.controller={json.dumps(str(fmu))}",
                                             'fmus.map.controller.delta_c_cmd="delta_c_cmd"', assignment])
    assert e.value.key == key and reason in e.value.reason, str(e.value)
    assert "\n" not in str(e.value)


def test_a_map_without_its_fmu_and_a_foreign_controller_on_the_monolithic_engine_are_errors(fmus):
    with pytest.raises(ScenarioError, match="fmus.controller.*maps a controller FMU"):
        load_scenario("limits_step_faults", ['fmus.map.controller.z="depth"'])
    from supercav_cosim.runs.scenario_run import run_scenario
    fmu = fmus["AdaptiveFTCController"]
    with pytest.raises(ScenarioError, match="--engine.*runs in the co-simulation"):
        run_scenario("limits_step_faults", "monolithic", overrides=[f"fmus.controller={json.dumps(str(fmu))}",
                                                                   "fmus.map.controller={}"])


def test_run_writes_one_run_named_by_the_model_and_says_once_that_the_laws_do_not_apply(fmus, tmp_path):
    fmu = fmus["AdaptiveFTCController"]
    scenario = tmp_path / "own.toml"
    scenario.write_text(f'[simulation]\nstop = 0.05\nlaws = ["ftc", "backstepping"]\n[fmus]\n'
                        f'controller = {json.dumps(str(fmu))}\n[fmus.map.controller]\nz = "z"\n'
                        '[controller]\nkappa1_1 = 3.0\n[controller.backstepping]\nkappa2_1 = 5.0\n')
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(scenario), "--out", str(tmp_path / "out"),
                        "--fmu-dir", str(Path(fmu).parent)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out" / "own").iterdir()) == ["AdaptiveFTCController.csv",
                                                                           "metrics.json"]
    assert r.stderr.count("do not apply") == 1
    assert "simulation.laws and 1 key(s) of [controller]" in r.stderr  # backstepping's own kappa2_1
    metrics = json.loads((tmp_path / "out" / "own" / "metrics.json").read_text())
    assert list(metrics["laws"]) == ["AdaptiveFTCController"]
    assert metrics["laws"]["AdaptiveFTCController"]["outcome"] == "ok"
    assert math.isfinite(metrics["laws"]["AdaptiveFTCController"]["iae"]["z"])


# ---- a controller written in C, compiled here (tests/foreign/): not built by the project's pipeline -------------
#: our signal -> its variable: w and delta_c_meas left out (not connected: its heave and cav_pos stay 0)
C_MAP = {"z": "depth", "theta": "pitch", "q": "pitch_rate", "delta_f_meas": "fin_pos", "z_d": "depth_ref",
         "theta_d": "pitch_ref", "w_d": "heave_ref", "q_d": "pitch_rate_ref", "delta_f_cmd": "u_fin",
         "delta_c_cmd": "u_cav"}
#: a linear state feedback about the level trim (an LQR of the linearised model; it flies, it does not hold 5 cm)
C_GAINS = {"k_fin_z": -0.03687, "k_fin_theta": -1.92305, "k_fin_w": -0.1848, "k_fin_q": -0.78961,
           "k_cav_z": 0.04648, "k_cav_theta": -5.34406, "k_cav_w": 0.02685, "k_cav_q": -0.4077,
           "u_fin0": 0.0993, "u_cav0": -0.0322}


@pytest.fixture(scope="module")
def c_controllers(tmp_path_factory):
    from foreign.build_controller import build_controller_fmu
    return {v: build_controller_fmu(tmp_path_factory.mktemp(f"c{v}"), v) for v in (2, 3)}


def c_sets(fmu, mapping=C_MAP, gains=C_GAINS):
    return ([f"fmus.controller={json.dumps(str(fmu))}",
             "fmus.map.controller={" + ", ".join(f"{k} = {json.dumps(v)}" for k, v in mapping.items()) + "}"]
            + [f"controller.{k}={v!r}" for k, v in gains.items()])


@pytest.mark.parametrize("version", [2, 3])
def test_a_c_controller_reads_the_mapped_signals_and_its_commands_fly_the_loop(fmus, c_controllers, version):
    """Its commands recomputed from the recorded measurements: u = u0 - (k_z (z_meas - z_d) + k_theta (theta_meas -
    theta_d) + k_w (0 - w_d) + k_q (q_meas - q_d)), w not mapped (its input stays 0); the measured values are not
    the true ones (depth noise, a pitch bias), so the wiring is to the sensor block; the servo's position reaches it
    one sample late (the back edge of the loop); every output it has is a column."""
    sets = ["simulation.stop=0.3", "sensors.z.noise.enabled=true", "sensors.z.noise.std=0.01",
            "sensors.theta.bias.enabled=true", "sensors.theta.bias.offset=0.01", *c_sets(c_controllers[version])]
    s = load_scenario("limits_step_faults", sets)
    assert s.foreign.fmi_version == version and s.runs == ("LinearDepthController",)
    tr = simulate(s, s.runs[0], "cosim", fmu_dir=Path(fmus["AdaptiveFTCController"]).parent)
    assert [c for c in tr.columns if c.startswith("controller.")] == [
        "controller.u_fin", "controller.u_cav", "controller.depth_error", "controller.fin_pos_seen",
        "controller.cav_pos_seen", "controller.delta_f_cmd", "controller.delta_c_cmd"]
    assert tr.time[-1] == pytest.approx(0.3)  # it flew to the end
    assert np.max(np.abs(tr["sensors.z_meas"] - tr["plant.z"])) > 0.005
    e = {x: tr[f"sensors.{x}_meas"] - tr[f"reference.{x}_d"] for x in ("z", "theta", "q")}
    e["w"] = 0.0 - tr["reference.w_d"]
    for actuator in ("fin", "cav"):
        u = C_GAINS[f"u_{actuator}0"] - sum(C_GAINS[f"k_{actuator}_{x}"] * e[x] for x in ("z", "theta", "w", "q"))
        assert np.allclose(tr[f"controller.u_{actuator}"], u, rtol=0, atol=1e-15)
    assert np.array_equal(tr["controller.delta_f_cmd"], tr["controller.u_fin"])
    assert np.array_equal(tr["controller.delta_c_cmd"], tr["controller.u_cav"])
    assert np.array_equal(tr["controller.depth_error"], e["z"])
    seen, position = tr["controller.fin_pos_seen"], tr["faults.delta_f_pos"]
    assert seen[0] == position[0] and np.array_equal(seen[1:-1], position[:-2])
    assert np.all(tr["controller.cav_pos_seen"] == 0.0)  # not mapped


def test_a_c_controller_without_a_command_or_with_a_signal_in_another_unit_is_refused(c_controllers):
    fmu = c_controllers[2]
    without = {k: v for k, v in C_MAP.items() if k != "delta_c_cmd"}
    with pytest.raises(ScenarioError) as e:
        load_scenario("limits_step_faults", c_sets(fmu, without))
    assert e.value.key == "fmus.map.controller.delta_c_cmd"
    assert "missing: LinearDepthController must give delta_c_cmd (rad)" in e.value.reason
    with pytest.raises(ScenarioError, match="'pitch' is in 'rad', expected 'm'"):
        load_scenario("limits_step_faults", c_sets(fmu, {**C_MAP, "z": "pitch"}))
    with pytest.raises(ScenarioError, match="controller.q = 'pitch_rate': .*'pitch_rate' is fed by q_d too"):
        load_scenario("limits_step_faults", c_sets(fmu, {**C_MAP, "q_d": "pitch_rate"}))
    with pytest.raises(ScenarioError, match="controller.mode = 1.5: LinearDepthController's 'mode' is of type"):
        load_scenario("limits_step_faults", c_sets(fmu) + ["controller.mode=1.5"])


def test_the_c_controllers_parameters_come_from_the_scenario_by_their_own_names(fmus, c_controllers, tmp_path):
    fmu = c_controllers[3]
    mapping = "\n".join(f"{k} = {json.dumps(v)}" for k, v in C_MAP.items())
    (tmp_path / "c.toml").write_text(f"[simulation]\nstop = 0.01\n[fmus]\ncontroller = {json.dumps(str(fmu))}\n"
                                     f"[fmus.map.controller]\n{mapping}\n[controller]\nu_fin0 = 0.125\n")
    s = load_scenario(tmp_path / "c.toml", ["controller.u_cav0=-0.0625"])
    assert s.foreign.parameters == {"u_fin0": 0.125, "u_cav0": -0.0625}
    tr = simulate(s, s.runs[0], "cosim", fmu_dir=Path(fmus["AdaptiveFTCController"]).parent)
    assert np.all(tr["controller.u_fin"] == 0.125) and np.all(tr["controller.u_cav"] == -0.0625)  # gains all 0
