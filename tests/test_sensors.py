"""The sensor block (model/sensors.py, SensorFaultInjector.fmu): each fault by hand, reproducible noise in every
engine and importer, the loop with every sensor fault off exactly the loop without the block, a depth bias that
the laws cannot tell from a true offset, and bad sensor keys refused in one line."""
import csv
import json
import math
import re
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmi_helpers import Instance
from fmpy import read_model_description, simulate_fmu
from paths import ROOT

from supercav_cosim.campaigns.cases import cases, overrides
from supercav_cosim.campaigns.schema import load_campaign
from supercav_cosim.loop.description import LOOP
from supercav_cosim.loop.scenario import ScenarioError, load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.model.blocks.sensor_block import SensorBlock
from supercav_cosim.model.sensors import SignalFaults, measured_value, quantized, standard_normal
from supercav_cosim.model.windows import Oscillation, Window

FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"
Z_BIAS = ["sensors.z.bias.enabled=true", "sensors.z.bias.onset=10.0", "sensors.z.bias.offset=0.1"]


# ---------------------------------------------------------------------------------------------
# Each fault by hand
# ---------------------------------------------------------------------------------------------
def _on(onset=1.0, end=math.inf):
    return Window(True, onset, end)


def test_every_fault_off_is_the_true_value_exactly():
    b = SensorBlock.from_values({})
    x = (0.1 + 0.2, -0.017453292519943295, 3.0, 1e-300)
    assert b.outputs(x, 5.0) == x


@pytest.mark.parametrize("faults,t,expected", [
    # scale: 1.5 * 2.0
    (SignalFaults(scale_window=_on(), scale_factor=1.5), 2.0, 3.0),
    # bias: 2 + 0.1 + 0.05 sin(2 * 3 + 0.5)
    (SignalFaults(bias_window=_on(), bias=Oscillation(0.1, 0.05, 2.0, 0.5)), 3.0, 2.0 + 0.1 + 0.05 * math.sin(6.5)),
    # drift: 2 + 0.2 * (4 - 1)
    (SignalFaults(drift_window=_on(), drift_rate=0.2), 4.0, 2.0 + 0.2 * 3.0),
    # scale, then bias, then drift: 0.5 * 2 + 0.1 + 0.2 * (4 - 1)
    (SignalFaults(scale_window=_on(), scale_factor=0.5, bias_window=_on(), bias=Oscillation(0.1, 0.0, 0.0, 0.0),
                  drift_window=_on(), drift_rate=0.2), 4.0, 1.0 + 0.1 + 0.6),
    # before the onset and from the end on: the true value
    (SignalFaults(scale_window=_on(1.0, 3.0), scale_factor=1.5), 0.5, 2.0),
    (SignalFaults(scale_window=_on(1.0, 3.0), scale_factor=1.5), 3.0, 2.0),
])
def test_scale_bias_and_drift_by_hand(faults, t, expected):
    m, frozen = measured_value(2.0, t, faults, 0, 0, None)
    assert m == expected and frozen is None


def test_noise_is_std_times_the_keyed_draw():
    f = SignalFaults(noise_window=_on(0.0), noise_std=0.01, noise_seed=7)
    for k in (0, 1, 1000):
        assert measured_value(0.0, 1.0, f, 2, k, None)[0] == 0.01 * standard_normal(7, 2, k)


def test_the_noise_is_standard_normal_and_independent_across_seeds_and_signals():
    n = 20000
    draws = [standard_normal(1, 0, k) for k in range(n)]
    # mean within 4 standard errors of 0, standard deviation within 2 % of 1, no draw beyond 6 sigma
    assert abs(statistics.fmean(draws)) < 4 / math.sqrt(n)
    assert abs(statistics.pstdev(draws) - 1.0) < 0.02 and max(map(abs, draws)) < 6.0
    # a tenth of the draws beyond +-1.645 (the normal's 90 % interval), within 4 binomial standard errors
    assert abs(sum(abs(d) > 1.6448536269514722 for d in draws) / n - 0.1) < 4 * math.sqrt(0.09 / n)
    others = {"seed 2": [standard_normal(2, 0, k) for k in range(n)],
              "stream 1": [standard_normal(1, 1, k) for k in range(n)]}
    for name, other in others.items():
        assert abs(np.corrcoef(draws, other)[0, 1]) < 4 / math.sqrt(n), name
    assert draws[:5] == [standard_normal(1, 0, k) for k in range(5)]  # a pure function of (seed, stream, k)


