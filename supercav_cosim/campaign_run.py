"""Running a campaign's cases, locally or on Dask, each case written atomically as it finishes; resuming;
the table ``cases.csv`` of their metrics."""
from __future__ import annotations

import csv
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Mapping

from .campaign_cases import case_id, cases, overrides
from .campaign_schema import CAMPAIGN_RECORD, Campaign, CampaignError
from .campaign_summary import summarise
from .scenario import SIGNALS


def run_case(campaign: Campaign, values: Mapping[str, Any], out: Path, engine: str, keep_trajectories: bool,
             fmu_dir: str | None, master: str = "c") -> str:
    """Run one case (every law) into ``out/cases/<case>/``, atomically; return its id.  Runs in a worker."""
    from .run import run_scenario

    cid = case_id(values)
    final = out / "cases" / cid
    if (final / "metrics.json").is_file():
        return cid
    tmp = Path(tempfile.mkdtemp(prefix=f".{cid}.{os.getpid()}.", dir=out / "cases"))
    try:
        laws = f"simulation.laws={json.dumps(list(campaign.laws))}"
        folder = run_scenario(campaign.scenario, tmp, engine, overrides=overrides(campaign, values) + [laws],
                              quiet=True, fmu_dir=fmu_dir, source=campaign.scenario_source, master=master,
                              csv=keep_trajectories)
        metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
        metrics["case"] = {"id": cid, "values": dict(values)}
        for f in folder.iterdir():
            if f.suffix == ".csv" and keep_trajectories:
                os.replace(f, tmp / f.name)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        shutil.rmtree(folder)
        os.replace(tmp, final)
        final.with_suffix(".error").unlink(missing_ok=True)  # an earlier attempt's error no longer stands
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, Exception):
            final.with_suffix(".error").write_text(f"{type(e).__name__}: {e}\n", encoding="utf-8")
        raise
    return cid


def _flatten(law_metrics: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"fault_onset": law_metrics.get("fault_onset")}
    for fault, onset in (law_metrics.get("fault_onsets") or {}).items():  # fault_onset.faults.fin.bias: each fault's
        row[f"fault_onset.{fault}"] = onset
    for key in ("final_error", "iae", "recovery_time", "peak_deflection"):
        for s, v in (law_metrics.get(key) or {}).items():
            row[f"{key}.{s}"] = v
    for s, v in law_metrics.get("max_abs_error_run", {}).items():  # max_abs_error.z: the whole run
        row[f"max_abs_error.{s}"] = v
    for column, quality in (law_metrics.get("commands") or {}).items():  # total_variation[0,2].controller.delta_f_cmd
        for w in [None] + quality["windows"]:
            q, where = (quality, "") if w is None else (w, f"[{w['window'][0]:g},{w['window'][1]:g}]")
            for key in ("total_variation", "time_at_rate_limit", "time_at_magnitude_limit"):
                row[f"{key}{where}.{column}"] = q[key]
    for w in law_metrics.get("max_abs_error", []):
        for s in SIGNALS:
            row[f"max_abs_error[{w['window'][0]:g},{w['window'][1]:g}].{s}"] = w.get(s)
    locks = law_metrics.get("locks") or {}
    if "false_isolations" in locks:  # lock.fin.isolation_time ...; feasible: level flight holdable through every lock
        row["false_isolations"] = locks["false_isolations"]
        row["feasible"] = all(v["feasible"] for k, v in locks.items() if k != "false_isolations")
        row["trim_exists"] = all(v["trim_exists"] for k, v in locks.items() if k != "false_isolations")
        for actuator, lock in locks.items():
            if actuator != "false_isolations":
                for key, v in lock.items():
                    row[f"lock.{actuator}.{key}"] = v
    return row


