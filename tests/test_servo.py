"""The servo of the actuator block and ftc_active's sequential test (model/actuators.py, model/laws/ftc_active.py):
the servo's step by hand and its ramp lag against the continuous second-order loop's, the position sensor by
hand, the CUSUM's threshold against Siegmund's formula and against a Monte Carlo of its run length, the test's
isolation on hand-made residuals, and the law's servo model against the block's servo to the bit."""
from __future__ import annotations

import dataclasses
import json
import math
import random

import numpy as np
import pytest

from supercav_cosim.analysis.metrics import law_metrics
from supercav_cosim.loop.catalog import scenario_dir
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.model.actuators import (
    POSITION_STREAMS,
    ActuatorFaults,
    ActuatorState,
    PositionSensor,
    Servo,
    actuator_output,
    reported_position,
    servo_step,
)
from supercav_cosim.model.laws.ftc_active import ActiveConfig
from supercav_cosim.model.laws.monitor import Monitor, cusum_false_alarm_samples, cusum_threshold, sequential_update
from supercav_cosim.model.parameters import ACTIVE_SPECS, CUSUM_FALSE_ALARM_SAMPLES, FDI_TESTS
from supercav_cosim.model.sensors import standard_normal

REALISTIC = scenario_dir() / "realistic_sensors.toml"


def test_one_servo_step_by_hand():
    # omega_n = 10, zeta = 0.5, dt = 0.01: omega_n dt = 0.1, one sub-step; from rest at 0 towards u = 1:
    # v = 0 + 0.01 (100 (1 - 0) - 10 * 0) = 1.0, p = 0 + 0.01 * 1.0 = 0.01
    servo = Servo(10.0, 0.5)
    assert servo_step(0.0, 0.0, 1.0, 0.01, servo, math.inf, math.inf) == pytest.approx((0.01, 1.0), abs=1e-15)
    # the rate limit clips the speed first: v = 0.5, p = 0.005
    assert servo_step(0.0, 0.0, 1.0, 0.01, servo, 0.5, math.inf) == pytest.approx((0.005, 0.5), abs=1e-15)
    # the magnitude limit stops it: u_max = 0.01, from p = 0.0095 at v = 1: the target is sat(1) = 0.01,
    # v = 1 + 0.01 (100 (0.01 - 0.0095) - 10 * 1) = 0.9005, p = 0.0095 + 0.009005 > 0.01: at the stop, v = 0
    assert servo_step(0.0095, 1.0, 1.0, 0.01, servo, math.inf, 0.01) == (0.01, 0.0)
    # omega_n dt = 1e5 * 0.01 = 1000 > 100: settled within the step, the ideal servo's move within rate dt = 0.02
    assert servo_step(0.0, 0.0, 1.0, 0.01, Servo(1e5, 0.7), 2.0, math.inf) == (0.02, 2.0)


def test_the_servo_lags_a_ramp_as_the_continuous_loop_does():
    # the command u_k = r k h held over each step.  In the steady state of the semi-implicit Euler step, v = r and
    # 0 = wn^2 (u_k - p_k) - 2 zeta wn r, so u_k - p_k = 2 zeta r / wn and p_k+1 = p_k + h r: the lag behind the
    # command held over the last step is 2 zeta r / wn - r h (at 15 Hz, zeta 0.7, 100 deg/s: 1.485 - 0.1 deg)
    wn, zeta, r, h = 2 * math.pi * 15, 0.7, math.radians(100.0), 1e-3
    servo, p, v = Servo(wn, zeta), 0.0, 0.0
    for k in range(1000):
        p, v = servo_step(p, v, r * k * h, h, servo, math.inf, math.inf)
    lag = r * 999 * h - p
    assert lag == pytest.approx(2 * zeta * r / wn - r * h, rel=1e-6)
    assert v == pytest.approx(r, rel=1e-6)
    # the continuous loop p'' = wn^2 (u - p) - 2 zeta wn p' lags the ramp r t by 2 zeta r / wn (final value
    # theorem), the held command by that less r h / 2 on average: the sampled servo within 4 % of it
    assert lag == pytest.approx(2 * zeta * r / wn - r * h / 2, rel=0.04)


def test_the_servo_answers_a_command_one_sample_later():
    f = ActuatorFaults(servo=Servo(2 * math.pi * 15, 0.7))
    first, state = actuator_output(0.1, 0.0, f, ActuatorState())
    assert first.position == first.tau == 0.1             # the first sample sets the position: at rest there
    second, state = actuator_output(0.3, 0.001, f, state)   # moved on the command held since, 0.1: nowhere
    assert second.position == 0.1
    third, _ = actuator_output(0.3, 0.002, f, state)        # now on 0.3: one sub-step from rest,
    wn = 2 * math.pi * 15                                    # v = 1e-3 wn^2 0.2, p = 0.1 + 1e-3 v
    assert third.position == pytest.approx(0.1 + 1e-6 * wn * wn * 0.2, rel=1e-12)