def test_freeze_holds_the_measured_value_of_the_first_sample_in_its_window():
    f = SignalFaults(freeze_window=_on(1.0, 2.0), bias_window=_on(0.0), bias=Oscillation(0.1, 0.0, 0.0, 0.0))
    m, held = measured_value(5.0, 1.0, f, 0, 0, None)
    assert m == held == 5.1
    assert measured_value(7.0, 1.5, f, 0, 1, held) == (5.1, 5.1)     # the reading at onset, whatever the truth
    assert measured_value(7.0, 2.0, f, 0, 2, held) == (7.1, None)    # from the end on: live again


def test_the_block_counts_its_samples_and_its_state_round_trips():
    values = {"theta.noise.enabled": True, "theta.noise.std": 0.01, "theta.noise.seed": 3,
              "q.freeze.enabled": True, "q.freeze.onset": 0.002}
    a = SensorBlock.from_values(values)
    x = (1.0, 0.0, 0.0, 0.5)
    for k in range(3):
        assert a.outputs(x, k * 1e-3)[1] == 0.01 * standard_normal(3, 1, k)
        a.advance(x, k * 1e-3, 1e-3)
    b = SensorBlock.from_values(values)
    b.restore(a.state())
    x2 = (1.0, 0.0, 0.0, 0.9)
    assert b.outputs(x2, 3e-3) == a.outputs(x2, 3e-3) == (1.0, 0.01 * standard_normal(3, 1, 3), 0.0, 0.5)


# ---------------------------------------------------------------------------------------------
# Measurements as they come: period, delay, quantization, not measured
# ---------------------------------------------------------------------------------------------
def _run(values, inputs, h, start=0.0):
    """The block's outputs at t = start, start + h, ... (t accumulated as a host's clock adds h)."""
    b, t, out = SensorBlock.from_values(values, start), start, []
    for x in inputs:
        out.append(b.outputs(x, t))
        b.advance(x, t, h)
        t += h
    return out, b


def test_a_period_samples_at_the_first_point_at_or_after_each_multiple_and_holds():
    # T = 0.02, h = 0.005: points 0, .005, ..., .045; new samples at 0, 0.02, 0.04 only (of z = k at point k)
    out, _ = _run({"z.period": 0.02}, [(float(k), 0.1, 0.2, 0.3) for k in range(10)], 0.005)
    assert [o[0] for o in out] == [0.0, 0.0, 0.0, 0.0, 4.0, 4.0, 4.0, 4.0, 8.0, 8.0]
    assert [o[1:] for o in out] == [(0.1, 0.2, 0.3)] * 10          # the other signals: every point, exactly
    # h = 0.015 from start 1.0: points 1, 1.015, ..., 1.09; due 1, 1.02, 1.04, 1.06, 1.08 -> sampled at points
    # 0, 2 (1.03), 3 (1.045), 4 (1.06), 6 (1.09).  Anchored on 1 + j T: a period counted from each sample
    # (1.03 + 0.02 = 1.05 due next) would skip point 3
    out, _ = _run({"w.period": 0.02}, [(0.0, 0.0, float(k), 0.0) for k in range(7)], 0.015, start=1.0)
    assert [o[2] for o in out] == [0.0, 0.0, 2.0, 3.0, 4.0, 4.0, 6.0]


def test_a_delay_measures_the_input_received_delay_before_and_the_first_one_until_then():
    # delay 0.01, h = 0.005, theta = k + 1 at point k: the value from two points before (t_i <= t - 0.01);
    # at 0 and 0.005 the history does not reach back that far: the first input, 1
    out, b = _run({"theta.delay": 0.01}, [(0.0, k + 1.0, 0.0, 0.0) for k in range(6)], 0.005)
    assert [o[1] for o in out] == [1.0, 1.0, 1.0, 2.0, 3.0, 4.0]
    # pruned to what the delay needs: after the point 0.025 a sample reads the entry of 0.025 - 0.01 or later
    assert b.state()["history"] == [[], [[0.015, 4.0], [0.02, 5.0], [0.025, 6.0]], [], []]


