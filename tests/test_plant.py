"""The plant's forces (5)-(15) and dynamics (1)-(4) against hand calculation, planing off and on."""
import math

import pytest

from supercav_cosim.model.blocks.plant_block import PlantBlock
from supercav_cosim.model.plant import (
    cavitator_angle_of_attack,
    cavitator_force,
    dive_plane_derivatives,
    fin_force,
    gravity_force,
    planing_angle,
    planing_force,
    planing_immersion,
    plant_outputs,
    rk4_step,
)
from supercav_cosim.model.vehicle import VehicleParams

P = VehicleParams()
# Common factors (Table 1, rho = 1000):
#   K = 1/2 rho V^2 pi R_n^2 C_x0 (1+sigma) = 0.5*1000*5625*pi*3.6481e-4*0.82*1.03 = 2722.45 N
#   k = 1/2 pi rho R^2 V^2 = 0.5*pi*1000*0.00258064*5625                         = 22801.8 N
#   R_c - R = 0.0901755 - 0.0508 = 0.0393755 m;  threshold (R_c - R)/L = 0.0218753 rad
K, k = 2722.45, 22801.8


def test_gravity_eq_5():
    # F = M g cos(0.05) = 22.7005 * 9.81 * 0.998750 = 222.414 N;  M = -x_cg F = 1.09286 * 222.414 = 243.066 N m
    f, m = gravity_force(0.05, P)
    assert (f, m) == pytest.approx((222.414, 243.066), rel=1e-5)


def test_cavitator_eqs_7_8():
    # w = 1, delta_c = -0.01:  alpha_c = atan(1/75) - 0.01 = 0.0133325 - 0.01 = 0.00333254
    # F = K cos(alpha_c) sin(delta_c) = 2722.45 * 0.999994 * (-0.00999983) = -27.2239 N
    assert cavitator_angle_of_attack(1.0, -0.01, P) == pytest.approx(0.00333254, rel=1e-5)
    assert cavitator_force(1.0, -0.01, P) == pytest.approx(-27.2239, rel=1e-5)


def test_fin_eqs_14_15():
    # w = 1, q = 0.1, delta_f = 0.02: alpha_f = atan((1 + 0.18)/75) + 0.02 = 0.0157320 + 0.02 = 0.0357320
    # F = -K n alpha_f = -2722.45 * 0.5 * 0.0357320 = -48.6394 N;  M = F L = -87.5509 N m
    f, m = fin_force(1.0, 0.1, 0.02, P)
    assert (f, m) == pytest.approx((-48.6394, -87.5509), rel=1e-5)


def test_planing_is_off_inside_the_band():
    # |theta| <= 0.0218753: the tail is inside the cavity, h = 0, no force under any reading
    for theta in (0.0, 0.02, -0.02):
        assert planing_immersion(theta, P) == 0.0
        assert planing_angle(theta, 1.0, P) == 0.0
        for model in ("paper", "restoring", "off"):
            assert planing_force(theta, 1.0, P, model) == (0.0, 0.0)


# theta = +0.05 (w = 1):  h = R - R_c + L theta = 0.0508 - 0.0901755 + 0.09 = 0.0506245 m
#   alpha = theta - (w + R_c_dot)/V = 0.05 - (1 - 3.29655)/75 = 0.0806206
#   sin a cos a = 0.0802718; (R+h)/(R+2h) = 0.101425/0.152049 = 0.667051
#   1 - ((R_c-R)/(h+R_c-R))^2 = 1 - (0.0393755/0.09)^2 = 0.808589
#   F_paper = k * 0.0802718 * 0.667051 * 0.808589 = 987.233 N
#   M_paper = k cos^2(a) h^2/(h+R_c-R) (R+h)/(R+2h) = k * 0.993514 * 0.0284760 * 0.667051 = 430.311 N m
# theta = -0.05: same h; alpha = theta - (w - R_c_dot)/V = -0.05 - 4.29655/75 = -0.107287
#   sin a cos a = -0.106466;  F_paper = k * -0.106466 * 0.667051 * 0.808589 = -1309.39 N
#   M_paper = k * cos^2(a) 0.988534 * 0.0284760 * 0.667051 = 428.154 N m
@pytest.mark.parametrize("theta,h,alpha,f_paper,m_paper", [
    (0.05, 0.0506245, 0.0806206, 987.233, 430.311),
    (-0.05, 0.0506245, -0.107287, -1309.39, 428.154),
])
def test_planing_eqs_9_10_13_both_readings(theta, h, alpha, f_paper, m_paper):
    assert planing_immersion(theta, P) == pytest.approx(h, rel=1e-5)
    assert planing_angle(theta, 1.0, P) == pytest.approx(alpha, rel=1e-5)
    assert planing_force(theta, 1.0, P, "paper") == pytest.approx((f_paper, m_paper), rel=1e-5)
    # restoring (Dzielski-Kurdila): the force reversed, acting at the tail: M = L F
    assert planing_force(theta, 1.0, P, "restoring") == pytest.approx((-f_paper, -1.8 * f_paper), rel=1e-5)
    assert planing_force(theta, 1.0, P, "off") == (0.0, 0.0)


def test_restoring_planing_pushes_the_tail_back():
    # nose up beyond the band: the tail leaves the cavity at the bottom; the restoring force is up (-z)
    # and its moment pitches the nose down
    f, m = planing_force(0.05, 0.0, P, "restoring")
    assert f < 0 and m < 0
    f, m = planing_force(-0.05, 0.0, P, "restoring")
    assert f > 0 and m > 0


