"""A misbehaving case costs that case only (supercav_cosim/campaigns/isolation.py): a case that raises is
``error``, one whose process dies is ``crashed`` (with the signal), one that runs past the campaign's
``time_limit`` is ``timed out``, each with its reason in cases.csv, and the other cases finish; a worker killed
with kill -9 loses its case only, and running the campaign again finishes it; on Dask each case runs in a child
process of the worker, bounded by the time limit."""
import csv
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from supercav_cosim.campaigns import isolation
from supercav_cosim.campaigns.cases import case_id, cases
from supercav_cosim.campaigns.runner import run_campaign
from supercav_cosim.campaigns.schema import DEFAULT_TIME_LIMIT, CampaignError, load_campaign
from supercav_cosim.campaigns.table import case_rows
from supercav_cosim.cosim.status import FMI2_ERROR, FmiCallError

#: plant.sigma of the cases the fake run_scenario makes misbehave; the others run for real
RAISES, SEGFAULTS, HANGS = 0.0291, 0.0292, 0.0293
GOOD = [0.029, 0.0294, 0.0295]
TINY = '''scenario = "limits_step_faults"
laws = ["ftc", "backstepping"]
time_limit = {limit}
[grid]
"simulation.stop" = {stops}
"plant.sigma" = {sigmas}
'''
fork_only = pytest.mark.skipif(multiprocessing.get_start_method() != "fork",
                               reason="the fake run_scenario reaches the pool's workers by fork")


def _campaign(tmp_path, limit=3, stops=(0.5,), sigmas=(SEGFAULTS, *GOOD, RAISES, HANGS)):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.format(limit=limit, stops=list(stops), sigmas=list(sigmas)), encoding="utf-8")
    return p


