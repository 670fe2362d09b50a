"""Table 1 derived quantities (Eqs 2, 11, 12) against hand calculation, and parameter validation."""
import math

import pytest

from supercav_cosim.model.specs import ParameterError
from supercav_cosim.model.vehicle import VehicleParams

# Table 1: g = 9.81, m = 2, R_n = 0.0191, R = 0.0508, L = 1.8, C_x0 = 0.82, n = 0.5, V = 75, sigma = 0.03;
# rho = 1000.  Hand calculation, 6 significant digits:
#   R^2 = 0.00258064,  pi R^2 = 0.00810732,  R^4 = 6.65970e-6
#   M    = 7/9 * 2 * 1000 * 0.00810732 * 1.8                          = 22.7005 kg
#   x_cg = -17/28 * 1.8                                                = -1.09286 m
#   I_y  = 11/60 * 2000 pi * 6.65970e-6 * 1.8 + 133/405 * 2000 pi * 0.00258064 * 5.832
#        = 0.0138086 + 31.0543                                         = 31.0681 kg m^2
#   1.92/sigma - 3 = 61;  L/R_n = 94.2408;  K1 = 94.2408/61 - 1         = 0.544932
#   1 - 4.5 sigma/(1+sigma) = 1 - 0.131068                             = 0.868932
#   ln K1 = -0.607095;  K1^(40/17) = exp(-1.42846) = 0.239678;  K1^(23/17) = exp(-0.821375) = 0.439832
#   K2 = sqrt(1 - 0.868932 * 0.239678) = sqrt(0.791736)                 = 0.889795
#   sqrt(0.82 * 1.03 / 0.03) = sqrt(28.1533)                           = 5.30597
#   R_c = 0.0191 * 5.30597 * 0.889795                                  = 0.0901754 m
#   R_c_dot = -(20/17 * 5.30597 * 75 * 0.868932 * 0.439832)/(0.889795 * 61) = -178.928/54.2775 = -3.29654 m/s
HAND = {"M": 22.7005, "x_cg": -1.09286, "I_y": 31.0681, "K1": 0.544932, "K2": 0.889795,
        "R_c": 0.0901754, "R_c_dot": -3.29654}


@pytest.mark.parametrize("name", sorted(HAND))
def test_derived_quantity_matches_hand_calculation(name):
    assert getattr(VehicleParams(), name) == pytest.approx(HAND[name], rel=2e-5)


def test_inertia_matrix_is_J_of_eq_16():
    p = VehicleParams()
    (a, b), (c, d) = p.inertia_matrix
    assert (a, b, c, d) == pytest.approx((22.7005, 24.8084, 24.8084, 31.0681), rel=1e-5)  # -M x_cg = 24.8084
    (ia, ib), (ic, id_) = p.inverse_inertia_matrix
    assert a * ia + b * ic == pytest.approx(1.0) and a * ib + b * id_ == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name,value", [
    ("sigma", 0.0), ("sigma", -0.03), ("V", 0.0), ("V", -75.0), ("L", 0.0), ("R", 0.0), ("R_n", -1.0),
    ("m", 0.0), ("rho", 0.0), ("C_x0", 0.0), ("n", -0.5), ("g", -9.81),
    ("sigma", math.nan), ("V", math.inf), ("L", "long"),
])
def test_non_physical_value_is_rejected_with_its_name(name, value):
    with pytest.raises(ParameterError) as err:
        VehicleParams(**{name: value})
    assert err.value.name == name
    assert name in str(err.value)


def test_body_wider_than_cavity_is_rejected():
    # R_c = 0.0902 m with Table 1; a 0.1 m body does not fit in the cavity
    with pytest.raises(ParameterError, match="cavity radius"):
        VehicleParams(R=0.1)


def test_sigma_beyond_eq_12_domain_is_rejected():
    with pytest.raises(ParameterError, match="1.92/sigma"):
        VehicleParams(sigma=0.7)


def test_from_values_rejects_unknown_name():
    with pytest.raises(ParameterError, match="unknown parameter"):
        VehicleParams.from_values({"speed": 75.0})
