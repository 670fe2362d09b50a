"""The commands' transient quality in metrics.json and cases.csv (metrics.command_quality): total variation, time
at the magnitude limit and time at the rate limit, by hand and on limits_step_faults."""
import json
import math

import numpy as np
import pytest

from supercav_cosim.analysis.metrics import command_quality, law_metrics
from supercav_cosim.campaigns.table import _flatten
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import simulate
from supercav_cosim.runs.result_files import write_results
from supercav_cosim.runs.scenario_run import run_scenario

T = np.array([0.0, 1.0, 2.0, 2.5, 3.0])
U = np.array([0.0, 0.5, -0.5, -0.5, -0.5])   # held over [t_k, t_k+1); the last row repeats


def test_by_hand():
    q = command_quality(T, U, u_max=0.5, rate=1.0, t0=0.0, t1=3.0)
    # |0.5 - 0| + |-0.5 - 0.5| + 0 + 0 = 1.5 rad
    assert q["total_variation"] == 1.5
    # |u_k| >= 0.5 on the steps from t = 1 (1 s), 2 (0.5 s) and 2.5 (0.5 s): 2 s
    assert q["time_at_magnitude_limit"] == 2.0
    # |du| / h = 0.5, 1.0, 0, 0 against the rate 1.0: only the step from t = 1, 1 s
    assert q["time_at_rate_limit"] == 1.0


def test_a_window_takes_the_steps_inside_it_and_no_limit_is_never_reached():
    q = command_quality(T, U, u_max=0.5, rate=1.0, t0=1.0, t1=2.5)
    assert q == {"total_variation": 1.0, "time_at_magnitude_limit": 1.5, "time_at_rate_limit": 1.0}
    q = command_quality(T, U, u_max=math.inf, rate=math.inf, t0=0.0, t1=3.0)
    assert q["time_at_magnitude_limit"] == q["time_at_rate_limit"] == 0.0 and q["total_variation"] == 1.5


def test_limits_step_faults_ftc_constrained_without_its_prefilter_bangs_its_fin_in_the_first_seconds(tmp_path):
    """The issue's observation, measured on ftc_constrained as it was before its reference prefilter: over [0, 2] s
    the fin command moves at the 200 deg/s rate limit for a large part of the time; the numbers are in metrics.json
    and in a campaign's row (the prefilter's effect: tests/test_active.py)."""
    without = "controller.ftc_constrained.prefilter_bandwidth=inf"
    s = load_scenario("limits_step_faults", ["simulation.stop=3.0", "metrics.windows=[[0.0, 2.0]]",
                                             'simulation.laws=["ftc_constrained"]', without])
    m = law_metrics(simulate(s, "ftc_constrained", "monolithic"), s, "ftc_constrained")
    fin = m["commands"]["controller.delta_f_cmd"]
    first = next(w for w in fin["windows"] if w["window"] == [0.0, 2.0])
    assert first["time_at_rate_limit"] > 0.25 and first["total_variation"] > 4 * math.radians(25)
    assert first["time_at_magnitude_limit"] > 0.0
    row = _flatten(m)
    assert row["total_variation[0,2].controller.delta_f_cmd"] == first["total_variation"]
    assert row["time_at_rate_limit.controller.delta_c_cmd"] == m["commands"]["controller.delta_c_cmd"][
        "time_at_rate_limit"]
    folder = write_results(tmp_path, run_scenario(s.path, "monolithic", overrides=[
        "simulation.stop=3.0", 'simulation.laws=["ftc_constrained"]', without]))
    written = json.loads((folder / "metrics.json").read_text())["laws"]["ftc_constrained"]["commands"]
    assert written["controller.delta_f_cmd"]["total_variation"] == pytest.approx(fin["total_variation"], rel=1e-12)