def _rhs_by_hand(theta, fz, mz, q=0.1):
    # right-hand side of Eq (2): q V [M, -M x_cg] + [F_z, M_z]; q V M = 0.1 * 75 * 22.7005 = 170.254
    return (q * 75 * 22.7005 + fz, q * 75 * 22.7005 * 1.09286 + mz)


@pytest.mark.parametrize("theta,model,f_plane,m_plane", [
    (0.0, "paper", 0.0, 0.0),
    (0.05, "paper", 987.233, 430.311),
    (0.05, "restoring", -987.233, -1777.02),
    (0.05, "off", 0.0, 0.0),
])
def test_dynamics_eqs_1_to_4(theta, model, f_plane, m_plane):
    # x = (z, theta, w, q) = (0, theta, 1, 0.1), delta_f = 0.02, delta_c = -0.01
    x = (0.0, theta, 1.0, 0.1)
    dz, dth, dw, dq = dive_plane_derivatives(x, 0.02, -0.01, P, model)
    # (1): z' = w cos(theta) - V sin(theta), theta' = q
    assert dz == pytest.approx(1.0 * math.cos(theta) - 75 * math.sin(theta), rel=1e-12)
    assert dth == 0.1
    # (3)-(4): F_z = M g cos(theta) + F_fin + F_cav + F_plane, M_z = -x_cg M g cos(theta) + L F_fin + M_plane
    fg = 22.7005 * 9.81 * math.cos(theta)
    fz = fg - 48.6394 - 27.2239 + f_plane
    mz = 1.09286 * fg - 87.5509 + m_plane
    rf, rm = _rhs_by_hand(theta, fz, mz)
    # (2): J [w', q'] = rhs, J = [[22.7005, 24.8084], [24.8084, 31.0681]]
    assert 22.7005 * dw + 24.8084 * dq == pytest.approx(rf, rel=1e-5)
    assert 24.8084 * dw + 31.0681 * dq == pytest.approx(rm, rel=1e-5)


def test_dynamics_at_theta_zero_solved_by_hand():
    # theta = 0: F_z = 222.692 - 48.6394 - 27.2239 = 146.829; rhs_f = 170.254 + 146.829 = 317.083
    # M_z = 243.370 - 87.5509 = 155.819; rhs_m = 186.063 + 155.819 = 341.882
    # det J = 22.7005*31.0681 - 24.8084^2 = 705.261 - 615.457 = 89.8047
    # w' = (31.0681*317.083 - 24.8084*341.882)/89.8047 = (9851.17 - 8481.55)/89.8047 = 15.2511
    # q' = (22.7005*341.882 - 24.8084*317.083)/89.8047 = (7760.89 - 7866.32)/89.8047 = -1.17399
    # (q' is a difference of two close numbers: 6-digit inputs give it to about 1e-3 relative)
    _, _, dw, dq = dive_plane_derivatives((0.0, 0.0, 1.0, 0.1), 0.02, -0.01, P, "paper")
    assert dw == pytest.approx(15.2511, rel=1e-4)
    assert dq == pytest.approx(-1.17399, rel=1e-3)


def test_rk4_matches_a_fine_euler_integration():
    # an independent path: explicit Euler with 200000 steps over 0.02 s (error ~1e-7)
    x0 = (0.0, -0.0174533, 3.0, 0.0174533)
    x = list(x0)
    n = 200000
    dt = 0.02 / n
    for _ in range(n):
        d = dive_plane_derivatives(x, 0.1, -0.03, P, "paper")
        x = [xi + dt * di for xi, di in zip(x, d)]
    y = rk4_step(x0, 0.1, -0.03, 0.02, 4, P, "paper")
    assert y == pytest.approx(x, abs=2e-6)


def test_rk4_is_fourth_order():
    x0 = (0.0, 0.0, 1.0, 0.1)
    ref = rk4_step(x0, 0.05, -0.02, 0.01, 64, P, "off")
    err1 = max(abs(a - b) for a, b in zip(rk4_step(x0, 0.05, -0.02, 0.01, 1, P, "off"), ref))
    err2 = max(abs(a - b) for a, b in zip(rk4_step(x0, 0.05, -0.02, 0.01, 2, P, "off"), ref))
    assert 10 < err1 / err2 < 40  # 2^4 = 16 for a fourth-order method


def test_plant_outputs_report_contact_and_angles():
    out = plant_outputs((0.0, 0.05, 1.0, 0.1), 0.02, -0.01, P, "paper")
    assert out.planing_contact is True
    assert out.alpha_c == pytest.approx(0.00333254, rel=1e-5)
    assert out.alpha_f == pytest.approx(0.0357320, rel=1e-5)
    assert (out.F_plane, out.M_plane) == pytest.approx((987.233, 430.311), rel=1e-5)
    assert plant_outputs((0.0, 0.05, 1.0, 0.1), 0, 0, P, "off").planing_contact is False


def test_plant_config_from_values_maps_the_planing_enumeration():
    cfg = PlantBlock.configure({"planing_model": 1, "substeps": 3, "theta0": 0.01})
    assert cfg.planing_model == "restoring" and cfg.substeps == 3 and cfg.initial.theta == 0.01