def case_rows(campaign: Campaign, out: Path, values: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The cases.csv rows of one case (a row per law), from its files."""
    cid = case_id(values)
    base = {"case": cid, **{k: values.get(k) for k in campaign.varied}}  # a sweep case sets one key
    metrics_file = out / "cases" / cid / "metrics.json"
    if not metrics_file.is_file():
        return [{**base, "law": law, "outcome": "error", "success": False} for law in campaign.laws]
    m = json.loads(metrics_file.read_text(encoding="utf-8"))
    rows = []
    for law in campaign.laws:
        lm = m["laws"][law]
        flat = _flatten(lm)
        ok = lm["outcome"] == "ok" and all(b.holds(flat.get(b.column)) for b in campaign.success)
        rows.append({**base, "law": law, "outcome": lm["outcome"], "success": ok, **flat})
    return rows


def write_table(campaign: Campaign, out: Path, all_cases: list[dict[str, Any]]) -> Path:
    """DIR/cases.csv from the case folders, written atomically."""
    rows = [r for values in all_cases for r in case_rows(campaign, out, values)]
    fields = ["case", "law", *campaign.varied, "outcome", "success"]
    for r in rows:
        fields += [k for k in r if k not in fields]
    partial = out / ".cases.csv.tmp"
    with open(partial, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields, restval="")
        w.writeheader()
        w.writerows({k: ("" if v is None else str(v).lower() if isinstance(v, bool) else v) for k, v in r.items()}
                    for r in rows)
    os.replace(partial, out / "cases.csv")
    return out / "cases.csv"


def _worker_case(args):
    campaign, values, out, engine, keep, fmu_dir, master = args
    return run_case(campaign, values, Path(out), engine, keep, fmu_dir, master)


def run_campaign(campaign: Campaign, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 engine: str = "cosim", keep_trajectories: bool = False, quiet: bool = True,
                 master: str = "c") -> tuple[int, int]:
    """Run every case not yet finished in ``out``; return (finished, failed).  ``master``: the co-simulation's
    stepping loop (:func:`~.loop.simulate`).

    Raises
    ------
    CampaignError
        ``out`` holds another campaign.
    """
    from .loop_fmus import build_fmus, fmus_are_current
    from .project import BUILD_DIR

    out = Path(out)
    record = out / CAMPAIGN_RECORD
    if record.is_file():
        held = json.loads(record.read_text(encoding="utf-8"))
        if held.get("digest") != campaign.digest:
            raise CampaignError(str(campaign.path), "--out", str(out),
                                f"the folder holds another campaign ({held.get('campaign')}); use another folder")
    (out / "cases").mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps({"campaign": campaign.source, "digest": campaign.digest}) + "\n", encoding="utf-8")
    for leftover in (out / "cases").glob(".*"):  # cases in flight when a run was killed
        shutil.rmtree(leftover, ignore_errors=True)
    all_cases = cases(campaign)
    todo = [v for v in all_cases if not (out / "cases" / case_id(v) / "metrics.json").is_file()]
    fmu_dir = None
    if engine == "cosim":
        fmu_dir = str(BUILD_DIR)
        if not fmus_are_current(fmu_dir):
            build_fmus(fmu_dir)
    jobs = [(campaign, v, str(out), engine, keep_trajectories, fmu_dir, master) for v in todo]
    failed = 0
    progress = _progress(len(all_cases), len(all_cases) - len(todo), quiet)
    try:
        if scheduler:
            from dask.distributed import Client, as_completed
            with Client(scheduler) as client:
                futures = client.map(_worker_case, jobs, pure=False)
                for fut in as_completed(futures):
                    failed += fut.status != "finished"
                    progress(failed)
        else:
            from concurrent.futures import ProcessPoolExecutor
            from concurrent.futures import as_completed as done
            with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
                for fut in done([pool.submit(_worker_case, j) for j in jobs]):
                    failed += fut.exception() is not None
                    progress(failed)
    finally:
        write_table(campaign, out, all_cases)
    summarise(out, campaign)
    return len(all_cases) - failed, failed


def _progress(total: int, done: int, quiet: bool):
    from tqdm import tqdm
    bar = tqdm(total=total, initial=done, disable=quiet, unit="case", file=sys.stderr)

    def update(failed: int) -> None:
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)
    return update
