"""The constrained FTC (docs/MODEL.md, "Constrained FTC"): the command filter's defining properties, the
compensated error dynamics as derived, and the law on the scenario with actuator limits."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from supercav_cosim.analysis.gain_search import SEARCH_SPACE, case_error, draw, robustness
from supercav_cosim.analysis.metrics import tracking_errors
from supercav_cosim.loop.catalog import scenario_dir
from supercav_cosim.loop.scenario import ScenarioError, load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.model.blocks.controller_block import ControllerBlock
from supercav_cosim.model.laws.ftc import adaptive_ftc_control
from supercav_cosim.model.laws.ftc_constrained import (
    FilterMemory,
    advance_filter_memory,
    command_filter,
    compensator_rate,
    constrained_ftc_control,
)
from supercav_cosim.model.laws.law import ActuatorLimits, ControlGains
from supercav_cosim.model.nominal import NominalModel
from supercav_cosim.model.reference import ReferenceConfig, reference_sample
from supercav_cosim.model.vehicle import VehicleParams

MODEL = NominalModel(VehicleParams(), "paper")
GAINS = ControlGains(kappa1=(2.0, 3.0), kappa2=(4.0, 6.0), boundary_layer=0.02)
LIMITS = ActuatorLimits(u_max=(math.radians(25), math.radians(15)), rate=(math.radians(200), math.radians(200)))
LIMITS_SCENARIO = scenario_dir() / "limits_step_faults.toml"

angles = st.floats(-3.0, 3.0)
bounds = st.floats(1e-3, 2.0)


# ---- the command filter ------------------------------------------------------------------------
def test_command_filter_by_hand():
    # u_law = (1, -0.2), u_prev = 0, |u| <= (0.5, 0.25), |du| <= 2 rad/s * 0.01 s = 0.02:
    # magnitude: the common factor min(0.5/1, 1) = 0.5 gives the target (0.5, -0.1) (clipping each would give
    # (0.5, -0.2), another direction); rate: factor 0.02/0.5 = 0.04 gives the move (0.02, -0.004).
    lim = ActuatorLimits(u_max=(0.5, 0.25), rate=(2.0, 2.0))
    assert command_filter((1.0, -0.2), (0.0, 0.0), 0.01, lim, math.inf) == pytest.approx((0.02, -0.004), rel=1e-12)
    # no rate limit, omega_f = 10 rad/s, dt = 0.01 s: a = 1 - exp(-0.1) = 0.0951626, u_c = a * target
    lim = ActuatorLimits(u_max=(0.5, 0.25))
    a = 1.0 - math.exp(-0.1)
    assert command_filter((1.0, -0.2), (0.0, 0.0), 0.01, lim, 10.0) == pytest.approx((0.5 * a, -0.1 * a), rel=1e-12)
    # no limits, no bandwidth: the law's command itself, exactly
    assert command_filter((1.3, -0.7), (0.2, 0.1), 0.01, ActuatorLimits(), math.inf) == (1.3, -0.7)


@given(u=st.tuples(angles, angles), prev_frac=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
       u_max=st.tuples(bounds, bounds), rate=st.tuples(st.floats(1e-2, 50.0), st.floats(1e-2, 50.0)),
       dt=st.floats(1e-5, 0.1), bandwidth=st.one_of(st.just(math.inf), st.floats(0.1, 1e4)))
def test_filtered_command_is_within_magnitude_and_rate_and_keeps_direction(u, prev_frac, u_max, rate, dt, bandwidth):
    lim = ActuatorLimits(u_max=u_max, rate=rate)
    prev = (prev_frac[0] * u_max[0], prev_frac[1] * u_max[1])
    uc = command_filter(u, prev, dt, lim, bandwidth)
    for i in range(2):
        assert abs(uc[i]) <= u_max[i]
        assert abs(uc[i] - prev[i]) <= rate[i] * dt * (1 + 1e-12) + 1e-15
    # the move points at the direction-kept target D_M(u) = s u, s = min(1, u_max_i / |u_i|)
    s = min([1.0] + [m / abs(x) for x, m in zip(u, u_max) if abs(x) > m])
    target = np.array(u) * s
    move, want = np.array(uc) - prev, target - prev
    assert move[0] * want[1] - move[1] * want[0] == pytest.approx(0.0, abs=1e-12 * (1 + np.abs(want).max() ** 2))
    assert move @ want >= -1e-15


# ---- the compensated error dynamics ------------------------------------------------------------
@pytest.mark.parametrize("ref", [ReferenceConfig(kind="setpoint", z=-1.0),
                                 ReferenceConfig(kind="sine", z=-1.0, amplitude=1.0, omega=1.0)],
                         ids=["setpoint", "sine"])
def test_compensated_errors_follow_the_derived_dynamics(ref):
    """Along the nominal model (16) driven by the *filtered* command u_c, with chi' of compensator_rate:
    v1' = -kappa1 v1 + v2 and v2' = -v1 - kappa2 v2 - Xi(v2) rho_hat, v = e - chi, whatever u_c - u_law is
    (docs/MODEL.md).  e is a function of (x, t), so e' is a directional derivative (central differences)."""
    rng = np.random.default_rng(7)
    rho_hat = (0.7, 0.2)
    k1, k2 = np.array(GAINS.kappa1), np.array(GAINS.kappa2)
    for _ in range(20):
        x = np.array([rng.uniform(-2, 0), rng.uniform(-0.015, 0.015), rng.uniform(-1, 1), rng.uniform(-0.1, 0.1)])
        t = rng.uniform(0, 10)
        chi1, chi2 = tuple(rng.normal(0, 0.05, 2)), tuple(rng.normal(0, 0.5, 2))
        memory = FilterMemory(tuple(rng.uniform(-0.2, 0.2, 2)), t - 1e-3, chi1, chi2)

        def sample(xx, tt, memory=memory, t=t):
            return constrained_ftc_control(tuple(xx), reference_sample(ref, tt, 75.0), MODEL, GAINS, rho_hat,
                                           memory, LIMITS, t)

        s = sample(x, t)
        assert s.u != s.u_law  # the filter removed something: the compensation is exercised
        f = np.array(MODEL.derivatives(tuple(x), s.u))
        d = 1e-6
        sp, sm = sample(x + d * f, t + d), sample(x - d * f, t - d)
        e1_dot = (np.array(sp.e1) - np.array(sm.e1)) / (2 * d)
        e2_dot = (np.array(sp.e2) - np.array(sm.e2)) / (2 * d)
        chi1_dot, chi2_dot = map(np.array, compensator_rate(chi1, chi2, np.subtract(s.u, s.u_law), MODEL, GAINS))
        v1, v2 = np.array(s.e1) - chi1, np.array(s.e2) - chi2
        assert e1_dot - chi1_dot == pytest.approx(-k1 * v1 + v2, rel=1e-6, abs=1e-6)
        xi_rho = np.clip(v2 / GAINS.boundary_layer, -1, 1) * rho_hat
        assert e2_dot - chi2_dot == pytest.approx(-v1 - k2 * v2 - xi_rho, rel=1e-6, abs=1e-5)


