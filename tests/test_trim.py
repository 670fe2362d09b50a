"""Level-flight trims with a locked actuator (model/trim.py, python -m supercav_cosim.trim): the issue's numbers,
each trim an equilibrium of the full dynamics (1)-(4), the moment balance by hand, no trim where the physics has
none, and the command line."""
import math
import subprocess
import sys

import pytest
from paths import ROOT

from supercav_cosim.analysis.feasibility import feasibility_map, feasible_ranges, lock_is_feasible
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.model.level_flight import level_trim, level_trims
from supercav_cosim.model.plant import dive_plane_derivatives, planing_immersion
from supercav_cosim.model.vehicle import VehicleParams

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
    assert "fin locked: a level trim exists for lock angles 5 to" in r.stdout
    assert (tmp_path / "m.png").stat().st_size > 10_000
    for args in (["--step", "0"], ["no_such_scenario"]):
        r = subprocess.run([sys.executable, "-m", "supercav_cosim.trim", *args], capture_output=True, text=True,
                           cwd=ROOT)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""


def _pitch_peak_driven_nose_up(fin_deg: float, seconds: float = 2.0) -> float:
    """The nonlinear model (Eqs 1-16, RK4) from level flight at the free trim's cavitator (-1.84 deg), the fin
    fixed at ``fin_deg`` and the cavitator driven at 200 deg/s to -15 deg (the way that pitches the vehicle
    towards the upper wall) and held there: the largest pitch reached, deg."""
    from supercav_cosim.model.plant import rk4_step
    x, u, h, limit = (0.0, 0.0, 0.0, 0.0), math.radians(-1.84), 1e-3, math.radians(15.0)
    peak = -math.inf
    for _ in range(int(seconds / h)):
        u = max(-limit, u - math.radians(200.0) * h)
        x = rk4_step(x, math.radians(fin_deg), u, h, 10, P)
        peak = max(peak, math.degrees(x[1]))
    return peak


def test_a_diverging_trim_the_cavitator_cannot_reach_from_level_flight_is_not_feasible():
    """The fin locked at 20 deg: the lower wall's trim needs 15.8 deg of cavitator, beyond its 15; the upper
    wall's (theta 3.86 deg, cavitator -4.38 deg) balances within it, but its pitch diverges at about 49 /s with
    the fin fixed, and from level flight lambda |xi_0| exceeds |beta| du_max (trim.py ``recoverable``).  So a
    trim exists (the first reading) and level flight cannot be held from where the lock finds the vehicle.
    The nonlinear model, an independent path from the linearisation, agrees: the cavitator driven the whole way
    towards the upper wall leaves the pitch below 3.86 deg, where at 6 deg of fin the same drive carries the
    pitch past the upper trim's (1.78 deg), which ``recoverable`` accepts."""
    from supercav_cosim.analysis.feasibility import recoverable
    s = load_scenario("limits_step_faults")
    fin, level = math.radians(20.0), (0.0, 0.0, 0.0)
    upper = [t for t in level_trims("fin", fin) if t.theta > 0.0]
    assert len(upper) == 1 and math.degrees(upper[0].theta) == pytest.approx(3.86, abs=0.01)
    assert lock_is_feasible(s, "fin", fin) and not lock_is_feasible(s, "fin", fin, start=level)
    limits = (-math.radians(15.0), math.radians(15.0))
    assert not recoverable(s, upper[0], level, limits)
    assert _pitch_peak_driven_nose_up(20.0) < 3.86
    upper6 = [t for t in level_trims("fin", math.radians(6.0)) if t.theta > 0.0 and t.on_wall][0]
    assert recoverable(s, upper6, level, limits) and _pitch_peak_driven_nose_up(6.0) > math.degrees(upper6.theta)


def test_the_free_actuator_s_loss_of_effectiveness_narrows_what_it_can_hold():
    """The fin locked at 20 deg delivers 14.4 deg at Gamma_g = 0.72 (41); the stable trim then needs 12.4 deg of
    cavitator, within its 15 deg command but not within the 0.72 x 15 = 10.8 deg that command delivers (and the
    upper wall's diverging trim cannot be reached from level flight, above)."""
    s = load_scenario("limits_step_faults")
    delivered, reach = math.radians(20.0) * 0.72, math.radians(15.0) * 0.72
    lower = [t for t in level_trims("fin", delivered) if t.theta < 0.0]
    assert len(lower) == 1 and math.degrees(lower[0].delta_c) == pytest.approx(12.4, abs=0.05)
    assert lock_is_feasible(s, "fin", delivered, start=(0.0, 0.0, 0.0))
    assert not lock_is_feasible(s, "fin", delivered, (-reach, reach), start=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("fin_deg,feasible", [(10.0, True), (20.0, False)])
def test_a_run_s_lock_is_feasible_when_level_flight_can_be_held_through_it(fin_deg, feasible):
    """metrics.py on a run of limits_step_faults (faults (41), (42) on both actuators from 5 s) with the fin locked
    from 6 s to the end: at 20 deg a trim exists at every deflection reaching the vehicle with the cavitator
    within its 15 deg (``trim_exists``), yet not within what the cavitator delivers under its own Gamma_g,
    0.7-0.9 (the test above), nor reachable on the upper wall: not feasible; at 10 deg (7.2-8.3 deg reaching the
    vehicle over 6-8 s) both readings hold."""
    from supercav_cosim.analysis.metrics import law_metrics
    from supercav_cosim.loop.simulation import simulate_monolithic
    s = load_scenario("limits_step_faults", ["simulation.stop=8.0", "faults.fin.stuck.enabled=true",
                                             "faults.fin.stuck.hold=false",
                                             f"faults.fin.stuck.angle={math.radians(fin_deg)}",
                                             "faults.fin.stuck.onset=6.0"])
    lock = law_metrics(simulate_monolithic(s, "ftc_active"), s, "ftc_active")["locks"]["fin"]
    assert lock["trim_exists"] and lock["feasible"] == feasible
    # the largest deflection reaching the vehicle, at 8 s: Gamma_g = 0.8 + 0.1 cos(0.2 pi 8) (41), plus Gamma_d
    # = 0.01-0.02 deg (42)
    g_end = 0.8 + 0.1 * math.cos(0.2 * math.pi * 8.0)
    assert lock["deflection_max"] == pytest.approx(math.radians(fin_deg) * g_end, abs=math.radians(0.03))
