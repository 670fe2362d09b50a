"""ftc_active (model/laws/ftc_active.py): the Riccati solver, the lock monitor on hand-made sequences, the law equal to
ftc_constrained while no actuator is locked, and a locked cavitator isolated and flown on the fin alone."""
import math

import numpy as np
import pytest

from supercav_cosim.loop.catalog import scenario_dir
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import Diverged, simulate
from supercav_cosim.model.blocks import controller_block
from supercav_cosim.model.laws.ftc_active import ActiveConfig
from supercav_cosim.model.laws.monitor import Monitor, monitor_update
from supercav_cosim.model.laws.reconfiguration import reconfiguration
from supercav_cosim.model.linalg import care
from supercav_cosim.model.nominal import NominalModel

LIMITS = scenario_dir() / "limits_step_faults.toml"


def _care_by_eigenvectors(a, b, q, r):
    # the independent path: the stable invariant subspace of the Hamiltonian, from numpy's eigenvectors
    n = a.shape[0]
    h = np.block([[a, -b @ np.linalg.inv(r) @ b.T], [-q, -a.T]])
    ev, v = np.linalg.eig(h)
    s = v[:, ev.real < 0]
    return np.real(s[n:] @ np.linalg.inv(s[:n]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_sign_function_riccati_solution_is_the_eigenvector_one(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(5, 5)), rng.normal(size=(5, 1))
    q, r = np.diag(rng.uniform(0.1, 2.0, 5)), np.array([[0.5]])
    p = np.array(care(a.tolist(), b.tolist(), q.tolist(), r.tolist()))
    expected = _care_by_eigenvectors(a, b, q, r)
    assert np.abs(p - expected).max() <= 1e-9 * np.abs(expected).max()
    # and it solves the equation
    residual = a.T @ p + p @ a - p @ b @ np.linalg.inv(r) @ b.T @ p + q
    assert np.abs(residual).max() <= 1e-8 * np.abs(p).max()


CFG = ActiveConfig(residual_threshold=0.01, motion_threshold=0.01, persistence=0.005, release_threshold=0.01)
H = 0.001


def _run(positions, commands):
    m, out = Monitor(), []
    for k, p in enumerate(positions):
        m = monitor_update(m, p, None if k == 0 else commands[k - 1], k * H, H, CFG)
        out.append(m)
    return out


def test_a_servo_that_follows_its_command_is_never_isolated():
    u = [0.1 * math.sin(5 * k * H) for k in range(2000)]
    positions = [u[0]] + u[:-1]   # it reaches the previous command: residual 0
    assert not any(m.locked for m in _run(positions, u))
    assert max(m.residual for m in _run(positions, u)) == 0.0


def test_a_still_servo_far_from_its_command_is_isolated_after_the_persistence_and_released_when_it_moves():
    u = [0.05] * 30 + [0.2] * 70
    positions = [0.05] * 60 + [0.06 + 0.01 * k for k in range(40)]
    ms = _run(positions, u)
    # residual 0.15 > 0.01 from sample 31 (the command of sample 30 is 0.2); still from the start: isolated once
    # 0.005 s (5 samples) have passed, at sample 36
    assert [k for k, m in enumerate(ms) if m.locked][0] == 36 and ms[36].angle == 0.05
    # released when the position leaves the lock angle by more than 0.01: 0.06 + 0.01 k > 0.06 from k = 1
    assert ms[60].locked and not ms[61].locked


def test_a_slow_servo_that_moves_is_detected_but_not_isolated():
    u = [0.0] + [0.3] * 999
    positions = [min(0.3, 0.5 * k * H) for k in range(1000)]   # 0.5 rad/s, slower than the command
    ms = _run(positions, u)
    assert max(m.residual for m in ms) > CFG.residual_threshold and not any(m.locked for m in ms)


def test_the_reconfigured_law_serves_depth_and_a_locked_cavitator_rides_the_walls():
    model = NominalModel()
    fin = reconfiguration("fin", math.radians(8.0), model, math.radians(15.0), ActiveConfig())
    assert fin.serves == "depth" and fin.feasible
    # the trim of BEYOND.md: fin locked at 8 deg -> theta -1.5 deg, cavitator +4.7 deg
    assert math.degrees(fin.theta) == pytest.approx(-1.54, abs=0.02)
    assert math.degrees(fin.u_trim) == pytest.approx(4.73, abs=0.02)
    # the cavitator at its two-actuator trim: a design on each wall, beyond the band |theta| <= (R_c - R)/L
    held = reconfiguration("cavitator", -0.0321571990652279, model, math.radians(25.0), ActiveConfig())
    band = model.vehicle.planing_threshold
    assert held.serves == "walls" and held.walls[0].theta > band and held.walls[1].theta < -band
    # at 3 deg the trim is on the lower wall (docs/BEYOND.md's map: theta about -1.4 deg), and that wall's
    # design is the trim's own
    at3 = reconfiguration("cavitator", math.radians(3.0), model, math.radians(25.0), ActiveConfig())
    assert at3.theta < -band and at3.walls[1].theta == at3.theta


def test_with_the_fin_locked_the_law_takes_the_trim_whose_pitch_is_stable():
    """Fin locked at 15 deg: two trims on the walls within the cavitator's 15 deg (model/trim.py).  The upper
    one needs the smaller cavitator but its pitch diverges (numpy's eigenvalues of the linearisation, an
    independent path from the trims' Routh-Hurwitz test); the law takes the lower, stable one."""
    from supercav_cosim.model.level_flight import level_trims, linearised
    model = NominalModel()
    p, planing, angle, limit = model.vehicle, model.planing_model, math.radians(15.0), math.radians(15.0)
    trims = level_trims("fin", angle, p, planing, limit)
    assert len(trims) == 2 and trims[0].theta > 0 > trims[1].theta
    growth = [max(np.linalg.eigvals(np.array(linearised(1, angle, t.theta, t.w, t.delta_c, p, planing)[0])).real)
              for t in trims]
    assert growth[0] > 40.0 and growth[1] < 1e-6   # per second: upper wall unstable; lower wall stable
    assert [t.pitch_stable for t in trims] == [False, True] and all(t.feasible for t in trims)
    rc = reconfiguration("fin", angle, model, limit, ActiveConfig())
    assert rc.theta == trims[1].theta and rc.u_trim == pytest.approx(trims[1].delta_c) and rc.feasible


def test_a_locked_actuator_is_asked_for_a_position_it_can_show_it_reaches():
    """The probe: the two-actuator trim (fin 5.69 deg) when it is more than twice the release threshold
    (2 x 0.5 deg) from the lock angle, else the lock angle moved by 1 deg towards it."""
    from supercav_cosim.model.laws.reconfiguration import probe_command
    trim, thr = math.radians(5.69), math.radians(0.5)
    assert probe_command(trim, math.radians(20.0), thr) == trim
    assert math.degrees(probe_command(trim, math.radians(6.0), thr)) == pytest.approx(5.0)
    assert math.degrees(probe_command(trim, math.radians(5.0), thr)) == pytest.approx(6.0)
    assert math.degrees(probe_command(trim, trim, thr)) == pytest.approx(6.69)


def test_a_lock_at_the_trim_is_released_when_it_ends():
    """The fin locked at 6 deg, 0.3 deg from the trim the law then asked of it: a freed servo stopped within
    the 0.5 deg release threshold, the monitor never released it and the vehicle, flown on the cavitator
    alone, left the envelope at 13.9 s.  Now released 3 ms after the lock ends, and the depth is held."""
    lock = ["faults.fin.stuck.enabled=true", "faults.fin.stuck.hold=false", "faults.fin.stuck.angle=0.1047",
            "faults.fin.stuck.onset=9.0", "faults.fin.stuck.end=10.0"]
    run = _law_runs(lock, laws=("ftc_active",))["ftc_active"]
    t = run.time
    released = t[np.nonzero((t >= 10.0) & (run["controller.fin_locked"] < 0.5))[0][0]]
    assert 10.0 < released <= 10.01
    assert np.abs(run["plant.z"] + 1.0)[t >= 12.0].max() < 0.005


def _law_runs(overrides, laws=("ftc_constrained", "ftc_active")):
    s = load_scenario(LIMITS, [f"simulation.laws={list(laws)!r}".replace("'", '"')] + overrides)
    return {law: simulate(s, law, engine="monolithic") for law in laws}


def test_without_a_lock_ftc_active_is_ftc_constrained_exactly():
    runs = _law_runs(["simulation.stop=8.0"])
    a, c = runs["ftc_active"], runs["ftc_constrained"]
    for col in ("plant.z", "plant.theta", "controller.delta_f_cmd", "controller.delta_c_cmd", "controller.rho_hat_1"):
        assert np.array_equal(a[col], c[col]), col
    assert not a["controller.fin_locked"].any() and not a["controller.cavitator_locked"].any()


def test_a_locked_cavitator_is_isolated_and_the_fin_holds_the_depth():
    lock = ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=false",
            "faults.cavitator.stuck.angle=0.0524", "faults.cavitator.stuck.onset=9.0"]
    run = _law_runs(lock, laws=("ftc_active",))["ftc_active"]
    t = run.time
    isolated = t[np.nonzero(run["controller.cavitator_locked"] > 0.5)[0][0]]
    assert 9.0 < isolated <= 9.05
    assert np.abs(run["plant.z"] + 1.0)[t >= 12.0].max() < 0.05



def test_the_cavitator_jump_ftc_active_loses_can_be_flown_through(monkeypatch):
    """The cavitator locked at -9 deg from 9 s (lock_in_place; 7.9 deg reach the vehicle at Gamma_g = 0.88, a jump
    of 7.2 deg in one sample): ftc_active puts the tail through the upper wall 0.09 s after the onset.  A way
    through exists (docs/MODEL.md, "What it cannot do"): the fin commanded to 12.5 deg over the lock's first
    30 ms, open loop from the onset, and ftc_active from then on holds the depth.  So the campaign counts this
    lock feasible rightly, and the law, not the physics, loses it."""
    lock = ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=false",
            "faults.cavitator.stuck.angle=-0.1571", "faults.cavitator.stuck.onset=9.0"]
    with pytest.raises(Diverged, match="immersion"):
        _law_runs(lock, laws=("ftc_active",))
    law_outputs = controller_block.ControllerBlock.outputs

    def fin_held_over_the_first_30_ms(self, inputs, t):
        out = law_outputs(self, inputs, t)
        return (math.radians(12.5),) + out[1:] if 9.0 <= t < 9.03 - 1e-9 else out

    monkeypatch.setattr(controller_block.ControllerBlock, "outputs", fin_held_over_the_first_30_ms)
    run = _law_runs(lock, laws=("ftc_active",))["ftc_active"]
    assert run["controller.cavitator_locked"][run.time >= 9.03].all()
    assert np.abs(run["plant.z"] + 1.0)[run.time >= 12.0].max() < 0.005


