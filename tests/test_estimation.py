"""The state estimator (model/estimation.py) and the bounded adaptation (model/laws/adaptation.py): gains against
the discrete Riccati equation solved by SciPy (an independent path), the estimator's memory through an FMU state,
and the adaptation's projection, dead zone and leakage on hand-computed values."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from supercav_cosim.model.blocks.controller_block import ControllerBlock
from supercav_cosim.model.estimation import (
    EstimatorConfig,
    EstimatorMemory,
    corrected,
    linear_model,
    predicted,
    steady_state_gains,
)
from supercav_cosim.model.laws.adaptation import AdaptationBounds, advance_adaptation
from supercav_cosim.model.laws.law import ControlGains
from supercav_cosim.model.nominal import NominalModel
from supercav_cosim.model.parameters import LAWS

scipy_linalg = pytest.importorskip("scipy.linalg")

MODEL = NominalModel()
H = 1e-3


def _config(measured=(True, True, False, True), period=(0.0,) * 4, delay=(0.0,) * 4) -> EstimatorConfig:
    base = EstimatorConfig(True)
    signals = tuple(dataclasses.replace(b, measured=m, period=p, delay=d)
                    for b, m, p, d in zip(base.signals, measured, period, delay))
    return dataclasses.replace(base, signals=signals, accel_noise=(1e-3, 1e-3), disturbance_noise=(0.01, 0.01))


def _riccati(config: EstimatorConfig, steps: int):
    """(F, the a-priori covariance of the steady state, H, R) of the filter that measures every signal of ``config``
    once every ``steps`` steps, by SciPy's DARE on the model lifted over those steps."""
    a = np.array(linear_model(MODEL))
    f1 = np.eye(6) + H * a
    q1 = H * np.diag([0.0, 0.0, *config.accel_noise, *config.disturbance_noise])
    f, q = np.eye(6), np.zeros((6, 6))
    for _ in range(steps):  # x_{k+n} = F^n x_k + sum F^i w
        f, q = f1 @ f, f1 @ q @ f1.T + q1
    rows = [i for i in config.measured]
    h = np.eye(6)[rows]
    r = np.diag([config.signals[i].std ** 2 for i in rows])
    # the prior covariance just before a measurement: the DARE of the filter (x_{k+n} from the posterior at k)
    p = scipy_linalg.solve_discrete_are(f.T, h.T, q, r)
    return f, p, h, r


def _correct(config, x_prior, y, memory_next=None):
    memory = EstimatorMemory(tuple(x_prior), memory_next or (1,) * 4, (), H)
    return np.array(corrected(memory, tuple(y), 1.0, 0.0, config, steady_state_gains(config, MODEL, H))[0])