def test_the_position_sensor_by_hand():
    sensor = PositionSensor(0.0, 0, 0.01, 0.02)
    assert reported_position(0.123, sensor, 16, 0, None) == pytest.approx(0.12)   # to the resolution
    assert reported_position(0.131, sensor, 16, 1, 0.12) == 0.12                  # 0.13: within the deadband
    assert reported_position(0.146, sensor, 16, 2, 0.12) == pytest.approx(0.15)   # 0.15: out of it
    noisy = PositionSensor(0.001, 7, 0.0, 0.0)
    assert reported_position(0.2, noisy, 17, 5, None) == 0.2 + 0.001 * standard_normal(7, 17, 5)
    assert POSITION_STREAMS == (16, 17)  # apart from the sensor block's streams 0-3


def test_the_cusum_threshold_follows_from_its_false_alarm_rate():
    # Siegmund: ARL+ = (exp(2 nu b) - 2 nu b - 1) / (2 nu^2), b = h + 1.166; two-sided, half of it.
    # nu = 0.5, h = 3: b = 4.166, (e^4.166 - 4.166 - 1) / 0.5 = (64.45 - 5.166) / 0.5 = 118.6; two-sided 59.3
    assert cusum_false_alarm_samples(3.0, 0.5) == pytest.approx((math.exp(4.166) - 5.166) / 0.5 / 2, rel=1e-12)
    assert cusum_false_alarm_samples(3.0, 0.0) == pytest.approx(4.166 ** 2 / 2)
    h = cusum_threshold(CUSUM_FALSE_ALARM_SAMPLES, 1.0)
    assert cusum_false_alarm_samples(h, 1.0) == pytest.approx(1e9, rel=1e-9)
    default = {s.name: s.default for s in ACTIVE_SPECS}
    assert default["fdi.cusum_threshold"] == pytest.approx(h, abs=1e-9)
    assert default["fdi.cusum_drift"] == 1.0


def test_the_cusum_run_length_on_white_noise_matches_siegmund():
    # an independent path: the two-sided CUSUM of sequential_update run on N(0, 1) draws until it fires, 400 times
    cfg = ActiveConfig(residual_std=1.0, cusum_drift=0.5, cusum_threshold=3.0)
    rng = random.Random(3)
    lengths = []
    for _ in range(400):
        m, k = Monitor(), 0
        while m.alarm_since is None:
            m, _ = sequential_update(m, rng.gauss(0.0, 1.0), 0.0, float(k), cfg)
            k += 1
        lengths.append(k - 1)   # the first sample sets no statistic (no model yet), so count from the second
    assert np.mean(lengths) == pytest.approx(cusum_false_alarm_samples(3.0, 0.5), rel=0.12)


def test_the_sequential_test_isolates_a_lock_a_slow_servo_and_clears_a_transient():
    cfg = ActiveConfig(test=FDI_TESTS["cusum"], residual_std=0.001, cusum_drift=1.0, cusum_threshold=9.9,
                       persistence=0.003, still_band=0.002)
    # the servo stays at 0.100 while the model says 0.105: r = -5 sigma, g- grows by 4 a sample: 4, 8, 12 > 9.9
    m, again = sequential_update(Monitor(), 0.1, None, 0.0, cfg)
    for k, g in ((1, 4.0), (2, 8.0)):
        m, again = sequential_update(m, 0.1, 0.105, k * 1e-3, cfg)
        assert m.cusum_down == pytest.approx(g) and m.alarm_since is None and not again
    m, again = sequential_update(m, 0.1, 0.105, 3e-3, cfg)
    assert m.alarm_since == 3e-3 and m.anchor == 0.1 and not m.locked
    # still within the band (0.1009 - 0.1 <= 0.002) through 3 ms, the model 0.005 away: locked at the mean of the
    # four reports
    reports = [0.1, 0.1009, 0.0995, 0.1]
    for k, p in enumerate(reports[1:], start=4):
        m, again = sequential_update(m, p, 0.105, k * 1e-3, cfg)
    assert m.locked and again and m.angle == pytest.approx(sum(reports) / 4)
    # a slow servo: it moves 0.001 a sample (1 rad/s) after the alarm, 0.003 through the 3 ms, more than twice a
    # band of 0.001, and below 0.95 * 3.5 rad/s
    cfg = dataclasses.replace(cfg, still_band=0.001)
    # while the model moved 0.0035 a sample: 0.0105 - 0.003 = 0.0075 further, more than twice the band
    slow = Monitor(0.1, alarm_since=0.0, anchor=0.1, total=0.1, count=1, model_anchor=0.2)
    for k in range(1, 4):
        slow, again = sequential_update(slow, 0.1 + k * 1e-3, 0.2 + k * 3.5e-3, k * 1e-3, cfg, believed_rate=3.5)
    assert slow.rate == pytest.approx(1.0) and slow.slow and not slow.locked and again
    # the same, the model moving only as far as the servo (a servo lagging more than the model, not slow)
    lagging = Monitor(0.1, alarm_since=0.0, anchor=0.1, total=0.1, count=1, model_anchor=0.2)
    for k in range(1, 4):
        lagging, again = sequential_update(lagging, 0.1 + k * 1e-3, 0.2 + k * 1e-3, k * 1e-3, cfg, believed_rate=3.5)
    assert not lagging.slow and not lagging.locked and lagging.alarm_since is None and not again
    # the same move at the believed rate: a transient, the statistics start again
    fast = Monitor(0.1, alarm_since=0.0, anchor=0.1, total=0.1, count=1)
    for k in range(1, 4):
        fast, again = sequential_update(fast, 0.1 + k * 1e-3, 0.2, k * 1e-3, cfg, believed_rate=1.0)
    assert not fast.slow and not fast.locked and fast.alarm_since is None and fast.cusum_down == 0.0 and not again
    # still, but the model within the band of it (a servo at a turning point): no lock
    turning = Monitor(0.1, alarm_since=0.0, anchor=0.1, total=0.1, count=1, model_anchor=0.1)
    for k in range(1, 4):
        turning, again = sequential_update(turning, 0.1, 0.1005, k * 1e-3, cfg)
    assert not turning.locked and not turning.slow and turning.alarm_since is None