def test_one_depth_integral_for_both_walls_centres_the_bounce():
    """The cavitator held where it is at 6 s (docs/MODEL.md, "What it cannot do"): the tail crosses the cavity
    from wall to wall and the law changes walls about nine times a second.  With the depth integral restarted at
    each change, z - z_d bounced between -4.3 and +5.4 cm over 12-20 s (mean +1.1 cm; the campaign's bound is
    5 cm); one integral for both walls removes the mean, and the bounce stays within the bound."""
    lock = ["faults.cavitator.stuck.enabled=true", "faults.cavitator.stuck.hold=true",
            "faults.cavitator.stuck.onset=6.0"]
    run = _law_runs(lock, laws=("ftc_active",))["ftc_active"]
    error = (run["plant.z"] + 1.0)[run.time >= 12.0]
    assert abs(error.mean()) < 0.005
    assert np.abs(error).max() < 0.05



def test_a_servo_seen_slow_is_commanded_from_where_it_is():
    """The fin at 1.6 rad/s (92 deg/s) while the law believes 200 deg/s: the monitor sees it slow within the
    step's first 0.03 s and gives the law its rate.  With the command filter going on from the command the
    servo had not reached, the law limit-cycled (3.5 m of depth error over 12-20 s); started again from the
    position the servo reports, it holds the depth as the same law told the rate from the start does (2.9 mm
    both)."""
    slow = ["actuators.fin.rate=1.6", "controller.limits.fin.rate=3.490658503988659"]
    seen = _law_runs(slow, laws=("ftc_active",))["ftc_active"]
    told = _law_runs(["actuators.fin.rate=1.6"], laws=("ftc_constrained",))["ftc_constrained"]
    for run in (seen, told):
        assert np.abs(run["plant.z"] + 1.0)[run.time >= 12.0].max() < 0.005
    assert not seen["controller.fin_locked"].any()       # slow, not locked