def test_the_linear_model_is_16_at_level_flight():
    a = linear_model(MODEL)
    # z' = -V theta + w, theta' = q; (w', q') = B_bar (w, q) + (d_w, d_q)
    assert a[0] == [0.0, -75.0, 1.0, 0.0, 0.0, 0.0] and a[1] == [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    assert a[2][2:] == [MODEL.B_bar[0][0], MODEL.B_bar[0][1], 1.0, 0.0]
    assert a[3][2:] == [MODEL.B_bar[1][0], MODEL.B_bar[1][1], 0.0, 1.0]


@pytest.mark.parametrize("steps", [1, 4])
def test_the_sequential_corrections_are_the_kalman_update_of_the_riccati_steady_state(steps):
    """Every signal at the same rate (each sample, or every 4th): z, theta and q corrected one after the other
    with the table's gains give the joint update x + K (y - H x), K = P H' (H P H' + R)^-1 with P of SciPy's DARE."""
    config = _config(period=(steps * H,) * 4)
    f, p, h, r = _riccati(config, steps)
    k_joint = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
    x_prior = np.array([0.1, 0.01, 2.0, -0.02, 0.3, -0.1])
    y = np.array([0.12, 0.008, 0.0, -0.025])   # w (index 2) is not measured: its value is never read
    expected = x_prior + k_joint @ (y[[0, 1, 3]] - h @ x_prior)
    np.testing.assert_allclose(_correct(config, x_prior, y), expected, rtol=1e-6, atol=1e-12)


def test_a_delayed_signal_is_corrected_through_f_to_the_delay():
    """Larsen et al. (1998): the gain of a signal delayed by m steps is F^m times the gain without the delay."""
    plain = steady_state_gains(_config(), MODEL, H)
    delayed = steady_state_gains(_config(delay=(0.005, 0.0, 0.0, 0.0)), MODEL, H)
    f = np.eye(6) + H * np.array(linear_model(MODEL))
    np.testing.assert_allclose(delayed.gains[0][0], np.linalg.matrix_power(f, 5) @ plain.gains[0][0], rtol=1e-9)


def test_signals_at_their_own_rates_have_a_gain_per_sample_of_the_cycle():
    # depth every 4 steps, pitch every 2, pitch rate every step: a cycle of 4; the pitch rate's gain differs by phase
    table = steady_state_gains(_config(period=(4 * H, 2 * H, 0.0, 0.0)), MODEL, H)
    assert table.periods == {0: 4, 1: 2, 3: 1}
    assert [len(table.gains[i]) for i in (0, 1, 3)] == [1, 2, 4]
    assert table.gains[3][0] != table.gains[3][1]


def test_the_prediction_is_an_euler_step_of_the_nominal_model():
    x = (0.1, 0.01, 2.0, -0.02, 0.3, -0.1)
    u = (0.05, -0.02)
    acc = MODEL.x2_dot(2.0, -0.02, 0.01, u)
    expected = (0.1 + H * (2.0 - 75.0 * 0.01), 0.01 + H * -0.02, 2.0 + H * (acc[0] + 0.3),
                -0.02 + H * (acc[1] - 0.1), 0.3, -0.1)
    assert predicted(x, u, MODEL, H) == expected


def test_the_first_sample_takes_the_measurements_and_the_initial_guess_of_what_is_not_measured():
    config = dataclasses.replace(_config(), signals=tuple(dataclasses.replace(b, initial=3.0) if i == 2 else b
                                                          for i, b in enumerate(_config().signals)))
    x, nxt = corrected(EstimatorMemory(), (0.5, 0.01, 99.0, 0.02), 0.0, 0.0, config, None)
    assert x == (0.5, 0.01, 3.0, 0.02, 0.0, 0.0) and nxt == (1, 1, 0, 1)


def _estimating_block() -> ControllerBlock:
    return ControllerBlock.from_values({"law": LAWS["ftc_constrained"], "estimator.enabled": True,
                                        "estimator.w.measured": False, "estimator.w.initial": 1.5,
                                        "estimator.z.period": 0.004, "estimator.z.delay": 0.002,
                                        "limits.fin.u_max": 0.4363, "limits.cavitator.u_max": 0.2618})


def test_the_estimators_memory_goes_through_state_and_restore():
    block = _estimating_block()
    t = 0.0
    inputs = (-0.2, 0.01, 0.0, 0.02) + (0.0,) * 10 + (0.01, 0.0)
    for _ in range(11):
        block.outputs(inputs, t)
        block.advance(inputs, t, H)
        t += H
    saved = block.state()
    assert len(saved["estimator"]["history"]) >= 2 and saved["estimator"]["h"] == H
    after = [block.outputs(inputs, t), block.advance(inputs, t, H), block.state()]
    again = _estimating_block()
    again.restore(saved)
    assert [again.outputs(inputs, t), again.advance(inputs, t, H), again.state()] == after
    bad = dict(saved, estimator=dict(saved["estimator"], x=[0.0] * 5))
    with pytest.raises(ValueError, match="wrong shape"):
        _estimating_block().restore(bad)


def test_the_law_flies_on_the_estimate_and_the_outputs_say_so():
    block = _estimating_block()
    names = [s.name for s in ControllerBlock.OUTPUTS]
    out = dict(zip(names, block.outputs((-0.2, 0.01, 7.0, 0.02) + (0.0,) * 12, 0.0)))
    # w is not measured: the measured 7.0 is ignored, the law flies on the initial guess 1.5
    assert (out["z_hat"], out["theta_hat"], out["w_hat"], out["q_hat"]) == (-0.2, 0.01, 1.5, 0.02)
    assert (out["d_w_hat"], out["d_q_hat"]) == (0.0, 0.0)
    plain = ControllerBlock.from_values({"law": LAWS["ftc_constrained"]})
    out = dict(zip(names, plain.outputs((-0.2, 0.01, 7.0, 0.02) + (0.0,) * 12, 0.0)))
    assert out["w_hat"] == 7.0 and plain.state()["estimator"] is None


# ---- the bounded adaptation ---------------------------------------------------------------------------------------
GAINS = ControlGains(lam=2.0, gamma=0.0, epsilon0=1.0)


def test_the_default_bounds_are_32_as_printed_to_the_bit():
    args = ((10.0, 2.0), (0.3, -0.05), 1.0, H, ControlGains())
    assert advance_adaptation(*args, 0.0, AdaptationBounds()) == advance_adaptation(*args)


def test_the_dead_zone_stops_the_adaptation_and_leaves_the_leakage():
    """|e2| within the dead zone: rho' = -(epsilon + sigma_0) rho, a = 1 + 0.5 = 1.5; one RK4 step of h = 0.1 of
    r' = -a r gives r (1 - ah + (ah)^2/2 - (ah)^3/6 + (ah)^4/24) = r 0.860710937..."""
    bounds = AdaptationBounds(leakage=0.5, dead_zone=(0.1, 0.1))
    rho = advance_adaptation((4.0, 2.0), (0.1, -0.05), 0.0, 0.1, GAINS, 0.0, bounds)
    ah = 0.15
    factor = 1 - ah + ah ** 2 / 2 - ah ** 3 / 6 + ah ** 4 / 24
    assert rho == pytest.approx((4.0 * factor, 2.0 * factor), rel=1e-14)


def test_the_projection_keeps_rho_hat_within_its_bounds():
    bounds = AdaptationBounds(rho_max=(5.0, 1.0))
    # lambda |e2| = 2 * 100: rho_hat_1 would pass 5 within the step; rho_hat_2 starts above its bound of 1
    assert advance_adaptation((4.99, 3.0), (100.0, 0.0), 0.0, 0.1, GAINS, 0.0, bounds) == (5.0, 1.0)


def test_a_leakage_that_does_not_decay_bounds_rho_hat_where_32_does_not():
    """|e2| = 0.5 held, epsilon(t) = 20 exp(-2 t) -> 0: (32) integrates lambda |e2| = 1 per second without end
    (rho_hat(100) ~ 100), with sigma_0 = 0.25 rho_hat settles at lambda |e2| / sigma_0 = 1 / 0.25 = 4."""
    gains = ControlGains(lam=2.0, gamma=2.0, epsilon0=20.0)
    paper, bounded = (0.0, 0.0), (0.0, 0.0)
    t, h = 0.0, 0.01
    for _ in range(10000):
        paper = advance_adaptation(paper, (0.5, 0.5), t, h, gains)
        bounded = advance_adaptation(bounded, (0.5, 0.5), t, h, gains, 0.0, AdaptationBounds(leakage=0.25))
        t += h
    assert paper[0] > 95.0
    assert bounded == pytest.approx((4.0, 4.0), rel=1e-9)
    assert math.isfinite(paper[1])


def test_the_servos_are_predicted_towards_the_command_within_the_believed_limits():
    from supercav_cosim.model.estimation import servo_positions
    from supercav_cosim.model.laws.law import ActuatorLimits
    limits = ActuatorLimits(u_max=(0.4, 0.25), rate=(3.0, math.inf))
    # fin: 0.1 -> 0.5 asked, 3 rad/s * 1 ms = 0.003 rad of it; cavitator: no rate limit, clipped to 0.25
    assert servo_positions((0.1, 0.0), (0.5, 0.3), limits, H) == (0.1 + 0.003, 0.25)


# ---- the scenario's estimator -------------------------------------------------------------------------------------
def test_the_estimator_believes_the_sensor_blocks_data_sheet_unless_told(tmp_path):
    from supercav_cosim.loop.scenario import load_scenario
    path = tmp_path / "s.toml"
    path.write_text('[simulation]\nstop = 1.0\nlaws = ["ftc_constrained"]\n[sensors.z]\nperiod = 0.02\ndelay = 0.01\n'
                    '[sensors.w]\nmeasured = false\n[controller.estimator]\nenabled = true\n'
                    '[controller.estimator.z]\ndelay = 0.03\n', encoding="utf-8")
    est = load_scenario(path).controller("ftc_constrained").estimator
    z, _, w, _ = est.signals
    assert (z.period, z.delay) == (0.02, 0.03) and w.measured is False and est.measured == (0, 1, 3)


def test_a_signal_not_measured_needs_the_estimator(tmp_path):
    from supercav_cosim.loop.scenario import ScenarioError, load_scenario
    path = tmp_path / "s.toml"
    path.write_text('[simulation]\nstop = 1.0\n[sensors.w]\nmeasured = false\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"s\.toml: sensors\.w\.measured = False: .*state estimator"):
        load_scenario(path)


def test_a_vehicle_beyond_the_depth_envelope_has_lost_its_depth():
    from supercav_cosim.model.plant import Envelope, check_envelope
    from supercav_cosim.model.specs import EnvelopeError
    from supercav_cosim.model.vehicle import VehicleParams
    p, envelope = VehicleParams(), Envelope(depth_max=50.0)
    check_envelope((-50.0, 0.0, 0.0, 0.0), 1.0, p, envelope)   # on the limit: still in
    with pytest.raises(EnvelopeError, match="lost its depth") as e:
        check_envelope((50.5, 0.0, 0.0, 0.0), 2.5, p, envelope)
    assert (e.value.time, e.value.value, e.value.limit) == (2.5, 50.5, 50.0)


# ---- the estimator in the FMU -------------------------------------------------------------------------------------
@pytest.mark.parametrize("law", ["ftc_constrained", "ftc_active"])
def test_the_fmus_estimator_is_the_libraries_to_the_bit(fmus, law):
    """realistic_sensors (sampled, delayed, quantized and noisy sensors, w not measured, the estimator and the bounded
    adaptation on) for 1 s co-simulated on the FMUs and in the in-process loop: the same numbers, the estimates too
    (an independent path: the FMU runs the estimator through its FMI variables and state)."""
    from pathlib import Path

    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import simulate
    s = load_scenario("realistic_sensors", ["simulation.stop=1.0", f'simulation.laws=["{law}"]'])
    mono = simulate(s, law, "monolithic")
    co = simulate(s, law, "cosim", fmu_dir=Path(fmus["SupercavitatingVehicle"]).parent)
    assert np.array_equal(mono.data, co.data)
    # the estimate is not the measurement: w is not measured, and the depth estimate is not the held sample
    assert np.all(mono["sensors.w_meas"] == 0.0) and np.ptp(mono["controller.w_hat"]) > 0.5
    assert not np.array_equal(mono["controller.z_hat"], mono["sensors.z_meas"])