def test_the_spread_of_the_residual_grows_with_the_servo_models_lag():
    # s = sqrt(0.001^2 + (0.2 * 0.02)^2) = sqrt(1e-6 + 1.6e-5) = 0.0041231: a residual of 0.005 is 1.2127 s,
    # g+ = 1.2127 - 1 = 0.2127; without a lag it would be 5 - 1 = 4
    cfg = ActiveConfig(residual_std=0.001, cusum_drift=1.0, servo_tolerance=0.2)
    m, _ = sequential_update(Monitor(0.0), 0.105, 0.1, 0.0, cfg, lag=0.02)
    assert m.cusum_up == pytest.approx(0.005 / math.sqrt(1.7e-5) - 1.0, rel=1e-12)
    m, _ = sequential_update(Monitor(0.0), 0.105, 0.1, 0.0, cfg, lag=0.0)
    assert m.cusum_up == pytest.approx(4.0)


def _realistic(*sets: str):
    return load_scenario(REALISTIC, ["simulation.stop=1.5", 'simulation.laws=["ftc_active"]', *sets])


def test_the_laws_servo_model_is_the_block_servo_to_the_bit():
    # exact position sensors: the residual against the law's servo model is 0 at every sample, while the servo
    # lags the command (the threshold test's residual against the command would not be)
    exact = [f"faults.{a}.servo.sensor.{k}=0.0" for a in ("fin", "cavitator")
             for k in ("noise_std", "quantization", "deadband")]
    tr = simulate(_realistic(*exact), "ftc_active", "monolithic")
    for a, letter in (("fin", "f"), ("cavitator", "c")):
        assert np.all(tr[f"controller.{a}_residual"] == 0.0)
        lag = tr[f"faults.delta_{letter}_pos"][1:] - tr[f"controller.delta_{letter}_cmd"][:-1]
        assert np.max(np.abs(lag)) > math.radians(0.25)
    # the law believes the block's servo by default: a fin servo 10 % slower than it believes leaves a residual
    slower = ["faults.fin.servo.natural_frequency=84.82", "controller.limits.fin.natural_frequency=94.25"]
    tr = simulate(_realistic(*exact, *slower), "ftc_active", "monolithic")
    assert np.max(tr["controller.fin_residual"]) > 0.0 and np.all(tr["controller.cavitator_residual"] == 0.0)


