"""Running a campaign's cases, locally or on Dask, each case written atomically as it finishes; resuming; then
the table ``cases.csv`` (:mod:`.table`)."""
from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Mapping

from ..runs.result_files import metrics_document, write_csvs, write_json
from ..runs.scenario_run import run_scenario
from .cases import case_id, cases, overrides
from .schema import CAMPAIGN_RECORD, Campaign, CampaignError
from .table import write_table


def run_case(campaign: Campaign, values: Mapping[str, Any], out: Path, engine: str, keep_trajectories: bool,
             fmu_dir: str | None, master: str = "c") -> str:
    """Run one case (every law) and write ``out/cases/<case>/`` (its metrics.json, with ``--keep-trajectories``
    its CSVs) atomically; return its id.  Runs in a worker."""
    cid = case_id(values)
    final = out / "cases" / cid
    if (final / "metrics.json").is_file():
        return cid
    tmp = Path(tempfile.mkdtemp(prefix=f".{cid}.{os.getpid()}.", dir=out / "cases"))
    try:
        laws = f"simulation.laws={json.dumps(list(campaign.laws))}"
        run = run_scenario(campaign.scenario, engine, overrides=overrides(campaign, values) + [laws], quiet=True,
                           fmu_dir=fmu_dir, source=campaign.scenario_source, master=master)
        if keep_trajectories:
            write_csvs(tmp, run)
        write_json(tmp / "metrics.json", {**metrics_document(run), "case": {"id": cid, "values": dict(values)}})
        os.replace(tmp, final)
        final.with_suffix(".error").unlink(missing_ok=True)  # an earlier attempt's error no longer stands
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, Exception):
            final.with_suffix(".error").write_text(f"{type(e).__name__}: {e}\n", encoding="utf-8")
        raise
    return cid


def _worker_case(args):
    campaign, values, out, engine, keep, fmu_dir, master = args
    return run_case(campaign, values, Path(out), engine, keep, fmu_dir, master)


def run_campaign(campaign: Campaign, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 engine: str = "cosim", keep_trajectories: bool = False, quiet: bool = True,
                 master: str = "c") -> tuple[int, int]:
    """Run every case not yet finished in ``out`` and write ``out/cases.csv``; return (finished, failed).
    ``master``: the co-simulation's stepping loop (:func:`~..loop.simulation.simulate`).  The summary is drawn
    from the table afterwards (:func:`~..reports.campaign_summary.summarise`).

    Raises
    ------
    CampaignError
        ``out`` holds another campaign.
    """
    from ..loop.catalog import BUILD_DIR
    from ..loop.fmus import build_fmus, fmus_are_current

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
    return len(all_cases) - failed, failed


def _progress(total: int, done: int, quiet: bool):
    from tqdm import tqdm
    bar = tqdm(total=total, initial=done, disable=quiet, unit="case", file=sys.stderr)

    def update(failed: int) -> None:
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)
    return update
