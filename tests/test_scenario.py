"""Scenario loading: every bad key or value is a one-line error naming the file, the key and the value."""
import subprocess
import sys

import pytest
from paths import ROOT

from supercav_cosim.loop.scenario import ScenarioError, load_scenario

GOOD = """
[simulation]
stop = 1.0
step = 0.01
laws = ["ftc", "backstepping"]
[plant]
theta0 = 0.01
[reference]
z = -1.0
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_every_shipped_scenario_loads():
    paths = sorted((ROOT / "scenarios").glob("*.toml"))
    assert len(paths) >= 4
    for p in paths:
        s = load_scenario(p)
        assert s.laws and s.stop > s.start


def test_plant_and_controller_parameters_are_separate(tmp_path):
    s = load_scenario(write(tmp_path, GOOD + "[controller.nominal]\nsigma = 0.031\n"))
    assert s.config("plant").vehicle.sigma == 0.03
    assert s.controller("ftc").model.vehicle.sigma == 0.031
    assert s.component_parameters("backstepping")["controller"]["law"] == 1
    assert s.component_parameters("ftc")["controller"]["nominal.sigma"] == 0.031


BAD = [
    ("[simulation]\nstop = 1.0\nsteps = 0.1\n", "simulation.steps", "unknown key"),
    ("[simulation]\nstop = 1.0\n[plant]\nspeed = 70.0\n", "plant.speed", "unknown key"),
    ("[simulation]\nstop = 1.0\n[plant]\nV = \"fast\"\n", "plant.V", "expected a number"),
    ("[simulation]\nstop = 1.0\n[plant]\nsigma = -0.03\n", "plant.sigma", "must be >= 1e-06"),
    ("[simulation]\nstop = 1.0\n[plant]\nsigma = nan\n", "plant.sigma", "NaN"),
    ("[simulation]\nstop = 1.0\n[plant]\nR = 0.2\n", "plant.R", "cavity radius"),
    ("[simulation]\nstop = 1.0\n[controller.nominal]\nL = 0.0\n", "controller.nominal.L", "must be >= 0.001"),
    ("[simulation]\nstart = 2.0\nstop = 1.0\n", "simulation.stop", "must be > simulation.start"),
    ("[simulation]\nstop = 1.0\nstep = 0.0\n", "simulation.step", "must be > 0"),
    ("[simulation]\nstop = 1.0\nstep = -0.001\n", "simulation.step", "must be > 0"),
    ("[simulation]\nstop = inf\n", "simulation.stop", "finite"),
    ("[simulation]\nstop = 1.0\nlaws = [\"pid\"]\n", "simulation.laws", "expected a list"),
    ("[simulation]\nstop = 1.0\n[controller]\nlaw = \"ftc\"\n", "controller.law", "simulation.laws"),
    ("[simulation]\nstop = 1.0\n[controller]\nkappa1_1 = 0.0\n", "controller.kappa1_1", "must be > 0"),
    ("[simulation]\nstop = 1.0\n[reference]\nkind = \"zigzag\"\n", "reference.kind", "expected one of"),
    ("[simulation]\nstop = 1.0\n[faults.fin]\nu_max = -1.0\n", "faults.fin.u_max", "must be > 0"),
    ("[simulation]\nstop = 1.0\n[faults.fin.bias]\nonset = 2.0\nend = 1.0\n", "faults.fin.bias.end", "must be >"),
    ("[simulation]\nstop = 1.0\n[faults.rudder]\nu_max = 1.0\n", "faults.rudder.u_max", "unknown key"),
    ("[simulation]\nstop = 1.0\n[fmus]\nplant = \"missing.fmu\"\n", "fmus.plant", "no such FMU"),
    ("[simulation]\nstop = 1.0\n[metrics]\nwindows = [[3.0, 2.0]]\n", "metrics.windows", "t0 < t1"),
    ("[simulation]\nstop = 1.0\n[plants]\nV = 1.0\n", "plants", "unknown key"),
    ("[simulation]\nstop = 1.0\n[controller.reference]\nkind = \"sine\"\n", "controller.reference.kind",
     "[reference] table"),
    ("[plant]\nV = 75.0\n", "simulation.stop", "missing"),
    ("[simulation]\nstop = 1.0\n[actuators.fin]\nu_max = -1.0\n", "actuators.fin.u_max", "must be > 0"),
    ("[simulation]\nstop = 1.0\n[actuators.fin]\nrate_limit = 1.0\n", "actuators.fin.rate_limit", "unknown key"),
    ("[simulation]\nstop = 1.0\n[actuators.rudder]\nu_max = 1.0\n", "actuators.rudder", "one of ['fin'"),
    ("[simulation]\nstop = 1.0\n[actuators.fin]\nrate = 2.0\n[faults.fin.rate_limit]\nrate = 2.0\n",
     "actuators.fin.rate", "also given as faults.fin.rate_limit.rate"),
]


@pytest.mark.parametrize("text,key,reason", BAD, ids=[b[1] for b in BAD])
def test_bad_scenario_names_file_key_and_value(tmp_path, text, key, reason):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and key in msg and reason in msg
    assert "\n" not in msg


def test_not_toml(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "[simulation\nstop = 1"))


def test_set_override(tmp_path):
    p = write(tmp_path, GOOD)
    s = load_scenario(p, ["plant.sigma=0.031", "simulation.step=0.005", "reference.kind=sine"])
    assert s.config("plant").vehicle.sigma == 0.031 and s.step == 0.005 and s.controller("ftc").reference.kind == "sine"
    with pytest.raises(ScenarioError) as e:
        load_scenario(p, ["plant.V=-3"])
    assert "--set plant.V=-3" in str(e.value) and "plant.V" in str(e.value)


def test_cli_bad_scenario_exits_2_with_one_line_and_writes_nothing(tmp_path):
    p = write(tmp_path, "[simulation]\nstop = 1.0\nstep = -0.1\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(p), "--out", str(out), "--engine",
                        "monolithic"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "simulation.step" in lines[0] and "-0.1" in lines[0] and str(p) in lines[0]
    assert "Traceback" not in r.stderr
    assert not out.exists() or not any(out.iterdir())


def test_cli_missing_file_exits_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(tmp_path / "nope.toml"), "--engine",
                        "monolithic"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "no such file" in r.stderr


def test_the_actuators_limits_are_the_actuator_block_s_parameters(tmp_path):
    """[actuators.<a>] u_max and rate are the actuator block's <a>.u_max and <a>.rate_limit.rate (the limits
    are the actuator's, not a fault); the block's own keys keep working, in a file and through --set, where
    the later assignment wins."""
    by_section = load_scenario(write(tmp_path, GOOD + "[actuators.fin]\nu_max = 0.4\nrate = 3.0\n", "a.toml"))
    by_block = load_scenario(write(tmp_path, GOOD + "[faults.fin]\nu_max = 0.4\n[faults.fin.rate_limit]\n"
                                                    "rate = 3.0\n", "b.toml"))
    assert by_section.values == by_block.values
    faults = by_section.config("faults").fin
    assert (faults.u_max, faults.rate) == (0.4, 3.0)
    assert by_section.controller("ftc_constrained").limits.u_max[0] == 0.4   # and the law believes them
    limits = ROOT / "scenarios" / "limits_step_faults.toml"               # gives its limits in [actuators]
    assert load_scenario(limits, ["faults.fin.rate_limit.rate=1.0"]).config("faults").fin.rate == 1.0
    assert load_scenario(limits, ["actuators.fin.rate=2.0"]).config("faults").fin.rate == 2.0
