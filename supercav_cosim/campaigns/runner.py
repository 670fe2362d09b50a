"""Running a campaign's cases, locally (a pebble process pool) or on Dask (each case in a child process of the
worker), each case written atomically as it finishes (:mod:`.isolation`); resuming; then the table ``cases.csv``
(:mod:`.table`).

A case that raises, crashes the process running it (an FMU's segfault, a kill -9) or runs past the campaign's
time limit costs that case only: it is recorded ``error``, ``crashed`` or ``timed out`` with its reason
(:mod:`.isolation`), a pool's dead or killed worker is replaced, and the other cases go on.  Running the
campaign again runs every case without a metrics.json, failed ones included.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from .cases import case_id, cases
from .isolation import (
    Failure,
    crash_reason,
    discard_partial,
    error_reason,
    one_line,
    run_case,
    run_in_child,
    timeout_reason,
    write_failure,
)
from .schema import CAMPAIGN_RECORD, Campaign, CampaignError
from .table import write_table

__all__ = ["run_campaign", "run_case"]


def run_campaign(campaign: Campaign, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 engine: str = "cosim", keep_trajectories: bool = False, quiet: bool = True,
                 master: str = "c", time_limit: float | None = None) -> tuple[int, int]:
    """Run every case not yet finished in ``out`` and write ``out/cases.csv``; return (finished, failed).
    ``master``: the co-simulation's stepping loop (:func:`~..loop.simulation.simulate`); ``time_limit``: the
    seconds a case may run (default the campaign's ``time_limit``).  The summary is drawn from the table
    afterwards (:func:`~..reports.campaign_summary.summarise`).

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
    for leftover in (out / "cases").glob(".*"):  # cases in flight when a run was killed, partial records
        if leftover.is_dir():
            shutil.rmtree(leftover, ignore_errors=True)
        else:
            leftover.unlink(missing_ok=True)
    all_cases = cases(campaign)
    todo = [v for v in all_cases if not (out / "cases" / case_id(v) / "metrics.json").is_file()]
    fmu_dir = None
    if engine == "cosim":
        fmu_dir = str(BUILD_DIR)
        if not fmus_are_current(fmu_dir):
            build_fmus(fmu_dir)
    jobs = {case_id(v): (campaign, v, str(out), engine, keep_trajectories, fmu_dir, master) for v in todo}
    limit = campaign.time_limit if time_limit is None else time_limit
    tally = _Tally(out / "cases", len(all_cases), len(all_cases) - len(todo), quiet)
    try:
        if jobs and scheduler:
            _on_dask(scheduler, jobs, limit, tally)
        elif jobs:
            _on_pool(workers or os.cpu_count() or 1, jobs, limit, tally)
    finally:
        tally.close()
        write_table(campaign, out, all_cases)
    return len(all_cases) - tally.failed, tally.failed


def _pool_case(job: tuple) -> Failure | None:
    """A pool worker's task: run one case; None when it is written, ("error", reason) when it raised (its
    record written by :func:`run_case`)."""
    try:
        run_case(*job)
    except Exception as e:
        return "error", error_reason(e)
    return None


def _on_pool(workers: int, jobs: dict[str, tuple], limit: float, tally: _Tally) -> None:
    """The cases on a local pebble pool of ``workers`` processes: a case past ``limit`` seconds has its worker
    killed, a worker that dies loses its case only, and the pool starts another in its place."""
    from concurrent.futures import TimeoutError as FutureTimeout
    from concurrent.futures import as_completed

    from pebble import ProcessExpired, ProcessPool

    pool = ProcessPool(max_workers=min(workers, len(jobs)))
    try:
        futures = {pool.schedule(_pool_case, args=(job,), timeout=limit): cid for cid, job in jobs.items()}
        for fut in as_completed(futures):
            try:
                failure = fut.result()
            except FutureTimeout:
                failure = "timed out", timeout_reason(limit)
            except ProcessExpired as e:
                failure = "crashed", crash_reason(e.exitcode)
            except Exception as e:
                failure = "error", error_reason(e)
            tally.settle(futures[fut], failure)
        pool.close()
    except BaseException:  # Ctrl-C: the workers are stopped, what they were writing removed; their cases not run
        pool.stop()
        pool.join()
        for cid in jobs:
            discard_partial(tally.cases_dir, cid)
        raise
    pool.join()


def _on_dask(scheduler: str, jobs: dict[str, tuple], limit: float, tally: _Tally) -> None:
    """The cases on a Dask cluster, each in a child process of the worker (:func:`~.isolation.run_in_child`):
    the workers are daemonic and cannot have a pool's children."""
    from dask.distributed import Client, as_completed

    with Client(scheduler) as client:
        futures = client.map(run_in_child, list(jobs.values()), [limit] * len(jobs), pure=False)
        cids = {fut.key: cid for fut, cid in zip(futures, jobs)}
        for fut in as_completed(futures):
            if fut.status == "finished":
                failure = fut.result()
            elif fut.status != "error":  # cancelled: the cluster went away
                failure = "error", f"its Dask task was {fut.status}"
            else:  # the task itself failed: its workers died (KilledWorker), or the job could not reach one
                e = fut.exception()
                failure = (("crashed", f"the Dask workers running the case died: {one_line(str(e))}")
                           if type(e).__name__ == "KilledWorker" else ("error", error_reason(e)))
            tally.settle(cids[fut.key], failure)


class _Tally:
    """Failures recorded and counted as cases come back, and the progress bar."""

    def __init__(self, cases_dir: Path, total: int, done: int, quiet: bool):
        from tqdm import tqdm
        self.cases_dir, self.quiet, self.failed = cases_dir, quiet, 0
        self.bar = tqdm(total=total, initial=done, disable=quiet, unit="case", file=sys.stderr)

    def settle(self, cid: str, failure: Failure | None) -> None:
        """Case ``cid`` came back: finished (None) or not (outcome, reason), its record written here (a process
        that crashed or was killed could not write it)."""
        if failure is not None and not (self.cases_dir / cid / "metrics.json").is_file():
            write_failure(self.cases_dir, cid, *failure)
            discard_partial(self.cases_dir, cid)
            self.failed += 1
            if not self.quiet:
                self.bar.write(f"{failure[0]}: case {cid}: {failure[1]}", file=sys.stderr)
        self.bar.set_postfix(failed=self.failed, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()
