"""Fault campaigns (supercav_cosim/campaign.py): validation, a small grid on two local workers, a case equal to
`run --set`, resume after SIGKILL, and the same table from Dask (a LocalCluster, and a scheduler with two
workers started here on 127.0.0.1)."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from paths import ROOT

from supercav_cosim.campaigns.cases import case_id, cases
from supercav_cosim.campaigns.runner import run_campaign
from supercav_cosim.campaigns.schema import CampaignError, load_campaign
from supercav_cosim.reports.campaign_summary import wilson

BASE = ROOT / "scenarios" / "paper_step_faults.toml"
SMALL = f'''description = "a small grid"
scenario = "{BASE}"
laws = ["ftc", "backstepping"]
[grid]
"simulation.stop" = [1.5]
"faults.fin.effectiveness.offset" = [0.6, 1.0]
"faults.fin.effectiveness.onset" = [0.5, 1.0]
[success]
"max_abs_error.z" = {{ window = [1.0, 1.5], below = 0.05 }}
'''


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _table(path):
    with open(path, encoding="utf-8") as f:
        return sorted(csv.DictReader(f), key=lambda r: (r["case"], r["law"]))


@pytest.mark.parametrize("change,key,reason", [
    ('laws = ["pid"]', "laws", "expected a list of distinct names"),
    ('[grid]\n"plant.speed" = [1.0]', "grid.plant.speed", "unknown key"),
    ('[grid]\n"plant.sigma" = []', "grid.plant.sigma", "non-empty list"),
    ('[grid]\n"plant.sigma" = [-1.0]', "grid.plant.sigma", "must be >="),
    ('[random]\nsamples = 0\n"plant.sigma" = { uniform = [0.02, 0.03] }', "random.samples", ">= 1"),
    ('[random]\n"plant.sigma" = { triangular = [0.02, 0.03] }', "random.plant.sigma", "expected one of"),
    ('[random]\n"plant.sigma" = { uniform = [0.03, 0.02] }', "random.plant.sigma.uniform", "low <= high"),
    ('[random]\n"plant.sigma" = { normal = [0.03, nan] }', "random.plant.sigma.normal", "finite"),
    ('[random]\n"sensors.z.noise.seed" = { integers = [1, 2.5] }', "random.sensors.z.noise.seed.integers",
     "two integers"),
    ('[random]\n"sensors.z.noise.seed" = { integers = [9, 2] }', "random.sensors.z.noise.seed.integers", "low <= high"),
    ('[random]\n"sensors.z.noise.seed" = { integers = [-5, 2] }', "random.sensors.z.noise.seed", "must be >="),
    ('[success]\n"max_abs_error.depth" = { below = 0.05 }', "success.max_abs_error.depth", "signal"),
    ('[success]\n"max_abs_error.z" = { window = [5.0, 1.0], below = 0.05 }', "success.max_abs_error.z.window",
     "t0 < t1"),
    ('grids = 1', "grids", "unknown key"),
])
def test_a_bad_campaign_file_names_file_key_and_value(tmp_path, change, key, reason):
    p = _write(tmp_path, f'scenario = "{BASE}"\n{change}\n')
    with pytest.raises(CampaignError) as e:
        load_campaign(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and key in msg and reason in msg and "\n" not in msg


def test_the_cli_refuses_a_bad_file_with_one_line_and_writes_nothing(tmp_path):
    p = _write(tmp_path, f'scenario = "{BASE}"\n[grid]\n"plant.sigma" = [-1.0]\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.campaign", str(p), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "grid.plant.sigma" in r.stderr
    assert not out.exists()


def test_cases_are_the_grid_product_times_reproducible_draws(tmp_path):
    p = _write(tmp_path, SMALL + '[random]\nsamples = 3\nseed = 7\n"plant.sigma" = { uniform = [0.029, 0.031] }\n'
                         '"faults.fin.stuck.enabled" = { choice = [true, false] }\n')
    c = load_campaign(p)
    a, b = cases(c), cases(load_campaign(p))
    assert len(a) == 1 * 2 * 2 * 3 and a == b
    assert all(0.029 <= v["plant.sigma"] <= 0.031 for v in a)
    assert len({case_id(v) for v in a}) == len(a)


def test_integers_draw_seeds_from_both_ends_included(tmp_path):
    p = _write(tmp_path, SMALL + '[random]\nsamples = 200\nseed = 3\n"sensors.z.noise.seed" = { integers = [5, 7] }\n')
    drawn = [v["sensors.z.noise.seed"] for v in cases(load_campaign(p))]
    assert set(drawn) == {5, 6, 7} and all(isinstance(v, int) for v in drawn)


def test_wilson_interval_by_hand():
    # 8 of 10: p = 0.8, z = 1.96: centre = (0.8 + 0.19208) / 1.38416 = 0.71673, half-width 0.22694
    lo, hi = wilson(8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)


def test_a_small_grid_on_two_workers_and_one_case_equals_run_set(tmp_path):
    p = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.campaign", str(p), "--out", str(out), "--workers", "2",
                        "--engine", "monolithic", "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = _table(out / "cases.csv")
    assert len(rows) == 8 and {r["law"] for r in rows} == {"ftc", "backstepping"}
    assert {r["outcome"] for r in rows} <= {"ok", "diverged"} and any(r["outcome"] == "ok" for r in rows)
    assert all(r["success"] == "false" for r in rows if r["outcome"] == "diverged")
    assert (out / "summary.md").is_file() and (out / "heatmap.png").is_file()
    # one case against run --set with the same values (and the success window the campaign adds)
    c = load_campaign(p)
    values = cases(c)[1]
    sets = [a for kv in [f"{k}={v}" for k, v in values.items()] + ["metrics.windows=[[1.0, 1.5]]"]
            for a in ("--set", kv)]
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(BASE), "--out", str(tmp_path / "run"),
                        "--engine", "monolithic", "--quiet", *sets], capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 3), r.stderr  # 3: this case's vehicle leaves the envelope, a result too
    ran = json.loads((tmp_path / "run" / "paper_step_faults" / "metrics.json").read_text())
    case = json.loads((out / "cases" / case_id(values) / "metrics.json").read_text())
    assert ran["laws"] == case["laws"]


def _finished_cases(out):
    """metrics.json of each finished case: cases/<id>/; pathlib's glob also matches the hidden folders
    (.<id>.<pid>.*) of cases in flight, whose metrics.json exists just before the rename that finishes them."""
    folder = out / "cases"
    return {f.parent.name: f.stat().st_mtime_ns for f in folder.glob("*/metrics.json")
            if not f.parent.name.startswith(".")} if folder.is_dir() else {}


def test_resume_after_sigkill_loses_only_the_cases_in_flight_and_runs_none_twice(tmp_path):
    p = _write(tmp_path, SMALL.replace('"simulation.stop" = [1.5]', '"simulation.stop" = [1.5, 1.6]'))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "supercav_cosim.campaign", str(p), "--out", str(out), "--workers", "1",
           "--engine", "monolithic", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if len(_finished_cases(out)) >= 2:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its worker
    proc.wait()
    finished = _finished_cases(out)
    assert 2 <= len(finished) < 8
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    after = _finished_cases(out)
    assert len(after) == 8 and all(after[k] == v for k, v in finished.items())  # not run again, not rewritten
    assert len(_table(out / "cases.csv")) == 16
    assert not [d for d in (out / "cases").iterdir() if d.name.startswith(".")]


def test_another_campaign_in_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    a = load_campaign(_write(tmp_path, SMALL.replace("[0.6, 1.0]", "[1.0]").replace("[0.5, 1.0]", "[1.0]"), "a.toml"))
    run_campaign(a, out, workers=1, engine="monolithic")
    b = load_campaign(_write(tmp_path, SMALL, "b.toml"))
    with pytest.raises(CampaignError) as e:
        run_campaign(b, out, workers=1, engine="monolithic")
    assert "another campaign" in str(e.value)


def test_the_cosim_engine_runs_a_case(tmp_path, fmus):
    p = _write(tmp_path, SMALL.replace("[0.6, 1.0]", "[0.6]").replace("[0.5, 1.0]", "[0.5]"))
    out = tmp_path / "out"
    assert run_campaign(load_campaign(p), out, workers=1, engine="cosim") == (1, 0)
    mono = tmp_path / "mono"
    run_campaign(load_campaign(p), mono, workers=1, engine="monolithic")
    assert _table(out / "cases.csv") == _table(mono / "cases.csv")  # Gauss-Seidel equals the monolithic engine


def test_the_same_table_from_a_dask_local_cluster_and_from_a_scheduler_with_two_workers(tmp_path):
    distributed = pytest.importorskip("distributed")
    p = _write(tmp_path, SMALL)
    c = load_campaign(p)
    run_campaign(c, tmp_path / "local", workers=2, engine="monolithic")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_campaign(c, tmp_path / "dask", scheduler=cluster.scheduler_address, engine="monolithic")
    assert _table(tmp_path / "dask" / "cases.csv") == _table(tmp_path / "local" / "cases.csv")

    # the scheduler picks its own port and writes it to a file that the workers and the client read
    scheduler_file = tmp_path / "scheduler.json"
    bin_dir = Path(sys.executable).parent
    dask = str(bin_dir / "dask") if (bin_dir / "dask").exists() else "dask"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(scheduler_file)], **quiet)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        procs += [subprocess.Popen([dask, "worker", "--scheduler-file", str(scheduler_file), "--nworkers", "1",
                                    "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], **quiet)
                  for _ in range(2)]
        client = distributed.Client(scheduler_file=str(scheduler_file), timeout=60)
        address = client.scheduler.address
        assert address.startswith("tcp://127.0.0.1:")
        client.wait_for_workers(2, timeout=60)
        client.close()
        r = subprocess.run([sys.executable, "-m", "supercav_cosim.campaign", str(p), "--out", str(tmp_path / "cluster"),
                            "--scheduler", address, "--engine", "monolithic", "--quiet"], capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert _table(tmp_path / "cluster" / "cases.csv") == _table(tmp_path / "local" / "cases.csv")
    assert not any(math.isnan(float(r["iae.z"])) for r in _table(tmp_path / "cluster" / "cases.csv"))


def test_the_shipped_campaigns_load_with_the_issue_s_sizes():
    grid = load_campaign(ROOT / "scenarios" / "campaigns" / "fault_grid.toml")
    assert len(cases(grid)) == 8 * 14 and grid.grid["faults.fin.effectiveness.offset"][0] == 0.3
    mc = load_campaign(ROOT / "scenarios" / "campaigns" / "monte_carlo.toml")
    assert len(cases(mc)) == 200 and mc.seed == 1


def test_run_plot_writes_the_scenario_figure(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.run", str(BASE), "--out", str(tmp_path), "--engine",
                        "monolithic", "--plot", "--quiet", "--set", "simulation.stop=1.0"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    png = tmp_path / "paper_step_faults" / "paper_step_faults.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000


def test_a_bound_without_window_is_on_the_whole_run(tmp_path):
    """cases.csv's max_abs_error.z is max |e_z| over the whole run (metrics.json max_abs_error_run); a success
    bound without a window is judged on it."""
    p = _write(tmp_path, SMALL.replace("[0.6, 1.0]", "[1.0]").replace("[0.5, 1.0]", "[1.0]").replace(
        '"max_abs_error.z" = { window = [1.0, 1.5], below = 0.05 }', '"max_abs_error.z" = { below = 1.5 }'))
    out = tmp_path / "out"
    run_campaign(load_campaign(p), out, workers=1, engine="monolithic")
    rows = _table(out / "cases.csv")
    m = json.loads(next((out / "cases").glob("*/metrics.json")).read_text())
    for r in rows:
        whole = m["laws"][r["law"]]["max_abs_error_run"]["z"]
        assert float(r["max_abs_error.z"]) == whole and 1.0 <= whole < 1.5  # the step of 1 m, plus overshoot
        assert r["success"] == "true"


def test_a_case_that_succeeds_on_resume_drops_its_earlier_error_file(tmp_path):
    """A failed case leaves cases/<id>.error; when a resumed run finishes it, the file must not stay behind
    to contradict its metrics.json."""
    p = _write(tmp_path, SMALL.replace("[0.6, 1.0]", "[1.0]").replace("[0.5, 1.0]", "[1.0]"))
    c = load_campaign(p)
    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)
    (cid,) = [case_id(v) for v in cases(c)]
    stale = out / "cases" / f"{cid}.error"
    stale.write_text("RuntimeError: an earlier attempt\n", encoding="utf-8")  # as run_case writes it
    assert run_campaign(c, out, workers=1, engine="monolithic") == (1, 0)
    assert (out / "cases" / cid / "metrics.json").is_file()
    assert not stale.exists()


SHIPPED_RESULTS = sorted(p.parent for p in (ROOT / "docs" / "campaigns").glob("*/cases.csv"))


@pytest.mark.parametrize("shipped", SHIPPED_RESULTS, ids=lambda p: p.name)
def test_each_shipped_summary_is_the_one_its_cases_give(shipped, tmp_path):
    """docs/campaigns/<name>/summary.md is what `--summary` writes from the cases.csv beside it, so a change to the
    summary's code or templates is not left out of the curated results (lock_in_place's once kept an older
    wording of its feasibility reading)."""
    from supercav_cosim.reports.campaign_summary import summarise
    (tmp_path / "cases.csv").write_bytes((shipped / "cases.csv").read_bytes())
    written = summarise(tmp_path, load_campaign(ROOT / "scenarios" / "campaigns" / f"{shipped.name}.toml"))
    assert written.read_text(encoding="utf-8") == (shipped / "summary.md").read_text(encoding="utf-8")
