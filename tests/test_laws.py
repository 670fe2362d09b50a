"""The control laws behind one interface (supercav_cosim/model/laws/): the registry against the declarations, the
controller block's outputs by name from the law it holds, each law's memory through state/restore, the scenario's
per-law tables, and the blocks' event sources."""
import math

import pytest

from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.model.blocks.actuator_block import ActuatorBlock
from supercav_cosim.model.blocks.controller_block import ControllerBlock
from supercav_cosim.model.blocks.plant_block import PlantBlock
from supercav_cosim.model.blocks.sensor_block import SensorBlock
from supercav_cosim.model.laws import REGISTRY, law_class
from supercav_cosim.model.laws.backstepping import backstepping_control
from supercav_cosim.model.laws.law import ControlLaw
from supercav_cosim.model.parameters import ACTIVE_SPECS, ADAPTATION_SPECS, LAW_DECLARATIONS, LAWS
from supercav_cosim.model.reference import reference_sample

LIMITS = "limits_step_faults"
#: a measured (z, theta, w, q); the controller's inputs are these, the ten of the external reference, and the two
#: reported positions
STATE = (-0.2, 0.01, 1.5, 0.02)


def test_every_declared_law_is_registered_under_its_name_in_a_file_of_its_own():
    assert list(REGISTRY) == sorted(LAWS, key=LAWS.get)
    for name, law in REGISTRY.items():
        assert issubclass(law, ControlLaw) and law.name == name and law_class(name) is law
        assert law.__module__ == f"supercav_cosim.model.laws.{name}"


def test_the_law_parameter_is_built_from_the_declarations():
    spec = ControllerBlock.table()["law"]
    assert spec.choices == LAWS and (spec.min, spec.max) == (0, 3)
    for name, (code, what) in LAW_DECLARATIONS.items():
        assert f"{code} = {what}" in spec.description and spec.choice_name(code) == name


def test_the_controller_declares_each_laws_own_parameters_once():
    names = [s.name for s in ControllerBlock.PARAMETERS]
    assert len(names) == len(set(names))
    assert all(s.name in names for law in REGISTRY.values() for s in law.PARAMETERS)
    # the paper's laws have none; the constrained law its robust adaptation, ftc_active that and its monitor's
    assert REGISTRY["ftc"].PARAMETERS == [] and REGISTRY["backstepping"].PARAMETERS == []
    assert REGISTRY["ftc_constrained"].PARAMETERS == ADAPTATION_SPECS
    assert REGISTRY["ftc_active"].PARAMETERS == ADAPTATION_SPECS + ACTIVE_SPECS


def _block(law: str, **values) -> ControllerBlock:
    return ControllerBlock.from_values({"law": LAWS[law], **values})


def test_the_block_gives_the_laws_outputs_by_name_and_the_reference_its_own():
    block = _block("backstepping", **{"reference.z": -1.0})
    inputs = STATE + (0.0,) * 10 + (0.0, 0.0)
    out = dict(zip([s.name for s in ControllerBlock.OUTPUTS], block.outputs(inputs, 0.0)))
    cfg = block.config
    # the conventional law (25) at the same state and reference, computed without the block
    s = backstepping_control(STATE, reference_sample(cfg.reference, 0.0, cfg.model.vehicle.V), cfg.model, cfg.gains)
    assert (out["delta_f_cmd"], out["delta_c_cmd"]) == s.u == (out["delta_f_law"], out["delta_c_law"])
    assert (out["e2_1"], out["e2_2"]) == s.e2
    assert (out["z_d"], out["theta_d"], out["w_d"], out["q_d"]) == (-1.0, 0.0, 0.0, 0.0)
    # no adaptation: rho_hat stays at its start, epsilon(0) = epsilon0; no monitor: its outputs at their starts
    assert (out["rho_hat_1"], out["rho_hat_2"], out["epsilon"]) == (10.0, 2.0, 20.0)
    assert (out["fin_residual"], out["cavitator_residual"], out["fin_locked"], out["cavitator_locked"]) == \
        (0.0, 0.0, False, False)


