"""Level-flight trims with a locked actuator (model/trim.py, python -m supercav_cosim.trim): the issue's numbers,
each trim an equilibrium of the full dynamics (1)-(4), the moment balance by hand, no trim where the physics has
none, and the command line."""
import math
import subprocess
import sys

import pytest
from paths import ROOT

from supercav_cosim.model.plant import dive_plane_derivatives, planing_immersion
from supercav_cosim.model.trim import level_trim, level_trims
from supercav_cosim.model.vehicle import VehicleParams
from supercav_cosim.scenario import load_scenario
from supercav_cosim.trim import feasibility_map, feasible_ranges, lock_is_feasible

P = VehicleParams()


@pytest.mark.parametrize("fin,theta,cavitator", [
    # issue 19, "solving (1)-(4) for level flight": fin locked at 8 deg -> theta -1.5, cavitator +4.7; at 10 deg ->
    # cavitator +8.4; the nominal trim: fin 5.7, cavitator -1.84 at theta ~ 0
    (8.0, -1.5, 4.7), (10.0, None, 8.4), (5.7, 0.0, -1.84)])
def test_the_issue_s_trims(fin, theta, cavitator):
    t = level_trim("fin", math.radians(fin), u_max=math.radians(15))
    assert t.feasible
    assert math.degrees(t.delta_c) == pytest.approx(cavitator, abs=0.05)
    if theta is not None:
        assert math.degrees(t.theta) == pytest.approx(theta, abs=0.05)


@pytest.mark.parametrize("locked,angle", [("fin", 5.7), ("fin", 8.0), ("fin", 20.0), ("cavitator", -1.842),
                                          ("cavitator", 0.0), ("cavitator", 10.0), ("cavitator", -5.0)])
def test_every_trim_is_an_equilibrium_of_the_full_dynamics(locked, angle):
    """Through dive_plane_derivatives (Eqs 1-4, planing included), not through the trim's own force sums."""
    trims = level_trims(locked, math.radians(angle))
    assert trims
    for t in trims:
        dz, dtheta, dw, dq = dive_plane_derivatives((0.0, t.theta, t.w, 0.0), t.delta_f, t.delta_c, P)
        assert abs(dz) < 1e-9 and dtheta == 0.0 and abs(dw) < 1e-6 and abs(dq) < 1e-6, (t, dz, dw, dq)
        assert (t.delta_f if locked == "fin" else t.delta_c) == math.radians(angle)


def test_inside_the_cavity_the_moment_balance_fixes_the_fin_s_angle_of_attack():
    """No planing (tail inside the cavity), q = 0, w = V tan(theta): M_z = -x_cg M g cos(theta) + L F_f = 0
    with F_f = -k n (theta + delta_f) (Eqs 5, 14), so theta + delta_f = -x_cg M g cos(theta) / (k n L)."""
    t = level_trim("fin", math.radians(5.7))
    assert planing_immersion(t.theta, P) == 0.0 and not t.on_wall
    k = P.cavitator_force_scale
    assert t.theta + t.delta_f == pytest.approx(-P.x_cg * P.M * P.g * math.cos(t.theta) / (k * P.n * P.L), rel=1e-9)


def test_no_trim_with_the_fin_locked_at_zero_or_below():
    """The fin alone balances the pitch moment of gravity (the cavitator makes none): it must carry the lift the
    moment balance above asks for, which no deflection <= 0 gives inside the searched pitches."""
    for angle in (0.0, -5.0, -25.0):
        assert level_trim("fin", math.radians(angle)) is None


def test_a_free_actuator_beyond_its_limit_is_infeasible_and_says_why():
    t = level_trim("cavitator", math.radians(15.0), u_max=math.radians(10.0))
    assert not t.feasible and "the fin would need 18.5 deg, beyond its 10 deg" in t.reason


def test_the_feasibility_map_of_the_limits_scenario():
    s = load_scenario("limits_step_faults")
    fmap = feasibility_map(s, 1.0)
    assert [math.degrees(a) for a, _ in fmap["fin"]][0] == pytest.approx(-25.0)
    assert [math.degrees(a) for a, _ in fmap["cavitator"]][-1] == pytest.approx(15.0)
    for locked, points in fmap.items():
        for a, t in points:
            assert lock_is_feasible(s, locked, a) == (t is not None and t.feasible)
    fin = [(round(math.degrees(a)), round(math.degrees(b))) for a, b in feasible_ranges(fmap["fin"])]
    assert fin[0][0] == 5 and not lock_is_feasible(s, "fin", 0.0) and lock_is_feasible(s, "fin", math.radians(8))


def test_the_command_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.trim", "--step", "5", "--plot", str(tmp_path / "m.png")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "fin locked: level flight can be held for lock angles 5 to" in r.stdout
    assert (tmp_path / "m.png").stat().st_size > 10_000
    for args in (["--step", "0"], ["no_such_scenario"]):
        r = subprocess.run([sys.executable, "-m", "supercav_cosim.trim", *args], capture_output=True, text=True,
                           cwd=ROOT)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""