def test_compensator_is_zero_while_the_filter_removes_nothing_and_integrates_exactly():
    # du = 0 and chi = 0: chi stays 0
    s = constrained_ftc_control((0.0, 0.0, 0.1, 0.0), reference_sample(ReferenceConfig(), 0.0, 75.0), MODEL,
                                GAINS, (0.0, 0.0), FilterMemory(), ActuatorLimits(), 0.0)
    assert s.u == s.u_law
    m = advance_filter_memory(s, 0.0, 1e-3, MODEL, GAINS)
    assert m.chi1 == (0.0, 0.0) and m.chi2 == (0.0, 0.0) and m.command == s.u and m.t_prev == 0.0
    # chi2 alone, du = 0, kappa1 = kappa2 = k: chi2 = c exp(-k t), chi1 = c t exp(-k t) (a double eigenvalue)
    g = ControlGains(kappa1=(3.0, 3.0), kappa2=(3.0, 3.0))
    s = s._replace(u=(0.0, 0.0), u_law=(0.0, 0.0), chi1=(0.0, 0.0), chi2=(1.0, -2.0))
    h = 0.01
    for k in range(100):
        m = advance_filter_memory(s, k * h, h, MODEL, g)
        s = s._replace(chi1=m.chi1, chi2=m.chi2)
    e = math.exp(-3.0)
    assert s.chi2 == pytest.approx((e, -2 * e), rel=1e-7) and s.chi1 == pytest.approx((e, -2 * e), rel=1e-6)