def _rows(out):
    with open(out / "cases.csv", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def _by_sigma(rows):
    """sigma -> (outcome, reason) of its rows (both laws' rows must agree)."""
    seen = {}
    for r in rows:
        seen.setdefault(float(r["plant.sigma"]), set()).add((r["outcome"], r.get("reason", "")))
    assert all(len(v) == 1 for v in seen.values()), seen
    return {k: next(iter(v)) for k, v in seen.items()}


@fork_only
def test_a_case_that_raises_segfaults_or_hangs_costs_that_case_only_and_a_resume_finishes_it(tmp_path, monkeypatch):
    real = isolation.run_scenario

    def misbehaving(scenario, engine, overrides, **kw):
        sigma = float(next(o for o in overrides if o.startswith("plant.sigma=")).partition("=")[2])
        if sigma == RAISES:
            raise FmiCallError("plant", "fmi2DoStep", FMI2_ERROR)  # does not survive a pickle: its reason must
        if sigma == SEGFAULTS:
            import ctypes
            import faulthandler
            faulthandler.disable()  # pytest's, inherited: no traceback dump for a crash the test makes
            ctypes.string_at(0)
        if sigma == HANGS:
            time.sleep(3600)
        return real(scenario, engine, overrides=overrides, **kw)

    monkeypatch.setattr(isolation, "run_scenario", misbehaving)
    c = load_campaign(_campaign(tmp_path))
    out = tmp_path / "out"
    t0 = time.monotonic()
    assert run_campaign(c, out, workers=2, engine="monolithic") == (3, 3)
    assert time.monotonic() - t0 < 3 + 25  # the hang was cut at 3 s (and not 3600)
    fields, rows = _rows(out)
    assert fields.index("reason") == fields.index("success") + 1
    got = _by_sigma(rows)
    assert got[RAISES] == ("error", "FmiCallError: plant: fmi2DoStep returned fmi2Error")
    assert got[SEGFAULTS] == ("crashed", "the process running the case died of SIGSEGV (exit code -11)")
    assert got[HANGS] == ("timed out", "it ran longer than the time limit of 3 s; its process was killed")
    assert all(got[s] == ("ok", "") for s in GOOD)  # the first case crashed its worker; the others still ran
    ids = {v["plant.sigma"]: case_id(v) for v in cases(c)}
    for s in GOOD:
        assert (out / "cases" / ids[s] / "metrics.json").is_file()
    record = json.loads((out / "cases" / f"{ids[HANGS]}.error").read_text(encoding="utf-8"))
    assert record == {"outcome": "timed out", "reason": got[HANGS][1]}
    assert not [p for p in (out / "cases").iterdir() if p.name.startswith(".")]  # nothing in flight left

    monkeypatch.undo()  # the same campaign again: the three failed cases run, the finished ones do not
    finished = {s: (out / "cases" / ids[s] / "metrics.json").stat().st_mtime_ns for s in GOOD}
    assert run_campaign(c, out, workers=2, engine="monolithic") == (6, 0)
    fields, rows = _rows(out)
    assert "reason" not in fields and {r["outcome"] for r in rows} == {"ok"}
    assert not list((out / "cases").glob("*.error"))
    assert {s: (out / "cases" / ids[s] / "metrics.json").stat().st_mtime_ns for s in GOOD} == finished


@pytest.mark.parametrize("value", ["0", "-1.0", "nan", "inf", '"10"', "true", "[3]"])
def test_a_bad_time_limit_names_file_key_and_value(tmp_path, value):
    p = tmp_path / "c.toml"
    p.write_text(f'scenario = "limits_step_faults"\ntime_limit = {value}\n', encoding="utf-8")
    with pytest.raises(CampaignError) as e:
        load_campaign(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: time_limit = ") and "positive finite number of seconds" in msg and "\n" not in msg


def test_the_time_limit_defaults_to_600_s_and_leaves_the_digest_of_a_file_without_it(tmp_path):
    shipped = load_campaign("limits_monte_carlo")
    assert shipped.time_limit == DEFAULT_TIME_LIMIT == 600.0
    without = _campaign(tmp_path, limit=2.5).read_text(encoding="utf-8").replace("time_limit = 2.5\n", "")
    (tmp_path / "a.toml").write_text(without, encoding="utf-8")
    (tmp_path / "b.toml").write_text(without.replace("laws", "time_limit = 2.5\nlaws"), encoding="utf-8")
    a, b = load_campaign(tmp_path / "a.toml"), load_campaign(tmp_path / "b.toml")
    assert (a.time_limit, b.time_limit) == (600.0, 2.5)
    import hashlib  # the digest is the file's text, as it was before the key existed
    assert a.digest == hashlib.sha256(without.encode()).hexdigest()[:16] != b.digest


def test_the_command_refuses_a_bad_time_limit_with_one_line(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.campaign", str(_campaign(tmp_path)), "--out", str(out),
                        "--time-limit", "-2", "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--time-limit = -2" in r.stderr
    assert not out.exists()


def test_rows_of_a_case_without_results_name_its_record_or_say_not_run(tmp_path):
    c = load_campaign(_campaign(tmp_path, sigmas=GOOD))
    (tmp_path / "cases").mkdir()
    first, second, third = cases(c)
    isolation.write_failure(tmp_path / "cases", case_id(first), "crashed", "the process\nrunning it died")
    (tmp_path / "cases" / f"{case_id(second)}.error").write_text("RuntimeError: older form\n", encoding="utf-8")
    got = [{(r["outcome"], r["reason"], r["success"]) for r in case_rows(c, tmp_path, v)} for v in cases(c)]
    assert got == [{("crashed", "the process running it died", False)}, {("error", "RuntimeError: older form", False)},
                   {("error", "not run", False)}]


def _workers_of(pid):
    """The pool's worker processes: the children of ``pid`` forked from it (the same command line)."""
    def cmdline(p):
        try:
            return Path(f"/proc/{p}/cmdline").read_bytes()
        except OSError:
            return None
    children = [int(c) for t in Path(f"/proc/{pid}/task").iterdir()
                for c in (t / "children").read_text().split()]
    return [c for c in children if cmdline(c) == cmdline(pid)]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc")
def test_a_worker_killed_with_sigkill_loses_its_case_only_and_running_again_finishes_it(tmp_path):
    p = _campaign(tmp_path, limit=120, stops=(4.0,), sigmas=[0.029 + 0.0001 * k for k in range(8)])
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "supercav_cosim.campaign", str(p), "--out", str(out), "--workers", "2",
           "--engine", "monolithic", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / "cases").glob("[!.]*/metrics.json")):
        time.sleep(0.02)
    workers = _workers_of(proc.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    _, rows = _rows(out)
    lost = _by_sigma([r for r in rows if r["outcome"] != "ok"])
    assert len(lost) <= 1 and set(lost.values()) <= {("crashed", "the process running the case died of SIGKILL "
                                                                 "(exit code -9)")}
    assert proc.returncode == (1 if lost else 0), err
    r = subprocess.run(cmd[:-1], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "8 cases finished, 0 failed" in r.stdout
    assert {x["outcome"] for x in _rows(out)[1]} == {"ok"}


def test_a_case_in_a_child_process_is_error_crashed_or_timed_out_and_the_child_serves_the_next_case(tmp_path):
    """run_in_child, as a Dask worker's thread runs it (here in this process): one child for the cases that finish
    or raise, a new one after a crash or a time-out."""
    import threading
    c = load_campaign(_campaign(tmp_path, stops=(0.5, 1000.0), sigmas=[0.029]))
    short, long = cases(c)
    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)

    def job(values):
        return (c, values, str(out), "monolithic", False, None, "c")

    def child():
        return isolation._CHILDREN[threading.get_ident()]

    bad = {**short, "plant.sigma": -1.0}  # past the campaign's checks: the run's own check raises
    outcome, reason = isolation.run_in_child(job(bad), 30)
    assert outcome == "error" and reason.startswith("ScenarioError: ") and "plant.sigma" in reason
    assert isolation.read_failure(out / "cases", case_id(bad)) == (outcome, reason)  # the child wrote it
    first = child().pid
    assert isolation.run_in_child(job(short), 30) is None and child().pid == first  # the same child, reused
    assert (out / "cases" / case_id(short) / "metrics.json").is_file()

    threading.Timer(1.5, lambda: os.kill(first, signal.SIGKILL)).start()
    assert isolation.run_in_child(job(long), 60) == ("crashed", "the process running the case died of SIGKILL "
                                                                "(exit code -9)")
    t0 = time.monotonic()
    assert isolation.run_in_child(job(long), 1.5) == ("timed out", "it ran longer than the time limit of 1.5 s; its "
                                                                   "process was killed")
    assert time.monotonic() - t0 < 1.5 + 5 and child().pid != first and child().poll() is not None
    assert not [p for p in (out / "cases").iterdir() if p.name.startswith(".")]


def test_on_dask_each_case_runs_in_a_child_and_one_past_the_time_limit_is_timed_out(tmp_path):
    distributed = pytest.importorskip("distributed")
    c = load_campaign(_campaign(tmp_path, limit=600, stops=(0.5, 1000.0), sigmas=[0.029, 0.030]))
    out = tmp_path / "dask"
    t0 = time.monotonic()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        result = run_campaign(c, out, scheduler=cluster.scheduler_address, engine="monolithic", time_limit=4)
    assert time.monotonic() - t0 < 90  # a 1000 s flight takes minutes
    assert result == (2, 2)
    fields, rows = _rows(out)
    assert fields.index("reason") == fields.index("success") + 1
    for r in rows:
        expected = (("ok", "") if r["simulation.stop"] == "0.5" else
                    ("timed out", "it ran longer than the time limit of 4 s; its process was killed"))
        assert (r["outcome"], r["reason"]) == expected
    deadline = time.monotonic() + 20  # the workers' children: those that timed out killed, the others ended
    while time.monotonic() < deadline and "supercav_cosim.campaigns.isolation" in _processes():
        time.sleep(0.2)
    assert "supercav_cosim.campaigns.isolation" not in _processes()


def _processes():
    return subprocess.run(["ps", "-eo", "args="], capture_output=True, text=True).stdout