@pytest.mark.parametrize("law", list(LAWS))
def test_each_laws_memory_goes_through_state_and_restore(law):
    cfg = load_scenario(LIMITS).controller(law)
    block = ControllerBlock(cfg)
    t, h = 0.0, 1e-3
    for k in range(30):
        # the fin reports a position stuck at 0.2 rad from the tenth sample (ftc_active isolates it)
        inputs = STATE + (0.0,) * 10 + ((0.2 if k >= 10 else 0.0), 0.0)
        block.outputs(inputs, t)
        block.advance(inputs, t, h)
        t += h
    saved = block.state()
    after = [block.outputs(inputs, t), block.advance(inputs, t, h), block.state()]
    again = ControllerBlock(cfg)
    again.restore(saved)
    assert [again.outputs(inputs, t), again.advance(inputs, t, h), again.state()] == after
    # the block's own memory: the prefilter's and the estimator's (None: off)
    assert saved["estimator"] is None
    assert set(saved) == {"ftc": {"rho_hat"}, "backstepping": set(), "ftc_constrained": {"rho_hat", "filter"},
                          "ftc_active": {"rho_hat", "filter", "active"}}[law] | {"shaping", "estimator"}


def test_ftc_active_takes_ftc_constrained_s_table_then_its_own(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[simulation]\nstop = 1.0\nlaws = ["ftc_constrained", "ftc_active"]\n'
                    '[controller]\nkappa1_1 = 3.0\nlambda = 5.0\n[controller.ftc_constrained]\nkappa1_1 = 4.0\n'
                    'kappa1_2 = 6.0\n[controller.ftc_active]\nkappa1_2 = 7.0\n', encoding="utf-8")
    s = load_scenario(path)
    assert s.controller("ftc_constrained").gains.kappa1 == (4.0, 6.0)
    active = s.controller("ftc_active")
    assert active.gains.kappa1 == (4.0, 7.0) and active.gains.lam == 5.0
    assert s.controller("ftc").gains.kappa1 == (3.0, 20.0)   # the defaults' kappa1_2


def test_the_blocks_declare_their_event_sources():
    actuator = ActuatorBlock.event_sources()
    # per actuator, the onset and the end of four windows: rate limit, effectiveness, bias, stuck
    assert len(actuator) == 2 * 4 * 2
    assert actuator["fin.rate_limit.onset"] == actuator["fin.rate_limit.end"] == "fin.rate_limit.enabled"
    assert actuator["cavitator.stuck.end"] == "cavitator.stuck.enabled"
    # per measured signal (z, theta, w, q), five windows: scale, bias, drift, noise, freeze
    assert len(SensorBlock.event_sources()) == 4 * 5 * 2
    assert SensorBlock.event_sources()["theta.noise.onset"] == "theta.noise.enabled"
    assert PlantBlock.event_sources() == {} and ControllerBlock.event_sources() == {}
    flags = {s.name: s for s in ActuatorBlock.PARAMETERS}
    assert all(flags[f].kind is bool for f in actuator.values())


def test_a_law_not_declared_cannot_be_defined():
    with pytest.raises(ValueError, match="not declared"):
        type("Nameless", (ControlLaw,), {"name": "pid"})


def test_the_monitor_s_residual_is_the_reported_position_less_the_previous_command():
    """ftc_active through the block, by name: the fin reports 0.2 rad where it was commanded u_0; the residual at
    the next sample is |0.2 - u_0|, the cavitator's 0 (it reports what it was commanded)."""
    block = _block("ftc_active", **{"limits.fin.u_max": 0.4363, "limits.cavitator.u_max": 0.2618})
    names = [s.name for s in ControllerBlock.OUTPUTS]
    first = STATE + (0.0,) * 12
    u0 = dict(zip(names, block.outputs(first, 0.0)))
    block.advance(first, 0.0, 1e-3)
    second = STATE + (0.0,) * 10 + (0.2, u0["delta_c_cmd"])
    out = dict(zip(names, block.outputs(second, 1e-3)))
    assert out["fin_residual"] == abs(0.2 - u0["delta_f_cmd"]) and out["cavitator_residual"] == 0.0
    assert math.isfinite(out["delta_f_cmd"]) and out["fin_locked"] is False