def test_on_realistic_sensors_a_lock_is_isolated_and_noise_raises_no_alarm():
    s = _realistic()
    tr = simulate(s, "ftc_active", "monolithic")
    assert not tr["controller.fin_alarm"].any() and not tr["controller.cavitator_alarm"].any()
    assert np.std(tr["controller.fin_residual"][10:]) > 0.01 * math.radians(0.05)  # the residual is alive
    locks = law_metrics(tr, s, "ftc_active")["locks"]
    assert locks["false_alarms"] == 0 and locks["false_isolations"] == 0 and locks["residual_nonzero"]
    # a threshold far below its false-alarm design: the same flight raises alarms, and the metrics count them
    s = _realistic("controller.ftc_active.fdi.cusum_threshold=0.5")
    tr = simulate(s, "ftc_active", "monolithic")
    rises = sum(int(np.sum(np.diff(tr[f"controller.{a}_alarm"].astype(int)) == 1)) for a in ("fin", "cavitator"))
    assert rises > 0 and law_metrics(tr, s, "ftc_active")["locks"]["false_alarms"] == rises
    lock = ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=true",
            "faults.cavitator.stuck.onset=1.0"]
    tr = simulate(_realistic(*lock), "ftc_active", "monolithic")
    t, locked = tr.time, tr["controller.cavitator_locked"] > 0.5
    assert not tr["controller.cavitator_alarm"][t < 1.0].any()
    isolated = t[np.argmax(locked)]
    assert locked.any() and 1.0 < isolated <= 1.15 and not tr["controller.cavitator_slow"].any()


def test_the_monitor_and_the_servo_model_go_through_state_and_restore_mid_alarm():
    from supercav_cosim.model.blocks.controller_block import ControllerBlock
    cfg = load_scenario(REALISTIC).controller("ftc_active")
    block = ControllerBlock(cfg)
    t, h = 0.0, 1e-3

    def inputs(k):  # the fin reports 0.2 rad from the tenth sample: an alarm, then the isolation window
        return (0.0, 0.0, 3.0, 0.0) + (0.0,) * 10 + ((0.2 if k >= 10 else 0.01 * k), 0.0)

    for k in range(14):
        block.outputs(inputs(k), t)
        block.advance(inputs(k), t, h)
        t += h
    saved = json.loads(json.dumps(block.state()))   # through JSON, as an FMU state is
    fin = saved["active"]["monitors"][0]
    assert fin[10] is not None and saved["filter"]["servo"] is not None   # mid-alarm, with a servo model
    after = [block.outputs(inputs(14), t), block.advance(inputs(14), t, h), block.state()]
    again = ControllerBlock(cfg)
    again.restore(saved)
    assert [again.outputs(inputs(14), t), again.advance(inputs(14), t, h), again.state()] == after


def test_the_estimator_takes_the_laws_planing_reading_while_a_lock_is_flown():
    from supercav_cosim.model.blocks.controller_block import ControllerBlock
    from supercav_cosim.model.nominal import NominalModel, with_planing
    from supercav_cosim.model.parameters import ESTIMATOR_PLANING
    off = NominalModel(planing_model="off")
    assert with_planing(off, ESTIMATOR_PLANING["paper"]).planing_model == "paper"
    assert with_planing(off, ESTIMATOR_PLANING["nominal"]) is off and with_planing(off, ESTIMATOR_PLANING["law"]) is off
    cfg = load_scenario(REALISTIC).controller("ftc_active")    # nominal "off", reconfig "paper", estimator "law"
    block = ControllerBlock(cfg)
    t, h = 0.0, 1e-3
    seen, cavitator = [], 0.0
    for k in range(60):  # the fin reports 0.2 rad from the tenth sample, the cavitator where its model has it
        inputs = (0.0, 0.0, 3.0, 0.0) + (0.0,) * 10 + ((0.2 if k >= 10 else 0.0), cavitator)
        sample = block._sample(inputs, t)[0]
        fin, cav = sample[1].monitors
        assert not cav.locked
        seen.append((fin.locked, block._estimating_model(sample).planing_model))
        cavitator = sample[0].servo[1][0]
        block.outputs(inputs, t)
        block.advance(inputs, t, h)
        t += h
    assert seen[0] == (False, "off") and seen[-1] == (True, "paper")
    assert all(model == ("paper" if locked else "off") for locked, model in seen)


def test_the_threshold_test_compares_with_the_servo_model_when_the_law_has_one():
    # limits_step_faults with 15 Hz servos the laws know: the servo lags the command by degrees, which against the
    # command (the ideal servo's residual) crosses the 0.5 deg threshold; against the model it does not
    servo = [f"actuators.{a}.natural_frequency=94.24777960769379" for a in ("fin", "cavitator")]
    s = load_scenario(scenario_dir() / "limits_step_faults.toml", servo + ["simulation.stop=4.0",
                                                                            'simulation.laws=["ftc_active"]'])
    tr = simulate(s, "ftc_active", "monolithic")
    assert tr.time[-1] == pytest.approx(4.0)
    for a in ("fin", "cavitator"):
        assert not tr[f"controller.{a}_locked"].any() and not tr[f"controller.{a}_alarm"].any()
    lag = tr["faults.delta_f_pos"][1:] - tr["controller.delta_f_cmd"][:-1]
    assert np.max(np.abs(lag)) > math.radians(0.5)