def test_the_lock_campaign_is_the_union_of_its_products():
    from supercav_cosim.campaigns.cases import cases
    from supercav_cosim.campaigns.schema import load_campaign
    from supercav_cosim.loop.catalog import campaign_dir
    c = load_campaign(campaign_dir() / "lock_in_place.toml")
    # fin: 8 angles x 2 onsets x 2 ends; cavitator the same; each held at its onset: 2 onsets x 2 ends
    assert len(cases(c)) == 8 * 2 * 2 + 8 * 2 * 2 + 2 * 2 + 2 * 2
    assert sum(1 for v in cases(c) if v.get("faults.cavitator.stuck.hold") is True) == 4


@pytest.mark.parametrize("lock", [False, True], ids=["limits_step_faults", "cavitator locked at 3 deg from 9 s"])
def test_every_gain_and_threshold_halved_or_raised_by_half_keeps_the_vehicle_in_the_envelope(lock):
    """The issue's robustness floor for ftc_active: each gain, the prefilter's bandwidth, each monitor threshold
    and each weight of the reconfigured law, -50 % and +50 %, one at a time (docs/BEYOND.md)."""
    from supercav_cosim.analysis.gain_search import ACTIVE_ROBUSTNESS, LOCK_CASE, robustness
    checks = robustness(LIMITS, "ftc_active", workers=2, names=ACTIVE_ROBUSTNESS, overrides=LOCK_CASE if lock else ())
    assert len(checks) == 2 * (len(ACTIVE_ROBUSTNESS) - 1)  # all but filter_bandwidth = inf
    assert [(name, f) for name, f, err in checks if err == math.inf] == []


