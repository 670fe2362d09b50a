"""The actuator block (18) with the paper's faults (41), (42) and the other fault kinds."""
import math

import pytest

from supercav_cosim.model.actuators import ActuatorFaults, ActuatorState, actuator_output, saturation
from supercav_cosim.model.blocks.actuator_block import ActuatorBlock
from supercav_cosim.model.specs import ParameterError
from supercav_cosim.model.windows import Oscillation, Window

PAPER = ActuatorFaults(effectiveness_window=Window(True, 5.0), effectiveness=Oscillation(0.8, 0.1, 0.2 * math.pi),
                       bias_window=Window(True, 5.0),
                       bias=Oscillation(math.radians(0.01), math.radians(0.01), 0.5 * math.pi))


def run(f, commands, times):
    state = ActuatorState()
    out = []
    for u, t in zip(commands, times):
        sample, state = actuator_output(u, t, f, state)
        out.append(sample.tau)
    return out


def test_saturation_eq_18():
    assert [saturation(u, 0.5) for u in (-2.0, -0.5, 0.1, 0.5, 3.0)] == [-0.5, -0.5, 0.1, 0.5, 0.5]
    assert saturation(1e9, math.inf) == 1e9


def test_paper_faults_41_42_by_hand():
    # t = 4.999: no fault, tau = u
    s, _ = actuator_output(0.1, 4.999, PAPER, ActuatorState())
    assert (s.tau, s.g, s.d) == (0.1, 1.0, 0.0)
    # t = 5: g = 0.8 + 0.1 cos(pi) = 0.7;  d = 0.01 + 0.01 sin(2.5 pi) = 0.02 deg = 3.49066e-4 rad
    # tau = 0.7 * 0.1 + 3.49066e-4 = 0.0703491
    s, _ = actuator_output(0.1, 5.0, PAPER, ActuatorState())
    assert s.g == pytest.approx(0.7, abs=1e-15)
    assert s.d == pytest.approx(3.49066e-4, rel=1e-5)
    assert s.tau == pytest.approx(0.0703491, rel=1e-6)
    # t = 6: g = 0.8 + 0.1 cos(1.2 pi) = 0.8 - 0.0809017 = 0.719098;  d = 0.01 + 0.01 sin(3 pi) = 0.01 deg
    s, _ = actuator_output(-0.2, 6.0, PAPER, ActuatorState())
    assert s.g == pytest.approx(0.719098, rel=1e-6)
    assert s.d == pytest.approx(math.radians(0.01), rel=1e-9)
    assert s.tau == pytest.approx(-0.2 * 0.719098 + 1.74533e-4, rel=1e-5)


def test_order_is_saturation_then_multiplicative_then_additive():
    f = ActuatorFaults(u_max=0.3, effectiveness_window=Window(True, 0.0), effectiveness=Oscillation(0.5),
                       bias_window=Window(True, 0.0), bias=Oscillation(0.01))
    s, _ = actuator_output(1.0, 0.0, f, ActuatorState())
    assert s.tau == pytest.approx(0.5 * 0.3 + 0.01)


def test_fault_window_ends():
    f = ActuatorFaults(bias_window=Window(True, 1.0, 2.0), bias=Oscillation(0.05))
    assert run(f, [0.0] * 4, [0.5, 1.0, 1.999, 2.0]) == [0.0, 0.05, 0.05, 0.0]


def test_onset_reached_by_accumulated_time_round_off():
    # a host that adds 0.1 fifty times reaches 4.999999999999998, not 5
    t = 0.0
    for _ in range(50):
        t += 0.1
    assert t != 5.0
    f = ActuatorFaults(bias_window=Window(True, 5.0), bias=Oscillation(0.05))
    assert run(f, [0.0], [t]) == [0.05]


def test_stuck_at_position_at_onset_then_released():
    f = ActuatorFaults(stuck_window=Window(True, 1.0, 2.0), stuck_hold=True)
    out = run(f, [0.1, 0.2, 0.3, 0.4, 0.5], [0.0, 0.5, 1.0, 1.5, 2.0])
    # the position before onset was 0.2; it stays there until 2.0, then follows again
    assert out == [0.1, 0.2, 0.2, 0.2, 0.5]


def test_stuck_at_given_angle():
    f = ActuatorFaults(stuck_window=Window(True, 0.0), stuck_hold=False, stuck_angle=-0.05)
    assert run(f, [0.1, 0.3], [0.0, 1.0]) == [-0.05, -0.05]