@pytest.mark.parametrize("m,step,expected", [
    (0.123, 0.01, 0.12),     # 12.3 + 0.5 -> 12 -> 0.12
    (0.125, 0.01, 0.13),     # 12.5 + 0.5 -> 13 -> 0.13
    (-0.125, 0.01, -0.12),   # -12.5 + 0.5 = -12 -> -0.12 (halves up)
    (0.3, 0.0, 0.3),         # step 0: none
    (1.0, 1e-320, 1.0),      # 1 / 1e-320 = inf: beyond the floats, m unchanged
    (1.5e308, 1e308, 1.5e308),  # 1e308 * floor(2.0) = inf: m unchanged
])
def test_quantization_rounds_to_the_nearest_multiple(m, step, expected):
    assert quantized(m, step) == expected


def test_a_signal_not_measured_reads_zero_whatever_its_faults():
    values = {"q.measured": False, "q.bias.enabled": True, "q.bias.offset": 1.0}
    out, _ = _run(values, [(1.0, 2.0, 3.0, 4.0 + k) for k in range(3)], 1e-3)
    assert out == [(1.0, 2.0, 3.0, 0.0)] * 3


def test_noise_comes_before_the_quantization():
    # theta = 0.5, noise std 0.05 of n_0 = standard_normal(3, 1, 0) = -0.6941906642961091:
    # 0.5 - 0.05 * 0.694... = 0.4652904667851945, / 0.01 = 46.53 -> 47 steps: 0.01 * 47 = 0.47000000000000003
    # (quantized first, 0.5, then noisy: 0.4652...)
    assert standard_normal(3, 1, 0) == -0.6941906642961091
    values = {"theta.noise.enabled": True, "theta.noise.std": 0.05, "theta.noise.seed": 3, "theta.quantization": 0.01}
    out, _ = _run(values, [(0.0, 0.5, 0.0, 0.0)], 1e-3)
    assert out[0][1] == 0.01 * 47 == 0.47000000000000003


def test_odd_periods_delays_and_steps_neither_crash_nor_make_a_nan():
    # a period below any float's resolution of t (j period overflows: every point samples), one beyond the run,
    # a delay beyond it (the first input throughout), a step of the smallest double, one of 1e300
    values = {"z.period": 5e-324, "q.period": 1e300, "theta.delay": 1e300, "w.quantization": 5e-324,
              "z.quantization": 1e300, "q.delay": 1e-300}
    out, b = _run(values, [(1e300 * (-1) ** k, 0.1 * k, -1e-300, 1e5 + k) for k in range(20)], 1e-3)
    assert out[-1] == (-1e300, 0.0, -1e-300, 1e5)     # 1e300 * floor(-1 + 0.5) = -1e300; q held from t = 0
    assert not any(math.isnan(v) for o in out for v in o) and b.state()["next_sample"] == [20, 0, 0, 1]


AS_THEY_COME = {"z.period": 0.003, "z.delay": 0.002, "theta.noise.enabled": True, "theta.noise.std": 0.01,
                "w.quantization": 0.001, "w.delay": 0.0015, "q.freeze.enabled": True, "q.freeze.onset": 0.004}


def test_the_state_round_trips_mid_run_with_its_history():
    inputs = [(0.1 * k, 0.01 * k, 0.0123 * k, 0.5 + k) for k in range(14)]
    whole, _ = _run(AS_THEY_COME, inputs, 1e-3)
    first, a = _run(AS_THEY_COME, inputs[:7], 1e-3)
    state = json.loads(json.dumps(a.state()))
    # z sampled at 0.006 (j = 2) of z(0.006 - 0.002) = 0.1 * 4, held; next j = 3 (0.009); the history kept
    # from 0.004 (samples after 0.006 read 0.004 or later; 0.1 * 6 = 0.6000000000000001)
    assert state["history"][0] == [[0.004, 0.4], [0.005, 0.5], [0.006, 0.6000000000000001]]
    assert state["next_sample"][0] == 3 and state["held"][0] == 0.4 and first[6][0] == 0.4
    b = SensorBlock.from_values(AS_THEY_COME)
    b.restore(state)
    assert b.state() == state
    t, rest = 7e-3, []
    for x in inputs[7:]:
        rest.append(b.outputs(x, t))
        b.advance(x, t, 1e-3)
        t += 1e-3
    assert first + rest == whole


