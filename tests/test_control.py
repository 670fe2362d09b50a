"""The nominal model (16)-(17) and the defining properties of the control laws (23), (25), (31), (32)."""
import math

import numpy as np
import pytest

from supercav_cosim.model.blocks.controller_block import ControllerBlock
from supercav_cosim.model.laws import law_class
from supercav_cosim.model.laws.adaptation import adaptive_gain, adaptive_update_rate, advance_adaptation
from supercav_cosim.model.laws.backstepping import backstepping_control, lyapunov_v1, switching_term, virtual_control
from supercav_cosim.model.laws.ftc import adaptive_ftc_control
from supercav_cosim.model.laws.law import ControlGains
from supercav_cosim.model.nominal import NominalModel
from supercav_cosim.model.reference import ReferenceConfig, reference_sample
from supercav_cosim.model.vehicle import VehicleParams, matvec2

MODEL = NominalModel(VehicleParams(), "paper")
GAINS = ControlGains()
STEP_REF = ReferenceConfig(kind="setpoint", z=-1.0)
SINE_REF = ReferenceConfig(kind="sine", z=-1.0, amplitude=1.0, omega=1.0)


def test_nominal_matrices_of_eq_16_by_hand():
    # K/V = 2722.45/75 = 36.2994 (= 1/2 rho V pi R_n^2 C_x0 (1+sigma));  V M = 1702.54;  -V M x_cg = 1860.63
    # B = [[-36.2994*0.5, -36.2994*0.9 + 1702.54], [-36.2994*0.9, -36.2994*0.5*3.24 + 1860.63]]
    #   = [[-18.1497, 1669.87], [-32.6694, 1801.82]]
    # C = K [[-n, 1], [-n L, 0]] = [[-1361.23, 2722.45], [-2450.21, 0]]
    # F_g = [M g, -x_cg M g] = [22.7005*9.81, 1.09286*222.692] = [222.692, 243.370]
    assert np.ravel(MODEL.B) == pytest.approx([-18.1497, 1669.87, -32.6694, 1801.82], rel=1e-5)
    assert np.ravel(MODEL.C) == pytest.approx([-1361.23, 2722.45, -2450.21, 0.0], rel=1e-5)
    assert MODEL.F_g == pytest.approx((222.692, 243.370), rel=1e-5)
    assert MODEL.A == ((0.0, -75.0), (0.0, 0.0))


def test_barred_matrices_are_J_inverse_times_eq_17():
    J = np.array(MODEL.J)
    assert J @ np.array(MODEL.B_bar) == pytest.approx(np.array(MODEL.B))
    assert J @ np.array(MODEL.C_bar) == pytest.approx(np.array(MODEL.C), abs=1e-9)
    assert np.array(MODEL.C_bar) @ np.array(MODEL.C_bar_inv) == pytest.approx(np.eye(2), abs=1e-12)
    assert J @ np.array(MODEL.F_g_bar) == pytest.approx(np.array(MODEL.F_g))


def test_virtual_control_at_the_paper_initial_state():
    # x = (0, -1 deg, 3, 1 deg/s), z_d = -1: e1 = (1, -0.0174533);
    # xi = -20 e1 + 0 - A x1 - 0 = (-20 - 75*0.0174533, 0.349066) = (-21.3090, 0.349066)  (MODEL-NOTES: w ~ -20 m/s)
    x = (0.0, -math.radians(1), 3.0, math.radians(1))
    xi = virtual_control(x, reference_sample(STEP_REF, 0.0, 75.0), GAINS.kappa1, 75.0)
    assert xi == pytest.approx((-21.3090, 0.349066), rel=1e-5)


def _e_vectors(sample):
    return np.array(sample.e1), np.array(sample.e2)