def test_the_prefilter_follows_the_closed_form_response_of_its_triple_pole():
    # from rest at e0 = z_r - z_d, (s + w)^3 e = 0 gives e(t) = e0 exp(-w t) (1 + w t + (w t)^2 / 2): for a set-point
    # the step response of (s + w)^3 z_r = w^3 z_d from z0 = z_d + e0
    from supercav_cosim.model.reference import ShapedReference, shaping_advance
    e0, om, h = 1.0, 2.0, 1e-3
    s = ShapedReference(e0, 0.0, 0.0)
    for k in range(3000):
        s = shaping_advance(s, h, om)
        t = (k + 1) * h
        assert s.e == pytest.approx(e0 * math.exp(-om * t) * (1.0 + om * t + 0.5 * (om * t) ** 2), abs=1e-9)


def test_the_prefilter_starts_at_the_vehicle_and_keeps_a_tracking_reference_s_derivatives():
    from supercav_cosim.model.reference import (
        ReferenceConfig,
        reference_sample,
        shaped_sample,
        shaping_advance,
        shaping_start,
    )
    V = 75.0
    ref = ReferenceConfig(kind="sine", z=-1.0, amplitude=1.0, omega=1.0)
    x = (0.3, math.radians(-1.0), 3.0, 0.0)
    raw = reference_sample(ref, 0.0, V)
    s = shaping_start(x, raw, V)
    shaped = shaped_sample(s, raw, 2.0, V)
    # at the first sample the shaped depth and vertical speed are the vehicle's, its acceleration zero
    assert shaped.x1d[0] == pytest.approx(0.3, abs=1e-15)
    assert shaped.x1d_dot[0] == pytest.approx(3.0 * math.cos(x[1]) - V * math.sin(x[1]), abs=1e-12)
    assert shaped.x1d_ddot[0] == pytest.approx(0.0, abs=1e-15)
    # and it stays kinematically consistent (z_r' = w_r - V theta_r) while it decays onto the reference
    for _ in range(15000):
        s = shaping_advance(s, 1e-3, 2.0)
    raw = reference_sample(ref, 15.0, V)
    shaped = shaped_sample(s, raw, 2.0, V)
    assert shaped.x1d_dot[0] == pytest.approx(shaped.x2d[0] - V * shaped.x1d[1], abs=1e-12)
    assert abs(shaped.x1d[0] - raw.x1d[0]) < 1e-6 and abs(shaped.x1d_dot[0] - raw.x1d_dot[0]) < 1e-6


def test_the_prefilter_halves_the_fin_command_s_variation_in_the_step_s_first_two_seconds():
    """Issue 19's transient target on limits_step_faults: the fin command's total variation over [0, 2] s at most
    half of ftc_constrained's without the prefilter (the same law, the other path), and max |z - z_d| over 8-20 s
    at most 5 mm, for ftc_constrained and ftc_active."""
    from supercav_cosim.analysis.metrics import command_quality
    runs = {"without": _law_runs(["controller.ftc_constrained.prefilter_bandwidth=inf"], laws=("ftc_constrained",))
            ["ftc_constrained"], **_law_runs([])}
    fin = load_scenario(LIMITS).config("faults").fin
    tv = {k: command_quality(r.time, r["controller.delta_f_cmd"], fin.u_max, fin.rate, 0.0, 2.0)["total_variation"]
          for k, r in runs.items()}
    for law in ("ftc_constrained", "ftc_active"):
        assert tv[law] <= 0.5 * tv["without"]
        t = runs[law].time
        assert np.abs(runs[law]["plant.z"] + 1.0)[(t >= 8.0) & (t <= 20.0)].max() <= 0.005


def test_controller_state_round_trip_includes_the_monitors_the_lock_and_the_prefilter():
    from supercav_cosim.model.blocks.controller_block import ControllerBlock
    block = ControllerBlock(load_scenario(LIMITS).controller("ftc_active"))
    # the fin's servo reports 0.2 rad whatever it is asked; the cavitator's follows (0 is where it was asked)
    state = (-1.0, 0.0, 0.0, 0.0)
    for k in range(40):
        inputs = state + (0.0,) * 10 + (0.2, block.law.filter.command[1])
        block.advance(inputs, k * 1e-3, 1e-3)
    saved = block.state()
    assert saved["active"]["monitors"][0][2] is True and saved["shaping"] is not None
    inputs = state + (0.0,) * 10 + (0.2, block.law.filter.command[1])
    after = [block.outputs(inputs, 0.04), block.advance(inputs, 0.04, 1e-3), block.state()]
    block.restore(saved)
    assert [block.outputs(inputs, 0.04), block.advance(inputs, 0.04, 1e-3), block.state()] == after