@pytest.mark.parametrize("change,message", [
    (lambda s: s.pop("held"), "has no held"),
    (lambda s: s["next_sample"].pop(), "expected 4 next_sample values"),
    (lambda s: s["next_sample"].__setitem__(0, -1), "next_sample indices"),
    (lambda s: s["history"][0].append([1.0]), "z history as [time, value] pairs"),
    (lambda s: s["history"][0].append([0.001, 1.0]), "times are not in order"),
])
def test_a_state_of_the_wrong_shape_is_a_value_error(change, message):
    _, a = _run(AS_THEY_COME, [(1.0, 0.0, 0.0, 0.0)] * 5, 1e-3)
    state = json.loads(json.dumps(a.state()))
    change(state)
    with pytest.raises(ValueError, match=re.escape(message)):
        SensorBlock.from_values(AS_THEY_COME).restore(state)


def test_at_their_defaults_the_new_keys_leave_todays_outputs():
    """Given at their defaults they keep the fast path; with faults on, the outputs are today's chain
    (measured_value of sample k, the frozen value carried) to the bit."""
    defaults = {f"{s}.{k}": v for s in ("z", "theta", "w", "q")
                for k, v in (("measured", True), ("period", 0.0), ("delay", 0.0), ("quantization", 0.0))}
    assert not SensorBlock.from_values(defaults)._active
    faults = {**defaults, "z.bias.enabled": True, "z.bias.offset": 0.1, "z.bias.amplitude": 0.02,
              "z.bias.omega": 3.0, "theta.noise.enabled": True, "theta.noise.std": 0.01, "w.scale.enabled": True,
              "w.scale.factor": 1.1, "q.freeze.enabled": True, "q.freeze.onset": 0.01, "q.drift.enabled": True,
              "q.drift.rate": 0.5}
    inputs = [(0.01 * k, -0.002 * k, 3.0 + 0.1 * k, 0.02 * k) for k in range(30)]
    out, b = _run(faults, inputs, 1e-3)
    frozen, t = [None] * 4, 0.0
    for k, (x, o) in enumerate(zip(inputs, out)):
        today = [measured_value(xi, t, f, i, k, frozen[i]) if f.any_enabled else (xi, None)
                 for i, (xi, f) in enumerate(zip(x, b.config.signals))]
        assert o == tuple(m for m, _ in today), k
        frozen, t = [fz for _, fz in today], t + 1e-3


# ---------------------------------------------------------------------------------------------
# The loop
# ---------------------------------------------------------------------------------------------
def _has_sensor_table(path) -> bool:
    from supercav_cosim.loop.toml_tables import ScenarioError, read_toml
    return "sensors" in read_toml(path, str(path), ScenarioError)[1]


@pytest.mark.parametrize("scenario", sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml")
                                            if not _has_sensor_table(p)))
def test_with_every_sensor_fault_off_the_loop_is_the_loop_without_the_sensor_block(scenario):
    """Monolithic, every shipped scenario and law (the runs may diverge: the rows up to then)."""
    from supercav_cosim.loop.simulation import Diverged
    s = load_scenario(scenario, ["simulation.stop=3.0"])
    for law in s.laws:
        runs = []
        for loop in (LOOP, LOOP.without("sensors")):
            try:
                runs.append(simulate(s, law, "monolithic", loop=loop))
            except Diverged as e:
                runs.append(e.trajectory)
        four, three = runs
        assert four.columns == three.columns[:1] + [f"sensors.{n}" for n in SensorBlock.PASSTHROUGH] + three.columns[1:]
        assert np.array_equal(four.data[:, 5:], three.data[:, 1:]), (scenario, law)
        for out, inp in SensorBlock.PASSTHROUGH.items():  # the samples of the plant's state (the last row holds)
            assert np.array_equal(four[f"sensors.{out}"][:-1], four[f"plant.{inp}"][:-1])


