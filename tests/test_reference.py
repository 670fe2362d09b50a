"""References: the set-point of the step experiment and the continuous tracking (43) as read in MODEL-NOTES."""

import pytest

from supercav_cosim.model.reference import ReferenceConfig, reference_sample

V = 75.0


def test_setpoint_of_the_step_experiment():
    r = reference_sample(ReferenceConfig(kind="setpoint", z=-1.0), 3.0, V)
    assert r.x1d == (-1.0, 0.0) and r.x2d == (0.0, 0.0)
    assert r.x1d_dot == r.x1d_ddot == r.x2d_dot == (0.0, 0.0)


def test_tracking_43_at_t_1_by_hand():
    # z_d = cos t - 1 = 0.540302 - 1 = -0.459698;  z_d' = -sin 1 = -0.841471;  z_d'' = -cos 1 = -0.540302
    # theta_d = -z_d'/V = 0.841471/75 = 0.0112196;  q_d = theta_d' = cos(1)/75 = 0.00720403
    # q_d' = -sin(1)/75 = -0.0112196
    r = reference_sample(ReferenceConfig(kind="sine", z=-1.0, amplitude=1.0, omega=1.0), 1.0, V)
    assert r.x1d == pytest.approx((-0.459698, 0.0112196), rel=1e-5)
    assert r.x1d_dot == pytest.approx((-0.841471, 0.00720403), rel=1e-5)
    assert r.x1d_ddot == pytest.approx((-0.540302, -0.0112196), rel=1e-5)
    assert r.x2d == pytest.approx((0.0, 0.00720403), rel=1e-5)
    assert r.x2d_dot == pytest.approx((0.0, -0.0112196), rel=1e-5)


@pytest.mark.parametrize("cfg", [
    ReferenceConfig(kind="sine", z=-1.0, amplitude=0.5, omega=2.0, phase=0.3, w=0.2),
    ReferenceConfig(kind="ramp", z=0.0, rate=-0.5, time=1.0, w=0.1),
])
def test_profiles_are_kinematically_consistent(cfg):
    """x1d' = A x1d + x2d (Section 3.2), and each derivative is the numerical derivative of its signal."""
    d = 1e-6
    for t in (1.5, 2.0, 3.7):
        r = reference_sample(cfg, t, V)
        assert r.x1d_dot[0] == pytest.approx(-V * r.x1d[1] + r.x2d[0], abs=1e-12)
        assert r.x1d_dot[1] == pytest.approx(r.x2d[1], abs=1e-12)
        rp, rm = reference_sample(cfg, t + d, V), reference_sample(cfg, t - d, V)
        for a, b, c in ((rp.x1d, rm.x1d, r.x1d_dot), (rp.x1d_dot, rm.x1d_dot, r.x1d_ddot),
                        (rp.x2d, rm.x2d, r.x2d_dot)):
            assert ((a[0] - b[0]) / (2 * d), (a[1] - b[1]) / (2 * d)) == pytest.approx(c, abs=1e-6)


def test_step_reference():
    cfg = ReferenceConfig(kind="step", z=0.0, z_final=-2.0, time=4.0)
    assert reference_sample(cfg, 3.9, V).x1d[0] == 0.0
    assert reference_sample(cfg, 4.0, V).x1d[0] == -2.0


def test_external_kind_has_no_builtin_generator():
    with pytest.raises(ValueError, match="external"):
        reference_sample(ReferenceConfig(kind="external"), 0.0, V)