def test_without_limits_the_constrained_law_is_the_ftc():
    """No limits, omega_f = inf: the filter passes the law's command and chi stays 0, so ftc_constrained is
    (31)-(32) exactly: the same numbers as the ftc run, column by column."""
    s = load_scenario(scenario_dir() / "paper_step_faults.toml",
                      ['simulation.laws=["ftc", "ftc_constrained"]', "simulation.stop=6.0"])
    a, b = simulate(s, "ftc", "monolithic"), simulate(s, "ftc_constrained", "monolithic")
    assert np.array_equal(a.data, b.data)


def test_first_sample_takes_the_direction_kept_command_then_the_rate_limit_holds():
    x = (0.0, -math.radians(1), 3.0, math.radians(1))
    r = reference_sample(ReferenceConfig(kind="setpoint", z=-1.0), 0.0, 75.0)
    s0 = constrained_ftc_control(x, r, MODEL, ControlGains(), (10.0, 2.0), FilterMemory(), LIMITS, 0.0)
    u_law = adaptive_ftc_control(x, r, MODEL, ControlGains(), (10.0, 2.0)).u  # ~114 deg of fin (MODEL-NOTES)
    factor = min(LIMITS.u_max[i] / abs(u_law[i]) for i in range(2))
    assert s0.u_law == u_law and s0.u == pytest.approx((u_law[0] * factor, u_law[1] * factor), rel=1e-15)
    m = advance_filter_memory(s0, 0.0, 1e-3, MODEL, ControlGains())
    s1 = constrained_ftc_control(x, r, MODEL, ControlGains(), (10.0, 2.0), m, LIMITS, 1e-3)
    assert max(abs(s1.u[i] - s0.u[i]) for i in range(2)) <= math.radians(200) * 1e-3 * (1 + 1e-12)


# ---- scenarios: the limits the controller believes in ------------------------------------------
def test_controller_limits_default_to_the_actuator_block_and_a_limits_table_overrides(tmp_path):
    s = load_scenario(LIMITS_SCENARIO)
    cfg = s.controller("ftc_constrained")
    faults = s.config("faults")
    assert cfg.limits.u_max == (faults.fin.u_max, faults.cavitator.u_max) == (math.radians(25), math.radians(15))
    assert cfg.limits.rate == (s.config("faults").fin.rate, s.config("faults").cavitator.rate)
    s = load_scenario(LIMITS_SCENARIO, ["controller.limits.fin.u_max=0.3", "controller.limits.cavitator.rate=1.0"])
    cfg = s.controller("ftc_constrained")
    assert cfg.limits.u_max == (0.3, math.radians(15)) and cfg.limits.rate == (math.radians(200), 1.0)
    assert s.config("faults").fin.u_max == math.radians(25)  # the actuator is what it is


def test_a_law_table_sets_that_law_only():
    s = load_scenario(LIMITS_SCENARIO, ["controller.ftc_constrained.kappa2_1=7.5"])
    assert s.controller("ftc_constrained").gains.kappa2[0] == 7.5
    assert s.controller("ftc").gains.kappa2[0] == s.controller("backstepping").gains.kappa2[0] == 4.0
    assert s.component_parameters("ftc_constrained")["controller"]["kappa2_1"] == 7.5


@pytest.mark.parametrize("override,key", [
    ("controller.ftc_constrained.kappa2_1=-1", "controller.ftc_constrained.kappa2_1"),
    ("controller.ftc_constrained.limits.fin.u_max=0.2", "controller.ftc_constrained.limits.fin.u_max"),
    ("controller.ftc.bogus=1", "controller.ftc.bogus"),
    ("controller.limits.fin.u_max=0", "controller.limits.fin.u_max"),
])
def test_bad_law_and_limit_keys_are_one_line_errors(override, key):
    with pytest.raises(ScenarioError) as e:
        load_scenario(LIMITS_SCENARIO, [override])
    assert e.value.key == key and "\n" not in str(e.value)


# ---- the law on the scenario with limits (the floor) ------------------------------------
@pytest.fixture(scope="module")
def limits_run():
    s = load_scenario(LIMITS_SCENARIO)
    return s, simulate(s, "ftc_constrained", "monolithic")