def test_the_cosimulation_with_four_fmus_equals_the_one_with_three(fmus):
    s = load_scenario(FAULTS, ["simulation.stop=2.0"])
    four = simulate(s, "ftc", "cosim", fmu_dir=Path(fmus["SupercavitatingVehicle"]).parent)
    three = simulate(s, "ftc", "cosim", fmu_dir=Path(fmus["SupercavitatingVehicle"]).parent,
                     loop=LOOP.without("sensors"))
    assert np.array_equal(four.data[:, 5:], three.data[:, 1:])


def test_the_numbers_of_the_campaigns_made_before_the_sensor_block():
    """docs/campaigns/fault_grid/cases.csv was written by the loop of three blocks: three of its cases, run
    again, give the same final errors and IAE to the last bit."""
    campaign = load_campaign("fault_grid")
    with open(ROOT / "docs" / "campaigns" / "fault_grid" / "cases.csv", encoding="utf-8") as f:
        rows = {(r["case"], r["law"]): r for r in csv.DictReader(f)}
    from supercav_cosim.analysis.metrics import law_metrics
    from supercav_cosim.campaigns.cases import case_id
    for values in [cases(campaign)[i] for i in (0, 45, 111)]:
        s = load_scenario(campaign.scenario, overrides(campaign, values))
        for law in campaign.laws:
            row = rows[(case_id(values), law)]
            if row["outcome"] != "ok":
                continue
            m = law_metrics(simulate(s, law, "monolithic"), s, law)
            for signal in ("z", "theta", "w", "q"):
                assert repr(m["final_error"][signal]) == row[f"final_error.{signal}"], (values, law, signal)
                assert repr(m["iae"][signal]) == row[f"iae.{signal}"], (values, law, signal)


def test_a_depth_bias_moves_the_vehicle_by_the_bias_in_both_engines(fmus):
    """The sensor reads 0.1 m deep from 10 s: the FTC drives the measured depth to z_d = -1 m, so the true
    depth goes to -1.1 m (z is positive down: 0.1 m shallower than commanded).  No law here can tell."""
    s = load_scenario(FAULTS, Z_BIAS + ['simulation.laws=["ftc"]'])
    mono = simulate(s, "ftc", "monolithic")
    co = simulate(s, "ftc", "cosim", fmu_dir=Path(fmus["SupercavitatingVehicle"]).parent)
    assert np.array_equal(mono.data, co.data)
    t = mono.time
    assert mono["plant.z"][-1] == pytest.approx(-1.1, abs=2e-3)
    assert mono["sensors.z_meas"][-1] == pytest.approx(-1.0, abs=2e-3)
    after = t[:-1] >= 10.0   # the sensor's samples of the plant's state (its last row holds)
    z, z_meas = mono["plant.z"][:-1], mono["sensors.z_meas"][:-1]
    assert np.allclose(z_meas[after] - z[after], 0.1, rtol=0, atol=1e-15)
    assert np.array_equal(z_meas[~after], z[~after])
    assert s.fault_onsets["sensors.z.bias"] == 10.0


def test_noise_is_the_same_bytes_in_both_engines_and_after_a_state_round_trip(fmus):
    s = load_scenario("sensor_faults", ["simulation.stop=1.0", 'simulation.laws=["ftc"]'])
    mono = simulate(s, "ftc", "monolithic")
    co = simulate(s, "ftc", "cosim", fmu_dir=Path(fmus["SupercavitatingVehicle"]).parent)
    assert np.array_equal(mono.data, co.data)
    noise = mono["sensors.theta_meas"] - mono["plant.theta"]
    assert np.std(noise) == pytest.approx(s.parameters("sensors")["theta.noise.std"], rel=0.1)

    inst = Instance(fmus["SensorFaultInjector"])
    inst.initialize(theta__noise__enabled=True, theta__noise__std=0.01, theta__noise__seed=5)
    inst.set(z=0.0, theta=0.0, w=0.0, q=0.0)
    for k in range(5):
        inst.fmu.doStep(k * 1e-3, 1e-3)
    state = inst.fmu.serializeFMUstate(inst.fmu.getFMUstate())
    after = []
    for k in range(5, 10):
        inst.fmu.doStep(k * 1e-3, 1e-3)
        after.append(inst.get("theta_meas")[0])
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(state))
    again = []
    for k in range(5, 10):
        inst.fmu.doStep(k * 1e-3, 1e-3)
        again.append(inst.get("theta_meas")[0])
    assert after == again == [0.01 * standard_normal(5, 1, k) for k in range(5, 10)]
    inst.free()


