"""The fault-tolerance benchmark (docs/BENCHMARK.md): our own controller FMU through the map scores exactly as the
shipped law; a controller FMU that errs, gives NaN, segfaults or hangs costs the case it was in, locally and on
Dask; a wrong map is refused before anything runs; the cards' numbers by hand."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from supercav_cosim.analysis.scoring import CLASSES, card, suite_campaigns, wilson
from supercav_cosim.campaigns.cases import cases
from supercav_cosim.campaigns.runner import run_campaign
from supercav_cosim.campaigns.schema import load_campaign, toml_literal
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.reports.benchmark import score_fmu, score_shipped

SUCCESS = '[success]\n"max_abs_error.z" = { window = [12.0, 20.0], below = 0.05 }\n'


def _small_suite(folder: Path, laws: str) -> dict:
    """Two classes of one case each on limits_step_faults: a set point the FMU's own parameters do not hold (so the
    reference must come from the loop) and a locked fin."""
    folder.mkdir()
    (folder / "nominal.toml").write_text(
        f'scenario = "limits_step_faults"\nlaws = {laws}\n[grid]\n"faults.fin.effectiveness.enabled" = [false]\n'
        f'"reference.z" = [-2.0]\n{SUCCESS}')
    (folder / "locked.toml").write_text(
        f'scenario = "limits_step_faults"\nlaws = {laws}\n[grid]\n"faults.fin.stuck.enabled" = [true]\n'
        f'"faults.fin.stuck.hold" = [false]\n"faults.fin.stuck.angle" = [0.0873]\n"faults.fin.stuck.onset" = [6.0]\n'
        f'{SUCCESS}')
    return {"nominal": folder / "nominal.toml", "locked": folder / "locked.toml"}


def test_our_controller_fmu_through_the_map_scores_exactly_as_the_shipped_law(fmus, tmp_path, monkeypatch):
    """Its parameters those of ftc_active in limits_step_faults, its reference on its external-reference inputs
    (reference.kind = external): the loop's reference block, mapped z_d -> z_ref ... (a set point: the derivatives
    it also takes are 0)."""
    monkeypatch.chdir(tmp_path)
    build = tmp_path / "build"
    build.mkdir()
    for path in fmus.values():   # the co-simulation's FMUs where the campaign looks (./build)
        (build / Path(path).name).symlink_to(path)
    suite = _small_suite(tmp_path / "suite", '["ftc_active"]')
    shipped = score_shipped("quick", tmp_path / "shipped", 2, tmp_path / "docs", campaigns=suite)
    parameters = load_scenario("limits_step_faults").controller_parameters("ftc_active")
    parameters["reference.kind"] = 0   # external: the reference block's, on its inputs
    (tmp_path / "map.toml").write_text(
        '[fmus.map.controller]\nz_d = "z_ref"\ntheta_d = "theta_ref"\nw_d = "w_ref"\nq_d = "q_ref"\n[controller]\n'
        + "".join(f'"{k}" = {toml_literal(v)}\n' for k, v in parameters.items()))
    document = score_fmu(str(fmus["AdaptiveFTCController"]), str(tmp_path / "map.toml"), "quick",
                         tmp_path / "own", 2, campaigns=suite)   # beside the cards score_shipped wrote
    expected = shipped["ftc_active"]
    assert document["classes"]["nominal"]["successes"] == 1   # it held -2 m: the loop's reference, not its own -1 m
    for key in ("classes", "overall", "cases"):
        assert document[key] == expected[key], key
    assert document["controller"]["name"] == "AdaptiveFTCController"
    text = (tmp_path / "own" / "scorecard.md").read_text()
    assert "| class | AdaptiveFTCController | ftc | backstepping | ftc_constrained | ftc_active |" in text
    assert (tmp_path / "own" / "scorecard.png").stat().st_size > 1000
    assert json.loads((tmp_path / "own" / "scorecard.json").read_text())["scoring_version"] == "1"


def _misbehaving(tmp_path: Path, fmu: Path, time_limit: float) -> Path:
    """A campaign on a scenario that puts the C controller in the loop: one case per misbehaviour (mode 0-4 from
    0.3 s: none, fmi2Error, NaN commands, a segfault in doStep, a hang in doStep)."""
    (tmp_path / "c.toml").write_text(
        f'[simulation]\nstop = 1.0\n[fmus]\ncontroller = {json.dumps(str(fmu))}\n[fmus.map.controller]\n'
        'z = "depth"\ntheta = "pitch"\nq = "pitch_rate"\ndelta_f_cmd = "u_fin"\ndelta_c_cmd = "u_cav"\n'
        '[controller]\nu_fin0 = 0.0993\nu_cav0 = -0.0322\nfault_time = 0.3\n')
    (tmp_path / "misbehaving.toml").write_text(
        f'scenario = "c.toml"\ntime_limit = {time_limit}\n[grid]\n"controller.mode" = [0, 1, 2, 3, 4]\n')
    return tmp_path / "misbehaving.toml"


EXPECTED = {"0": ("ok", ""), "1": ("error", "mode 1: fmi2Error on purpose"),
            "2": ("error", "input delta_f_cmd = nan: not finite"), "3": ("crashed", "SIGSEGV"),
            "4": ("timed out", "time limit")}


def _outcomes(out: Path) -> dict:
    with open(out / "cases.csv", newline="") as f:
        return {r["controller.mode"]: (r["law"], r["outcome"], r["reason"]) for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def c_controller(tmp_path_factory):
    from foreign.build_controller import build_controller_fmu
    return build_controller_fmu(tmp_path_factory.mktemp("c"), 2)


def _check(out: Path, finished: int, failed: int) -> None:
    got = _outcomes(out)
    for mode, (outcome, says) in EXPECTED.items():
        law, o, reason = got[mode]
        assert law == "LinearDepthController" and o == outcome and says in reason, (mode, got[mode])
    assert (finished, failed) == (1, 4)
    assert (out / "cases" / next(c for c in (out / "cases").iterdir() if c.is_dir()).name / "metrics.json").is_file()


def test_a_misbehaving_controller_fmu_costs_the_case_it_was_in_locally(c_controller, tmp_path, monkeypatch, fmus):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    for path in fmus.values():
        (tmp_path / "build" / Path(path).name).symlink_to(path)
    campaign = load_campaign(_misbehaving(tmp_path, c_controller, 20.0))  # a loaded machine: 1 s flights
    assert campaign.runs == ("LinearDepthController",) and len(cases(campaign)) == 5
    finished, failed = run_campaign(campaign, tmp_path / "out", workers=2, engine="cosim")
    _check(tmp_path / "out", finished, failed)


def test_a_misbehaving_controller_fmu_costs_the_case_it_was_in_on_dask(c_controller, tmp_path, monkeypatch, fmus):
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    for path in fmus.values():
        (tmp_path / "build" / Path(path).name).symlink_to(path)
    campaign = load_campaign(_misbehaving(tmp_path, c_controller, 20.0))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        finished, failed = run_campaign(campaign, tmp_path / "out", scheduler=cl.scheduler_address, engine="cosim")
    _check(tmp_path / "out", finished, failed)


def test_score_refuses_a_wrong_map_in_one_line_before_anything_runs(c_controller, tmp_path):
    (tmp_path / "map.toml").write_text('[fmus.map.controller]\nz = "altitude"\ndelta_f_cmd = "u_fin"\n'
                                       'delta_c_cmd = "u_cav"\n')
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.score", str(c_controller), "--map",
                        str(tmp_path / "map.toml"), "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "fmus.map.controller.z = 'altitude'" in r.stderr
    assert "LinearDepthController has no variable 'altitude'" in r.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "build").exists()
    (tmp_path / "map.toml").write_text('[fmus.map.controller]\ndelta_f_cmd = "u_fin"\n[plant]\nsigma = 0.03\n')
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.score", str(c_controller), "--map",
                        str(tmp_path / "map.toml")], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "map.toml: plant = " in r.stderr and "unknown table" in r.stderr


def test_a_card_by_hand():
    """Three cases: one succeeded (max error 1 cm), one failed (9 cm), one crashed (no error): the rate 1/3 with
    its Wilson interval, worst 0.09 and median 0.05 m over the two that ran, one failed to run."""
    rows = [{"success": "true", "outcome": "ok", "max_abs_error[12,20].z": "0.01", "iae.z": "2.0",
             "total_variation.controller.delta_f_cmd": "1.0"},
            {"success": "false", "outcome": "ok", "max_abs_error[12,20].z": "0.09", "iae.z": "4.0",
             "total_variation.controller.delta_f_cmd": "3.0"},
            {"success": "false", "outcome": "crashed", "reason": "the process running the case died of SIGSEGV"}]
    c = card(rows)
    assert (c["cases"], c["successes"], c["success_rate"]) == (3, 1, 1 / 3)
    assert c["wilson"] == list(wilson(1, 3))
    # Wilson: p = 1/3, z = 1.96: centre (1/3 + 0.6402) / 2.2805 = 0.4269, half 0.3654 -> [0.0615, 0.7923]
    assert c["wilson"][0] == pytest.approx(0.0615, abs=1e-4) and c["wilson"][1] == pytest.approx(0.7923, abs=1e-4)
    assert c["worst_error"] == 0.09 and c["median_error"] == pytest.approx(0.05, abs=1e-15) and c["median_iae"] == 3.0
    assert c["effort"]["fin"]["total_variation"] == 2.0 and c["effort"]["cavitator"]["total_variation"] is None
    assert c["failed"] == {"error": 0, "crashed": 1, "timed out": 0} and c["divergences"] == 0


def test_the_suites_are_the_classes_on_one_base_scenario_and_quick_is_a_few_cases():
    for suite in ("quick", "full"):
        campaigns = suite_campaigns(suite)
        assert list(campaigns) == list(CLASSES)
        loaded = [load_campaign(p) for p in campaigns.values()]
        assert {c.scenario_source for c in loaded} == {"limits_step_faults"}
        assert all(c.success == loaded[0].success for c in loaded)
        n = sum(len(cases(c)) for c in loaded)
        assert n == (27 if suite == "quick" else 205)