def test_rate_limit():
    # 0.1 rad/s, steps of 0.5 s: at most 0.05 rad per sample; the first sample has no previous position
    f = ActuatorFaults(rate=0.1)
    assert run(f, [0.0, 1.0, 1.0, -1.0], [0.0, 0.5, 1.0, 1.5]) == pytest.approx([0.0, 0.05, 0.1, 0.05])


def test_rate_limit_with_onset():
    f = ActuatorFaults(rate=0.1, rate_window=Window(True, 1.0))
    assert run(f, [0.0, 1.0, 0.0], [0.0, 0.5, 1.0]) == pytest.approx([0.0, 1.0, 0.95])


def test_fault_config_from_values_and_events():
    cfg = ActuatorBlock.configure({"fin.bias.enabled": True, "fin.bias.onset": 5.0, "fin.bias.end": 7.0,
                                   "cavitator.stuck.enabled": True, "cavitator.stuck.onset": 3.0,
                                   "cavitator.u_max": 0.4})
    assert cfg.event_times() == [3.0, 5.0, 7.0]
    assert cfg.cavitator.u_max == 0.4 and cfg.fin.u_max == math.inf


def test_fault_window_end_before_onset_is_rejected():
    with pytest.raises(ParameterError) as e:
        ActuatorBlock.configure({"fin.bias.onset": 5.0, "fin.bias.end": 4.0})
    assert e.value.name == "fin.bias.end"


@pytest.mark.parametrize("name,value", [("fin.u_max", 0.0), ("fin.u_max", -1.0), ("fin.rate_limit.rate", 0.0),
                                        ("cavitator.bias.offset", math.nan), ("fin.stuck.hold", 2)])
def test_bad_fault_parameter_is_rejected(name, value):
    with pytest.raises(ParameterError) as e:
        ActuatorBlock.configure({name: value})
    assert e.value.name == name


def test_the_fault_onset_is_the_first_fault_not_the_actuator_s_own_limits():
    # a saturation and a rate limit from the start are the actuator's properties: the onset is the bias's, 5 s
    # (the rate limit's window starts at 0 by default, which was once taken for the onset)
    cfg = ActuatorBlock.configure({"fin.u_max": 0.4, "fin.rate_limit.rate": 3.0, "cavitator.rate_limit.rate": 3.0,
                                "fin.bias.enabled": True, "fin.bias.onset": 5.0,
                                "cavitator.effectiveness.enabled": True, "cavitator.effectiveness.onset": 7.0})
    assert cfg.fault_onsets(0.0) == {"fin.bias": 5.0, "cavitator.effectiveness": 7.0}
    assert cfg.fault_onset(0.0) == 5.0
    assert ActuatorBlock.configure({"fin.u_max": 0.4, "fin.rate_limit.rate": 3.0}).fault_onset(0.0) is None


def test_a_rate_limit_that_begins_later_is_a_fault():
    cfg = ActuatorBlock.configure({"fin.rate_limit.rate": 3.0, "fin.rate_limit.onset": 3.0,
                                "cavitator.stuck.enabled": True, "cavitator.stuck.onset": 4.0})
    assert cfg.fault_onsets(0.0) == {"fin.rate_limit": 3.0, "cavitator.stuck": 4.0}
    # ... but not when the run itself starts there
    assert cfg.fault_onsets(3.0) == {"cavitator.stuck": 4.0}


def test_a_disabled_rate_limit_limits_nothing_and_is_no_event():
    defaults = {s.name[len("fin."):]: s.default for s in ActuatorBlock.PARAMETERS if s.name.startswith("fin.")}
    on = ActuatorFaults.from_values("fin", {**defaults, "rate_limit.rate": 0.1})
    off = ActuatorFaults.from_values("fin", {**defaults, "rate_limit.rate": 0.1, "rate_limit.enabled": False})
    # 0.1 rad/s over 0.5 s: at most 0.05 rad a sample when enabled (the default); the command as it is when not
    assert run(on, [0.0, 1.0], [0.0, 0.5]) == pytest.approx([0.0, 0.05])
    assert run(off, [0.0, 1.0], [0.0, 0.5]) == [0.0, 1.0]
    assert ActuatorBlock.configure({"fin.rate_limit.rate": 0.1, "fin.rate_limit.onset": 2.0}).event_times() == [2.0]
    assert ActuatorBlock.configure({"fin.rate_limit.rate": 0.1, "fin.rate_limit.onset": 2.0,
                                 "fin.rate_limit.enabled": False}).event_times() == []