@pytest.mark.parametrize("ref", [STEP_REF, SINE_REF], ids=["setpoint", "sine"])
@pytest.mark.parametrize("law", ["backstepping", "ftc"])
def test_error_dynamics_are_those_of_the_proofs(law, ref):
    """Along the nominal model (16), e1' = -kappa1 e1 + e2 and e2' = -e1 - kappa2 e2 (- Xi rho_hat for the FTC),
    the identities behind (29) and (36).  e1, e2 are functions of (x, t), so their derivative along the flow is a
    directional derivative, taken here by central differences (error ~1e-9)."""
    rng = np.random.default_rng(1)
    rho_hat = (0.7, 0.2)
    for _ in range(20):
        x = np.array([rng.uniform(-2, 0), rng.uniform(-0.015, 0.015), rng.uniform(-1, 1), rng.uniform(-0.1, 0.1)])
        t = rng.uniform(0, 10)

        def sample(xx, tt):
            r = reference_sample(ref, tt, 75.0)
            if law == "ftc":
                return adaptive_ftc_control(tuple(xx), r, MODEL, GAINS, rho_hat)
            return backstepping_control(tuple(xx), r, MODEL, GAINS)

        s = sample(x, t)
        f = np.array(MODEL.derivatives(tuple(x), s.u))
        d = 1e-6
        e1p, e2p = _e_vectors(sample(x + d * f, t + d))
        e1m, e2m = _e_vectors(sample(x - d * f, t - d))
        e1, e2 = _e_vectors(s)
        k1, k2 = np.array(GAINS.kappa1), np.array(GAINS.kappa2)
        expected_e2_dot = -e1 - k2 * e2
        if law == "ftc":
            expected_e2_dot -= np.sign(e2) * np.array(rho_hat)
        assert (e1p - e1m) / (2 * d) == pytest.approx(-k1 * e1 + e2, rel=1e-6, abs=1e-6)
        assert (e2p - e2m) / (2 * d) == pytest.approx(expected_e2_dot, rel=1e-6, abs=1e-5)