def test_a_sampled_delayed_fmu_continues_a_state_round_trip_as_the_block_does(fmus):
    """period, delay and quantization in the FMU: z_meas, w_meas after each doStep(t_k) are the block's samples at
    t_k, and a serialized state taken mid-run (a history in it) continues identically."""
    values = {"z.period": 0.003, "z.delay": 0.002, "w.quantization": 0.001, "w.delay": 0.0015}
    inputs = [(0.1 * k, 0.0, 0.0123 * k, 0.0) for k in range(12)]
    block, expected = SensorBlock.from_values(values), []
    for k, x in enumerate(inputs):
        expected.append(block.outputs(x, k * 1e-3))
        block.advance(x, k * 1e-3, 1e-3)
    inst = Instance(fmus["SensorFaultInjector"])
    inst.initialize(**{name.replace(".", "__"): v for name, v in values.items()})

    def steps(ks):
        got = []
        for k in ks:
            inst.set(**dict(zip(("z", "theta", "w", "q"), inputs[k])))
            inst.fmu.doStep(k * 1e-3, 1e-3)
            got.append(tuple(inst.get("z_meas", "theta_meas", "w_meas", "q_meas")))
        return got
    first = steps(range(6))
    state = inst.fmu.serializeFMUstate(inst.fmu.getFMUstate())
    assert _payload_memory(state)["history"][0] != []
    after = steps(range(6, 12))
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(state))
    assert steps(range(6, 12)) == after and first + after == expected
    inst.free()


def _payload_memory(serialized) -> dict:
    """The block memory in a serialized FMU state (shim_states.c: a 104-byte header, then JSON)."""
    return json.loads(bytes(serialized)[104:])["memory"]


def _noise_by_hand(n, std=0.01, seed=5):
    return [std * standard_normal(seed, 1, k) for k in range(n)]


def test_noise_is_the_same_bytes_in_a_c_host_fmpy_and_libcosim(fmus, tmp_path, c_host):
    """theta_meas of the FMU alone (its true inputs at 0) after each doStep: 0.01 n_k, n_k of seed 5, stream 1
    (theta), in a plain C host (tests/c_host/fmu_host.c), in fmpy's simulate_fmu and in DNV libcosim."""
    from fmpy import extract
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    fmu, steps = fmus["SensorFaultInjector"], 8
    expected = [0.01 * standard_normal(5, 1, k) for k in range(steps)]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    host = c_host
    cmds = ["instantiate", "s", "setb", vr["theta.noise.enabled"], 1, "set", vr["theta.noise.std"], 0.01,
            "seti", vr["theta.noise.seed"], 5, "init", 0] + ["step", 1, 0.001, "get", vr["theta_meas"]] * steps
    r = subprocess.run([str(host), extract(str(fmu), str(tmp_path / "x")), md.coSimulation.modelIdentifier, md.guid,
                        *map(str, cmds + ["free"])], env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert [float(p[3]) for p in (line.split() for line in r.stdout.splitlines()) if p[0] == "get"] == expected

    start = {"theta.noise.enabled": True, "theta.noise.std": 0.01, "theta.noise.seed": 5}
    res = simulate_fmu(str(fmu), stop_time=steps * 1e-3, step_size=1e-3, output=["theta_meas"], start_values=start)
    assert list(res["theta_meas"][1:]) == expected   # fmpy records after each doStep

    ex = CosimExecution.from_step_size(step_size=1_000_000)  # ns
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="sensors"))
    lvr = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
    ex.boolean_initial_value(i, lvr["theta.noise.enabled"], True)
    ex.real_initial_value(i, lvr["theta.noise.std"], 0.01)
    ex.integer_initial_value(i, lvr["theta.noise.seed"], 5)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    got = []
    for _ in range(steps):
        assert ex.step()
        got.append(obs.last_real_values(i, [lvr["theta_meas"]])[0])
    assert got == expected


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key,value,reason", [
    ("sensors.depth.bias.enabled", "true", "unknown key"),        # no such signal
    ("sensors.z.spike.enabled", "true", "unknown key"),           # no such fault
    ("sensors.theta.noise.std", "-0.001", "must be >= 0"),
    ("sensors.w.drift.rate", "nan", "NaN is not allowed"),
    ("sensors.q.noise.seed", "1.5", "expected an integer"),
    ("sensors.z.freeze.end", "1.0", "must be > freeze.onset"),    # end before onset (onset 2)
    ("sensors.z.period", "-0.02", "must be >= 0"),
    ("sensors.w.delay", "inf", "must be finite"),
    ("sensors.theta.quantization", "-1e-3", "must be >= 0"),
    ("sensors.q.measured", "2", "expected a boolean"),
])
def test_a_bad_sensor_key_is_one_line_naming_it(key, value, reason):
    with pytest.raises(ScenarioError) as e:
        load_scenario(FAULTS, [f"{key}={value}", "sensors.z.freeze.onset=2.0"])
    assert e.value.key == key and reason in e.value.reason