def test_constrained_ftc_tracks_within_5_mm_under_the_limits(limits_run):
    s, tr = limits_run
    e = tracking_errors(tr, s, "ftc_constrained")["z"]
    assert np.max(np.abs(e[tr.time >= 8.0])) <= 0.005


def test_commands_respect_the_limits_by_construction(limits_run):
    """The controller's commands are within the magnitude and the rate limits, so the actuator block's saturation
    and rate limit never act: what reaches the vehicle is g * command + d (Eq 18) at every sample."""
    s, tr = limits_run
    h = np.diff(tr.time)
    for cmd, act, g, d, lim in (("delta_f_cmd", "delta_f", "g_f", "d_f", s.config("faults").fin),
                                ("delta_c_cmd", "delta_c", "g_c", "d_c", s.config("faults").cavitator)):
        u = tr[f"controller.{cmd}"]
        assert np.max(np.abs(u)) <= lim.u_max
        assert np.all(np.abs(np.diff(u)[:-1]) <= lim.rate * h[:-1] * (1 + 1e-9))
        assert np.allclose(tr[f"faults.{act}"], tr[f"faults.{g}"] * u + tr[f"faults.{d}"], rtol=0, atol=1e-15)


def test_controller_block_state_round_trip_includes_the_filter():
    cfg = load_scenario(LIMITS_SCENARIO).controller("ftc_constrained")
    block = ControllerBlock(cfg)
    inputs = (0.0, -0.0174, 3.0, 0.0174) + (0.0,) * 12   # the state, the external reference, the positions
    for k in range(5):
        block.advance(inputs, k * 1e-3, 1e-3)
    saved = block.state()
    after = [block.outputs(inputs, 5e-3)] + [block.advance(inputs, 5e-3, 1e-3)]
    block.restore(saved)
    assert [block.outputs(inputs, 5e-3)] + [block.advance(inputs, 5e-3, 1e-3)] == after
    assert saved["filter"]["t_prev"] == 4e-3


def test_every_gain_halved_or_raised_by_half_keeps_the_vehicle_in_the_envelope():
    """The issue's robustness floor, on limits_step_faults: each gain and initial value of ftc_constrained as the
    scenario records it, -50 % and +50 %, one at a time (docs/BEYOND.md)."""
    checks = robustness(LIMITS_SCENARIO, "ftc_constrained", workers=2)
    assert len(checks) == 2 * 10  # ten finite gains (filter_bandwidth = inf has no -50 %)
    lost = [(name, f) for name, f, err in checks if err == math.inf]
    assert lost == []


@pytest.mark.parametrize("name", ["paper_step_faults", "paper_tracking_faults"])
def test_without_actuator_limits_no_worse_than_twice_the_paper_ftc_after_the_fault(name):
    """The paper's scenarios (unlimited actuators): ftc_constrained with its tuned gains and its design limits
    (those of limits_step_faults, as its own parameters) against the paper's FTC with the Section 4 gains:
    max |z - z_d| after the fault onset at most 2 x the FTC's."""
    tuned = load_scenario(LIMITS_SCENARIO)
    sets = [f"controller.ftc_constrained.{k}={v!r}" for k, v in tuned.law_values["ftc_constrained"].items()]
    sets += [f"controller.{k}={v!r}" for k, v in tuned.controller_values.items() if k.startswith("limits.")]
    path = scenario_dir() / f"{name}.toml"
    onset = load_scenario(path).fault_onset
    s = load_scenario(path, sets)
    assert s.config("faults").fin.u_max == math.inf
    assert s.controller("ftc_constrained").limits.u_max[0] == math.radians(25)
    ftc = case_error(path, "ftc", [], onset)
    mine = case_error(path, "ftc_constrained", sets, onset)
    assert mine <= 2.0 * ftc


def test_tuning_draws_are_reproducible_and_inside_the_search_space():
    a = [draw(np.random.default_rng(5)) for _ in range(3)]
    assert a == [draw(np.random.default_rng(5)) for _ in range(3)]
    rng = np.random.default_rng(6)
    for g in [draw(rng) for _ in range(50)] + [draw(rng, a[0]) for _ in range(50)]:
        assert all(SEARCH_SPACE[k][0] * 0.999 <= v <= SEARCH_SPACE[k][1] * 1.001 for k, v in g.items())