def _closed_loop_nominal(ref, t_end=3.0, dt=1e-4):
    """Continuous-time conventional law on the nominal model (u re-evaluated in every RK4 stage)."""
    x = np.array([0.0, -math.radians(1), 3.0, math.radians(1)])
    t = 0.0
    v1 = []

    def f(xx, tt):
        s = backstepping_control(tuple(xx), reference_sample(ref, tt, 75.0), MODEL, GAINS)
        return np.array(MODEL.derivatives(tuple(xx), s.u)), s

    while t < t_end - 1e-12:
        k1, s = f(x, t)
        v1.append(lyapunov_v1(s))
        k2, _ = f(x + 0.5 * dt * k1, t + 0.5 * dt)
        k3, _ = f(x + 0.5 * dt * k2, t + 0.5 * dt)
        k4, _ = f(x + dt * k3, t + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    _, s = f(x, t)
    v1.append(lyapunov_v1(s))
    return np.array(v1), s


@pytest.mark.parametrize("ref", [STEP_REF, SINE_REF], ids=["setpoint", "sine"])
def test_lyapunov_v1_is_non_increasing_and_errors_vanish(ref):
    """Theorem 1: with the plant replaced by the nominal model (16) and no faults, V1 of (26) is
    non-increasing and e1, e2 -> 0.  The e-dynamics have eigenvalues -12 +- sqrt(63) = -4.06, -19.9, so after
    3 s V1 has fallen by more than exp(-2 * 4.06 * 3) ~ 3e-11."""
    v1, last = _closed_loop_nominal(ref)
    assert np.all(np.diff(v1) <= 1e-12 * v1[0])
    assert v1[-1] < 1e-9 * v1[0]
    # ||e(3)|| <= ||e(0)|| exp(-4.0 * 3), e(0) = sqrt(2 V1(0))
    assert max(map(abs, last.e1 + last.e2)) < math.sqrt(2 * v1[0]) * math.exp(-4.0 * 3.0)


def test_adaptive_update_follows_eq_32_with_constant_epsilon():
    # gamma = 0 keeps epsilon = epsilon0; with |e2| = a held, (32) is linear with the solution
    # rho(t) = lambda a/eps + (rho0 - lambda a/eps) exp(-eps t)
    gains = ControlGains(gamma=0.0, epsilon0=3.0, lam=2.0, rho_hat0=(10.0, 2.0))
    e2 = (0.4, -0.05)
    rho = gains.rho_hat0
    h = 0.01
    for k in range(100):
        rho = advance_adaptation(rho, e2, k * h, h, gains)
    for i in range(2):
        steady = 2.0 * abs(e2[i]) / 3.0
        exact = steady + (gains.rho_hat0[i] - steady) * math.exp(-3.0)
        # RK4 global error ~ (eps h)^4/120 * eps t = 0.03^4/120 * 3 ~ 2e-8
        assert rho[i] == pytest.approx(exact, rel=1e-7)


def test_adaptive_update_follows_eq_32_with_decaying_epsilon():
    # epsilon(t) = 20 exp(-2t); compare with a fine explicit Euler integration of (32) itself
    gains = ControlGains()
    e2 = (0.3, 0.02)
    rho = gains.rho_hat0
    h = 1e-3
    for k in range(2000):
        rho = advance_adaptation(rho, e2, k * h, h, gains)
    r = np.array(gains.rho_hat0)
    n = 200000
    dt = 2.0 / n
    for k in range(n):
        eps = 20.0 * math.exp(-2.0 * k * dt)
        r = r + dt * np.array(adaptive_update_rate(tuple(r), e2, eps, 2.0))
    assert rho == pytest.approx(tuple(r), rel=1e-4)
    assert adaptive_gain(1.0, gains) == pytest.approx(20.0 * math.exp(-2.0))


def test_ftc_adds_minus_C_bar_inverse_Xi_rho_hat_to_the_conventional_law():
    x = (-0.5, 0.003, 0.2, -0.01)
    r = reference_sample(STEP_REF, 1.0, 75.0)
    rho = (0.8, 0.1)
    u_bs = backstepping_control(x, r, MODEL, GAINS).u
    s = adaptive_ftc_control(x, r, MODEL, GAINS, rho)
    xi_rho = (math.copysign(1, s.e2[0]) * rho[0], math.copysign(1, s.e2[1]) * rho[1])
    expected = np.array(u_bs) - np.array(matvec2(MODEL.C_bar_inv, *xi_rho))
    assert s.u == pytest.approx(tuple(expected), rel=1e-12)
    assert adaptive_ftc_control(x, r, MODEL, GAINS, (0.0, 0.0)).u == pytest.approx(u_bs, rel=1e-15)


def test_switching_term_sign_and_boundary_layer():
    assert [switching_term(e, 0.0) for e in (-2.0, 0.0, 3.0)] == [-1, 0, 1]
    assert [switching_term(e, 0.5) for e in (-2.0, -0.25, 0.0, 0.1, 3.0)] == [-1.0, -0.5, 0.0, 0.2, 1.0]


def test_controller_config_from_flat_values():
    cfg = ControllerBlock.configure({"law": 1, "kappa1_2": 5.0, "nominal.V": 80.0, "reference.kind": 4})
    assert cfg.law == "backstepping" and cfg.gains.kappa1 == (20.0, 5.0)
    assert cfg.model.vehicle.V == 80.0 and cfg.reference.kind == "sine"
    # the conventional law carries no adaptation: rho_hat stays at rho_hat(0) over a step, and it has no memory
    law = law_class(cfg.law)(cfg)
    measured = ControllerBlock.Inputs._make((0.0,) * len(ControllerBlock.INPUTS))
    s = law.sample(measured, cfg.reference_at(0.0), 0.0)
    law.advance(s, measured, cfg.reference_at(0.0), 0.0, 0.01)
    assert law.rho_hat == cfg.gains.rho_hat0 == (10.0, 2.0) and law.state() == {}