def test_a_bad_sensor_key_exits_2_with_one_line_and_writes_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(FAULTS), "--out", str(tmp_path / "r"),
                        "--engine", "monolithic", "--set", "sensors.theta.noise.std=-1.0"], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "sensors.theta.noise.std = -1.0" in r.stderr and not (tmp_path / "r").exists()


def test_a_nan_input_to_the_sensor_fmu_is_fmi2_error(fmus):
    from fmpy.fmi1 import FMICallException

    from supercav_cosim.cosim.status import FMI2_ERROR
    inst = Instance(fmus["SensorFaultInjector"])
    inst.initialize()
    with pytest.raises(FMICallException) as e:
        inst.set(theta=math.nan)
    assert e.value.status == FMI2_ERROR and any("input theta = nan" in m for m in inst.errors())
    inst.free()


# ---------------------------------------------------------------------------------------------
# The campaign's sweep
# ---------------------------------------------------------------------------------------------
def test_the_sensor_campaign_is_its_grid_then_its_sweep():
    c = load_campaign("sensor_grid")
    all_cases = cases(c)
    grid = len(c.grid["sensors.z.bias.offset"]) * len(c.grid["sensors.z.bias.onset"])
    sweep = c.sweep["sensors.theta.noise.std"]
    assert len(all_cases) == grid + len(sweep)
    assert all(case["sensors.theta.noise.enabled"] is False for case in all_cases[:grid])
    assert all_cases[grid:] == [{"sensors.z.bias.enabled": False, "sensors.theta.noise.std": v} for v in sweep]
    assert c.varied == ["sensors.z.bias.offset", "sensors.z.bias.onset", "sensors.theta.noise.enabled",
                        "sensors.theta.noise.std", "sensors.z.bias.enabled"]


def test_a_sweep_is_validated_like_a_grid(tmp_path):
    from supercav_cosim.campaigns.schema import CampaignError
    base = f'scenario = "{(ROOT / "scenarios" / "sensor_faults.toml").as_posix()}"\n'
    for body, key, reason in [
            ('[sweep]\n"sensors.theta.noise.std" = [-1.0]\n', "sweep.sensors.theta.noise.std", "must be >= 0"),
            ('[sweep]\n"sensors.theta.noise.std" = []\n', "sweep.sensors.theta.noise.std", "non-empty list"),
            ('[grid]\n"plant.sigma" = [0.03]\n[sweep]\n"plant.sigma" = [0.031]\n', "sweep.plant.sigma",
             "also in [grid]"),
            ('[sweep]\n"plant.sigma" = [0.031]\n[sweep.with]\n"plant.sigma" = 0.03\n', "sweep.with.plant.sigma",
             "also swept"),
            ('[sweep]\n"plant.sigma" = [0.031]\n[sweep.with]\n"sensors.z.spike.enabled" = true\n',
             "sweep.with.sensors.z.spike.enabled", "unknown key")]:
        (tmp_path / "c.toml").write_text(base + body, encoding="utf-8")
        with pytest.raises(CampaignError) as e:
            load_campaign(tmp_path / "c.toml")
        assert e.value.key == key and reason in e.value.reason, (body, str(e.value))
