"""One case of a campaign: its run (:func:`run_case`, written atomically), the record a case leaves when it
fails, and its run in a child process of its own (:func:`run_in_child`, for Dask's workers), so that a case that
crashes its process or hangs costs that case and no other.

A case that did not finish has a record ``cases/<case>.error`` beside its would-be folder, one JSON object
``{"outcome": ..., "reason": ...}`` (written atomically): the outcome is ``error`` (the case raised: an FMU's
fmi2Error as a CosimError, a NaN, ...; the reason ``Type: message``), ``crashed`` (the process running it died:
``the process running the case died of SIGSEGV (exit code -11)``) or ``timed out`` (it ran longer than the
campaign's ``time_limit``: ``it ran longer than the time limit of 600 s; its process was killed``); the reason
is one line.  A case that raised writes its own record; the process that ran a crashed or timed-out case could
not, so the campaign's process writes those.  A later run of the case that finishes removes the record.

Dask's workers are daemonic processes, which may not start multiprocessing children; there each worker thread
runs its cases in a child ``python -m supercav_cosim.campaigns.isolation`` (:func:`main`), reused from case to
case as a pool's worker is (its start, about 0.7 s of imports, paid once), replaced after a crash or a time-out.
"""
from __future__ import annotations

import json
import os
import pickle
import select
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from ..runs.result_files import metrics_document, write_csvs, write_json
from ..runs.scenario_run import run_scenario
from .cases import case_id, overrides
from .schema import Campaign

#: the outcomes of a case that did not finish
FAILURES = ("error", "crashed", "timed out")
#: the longest reason kept, in characters
REASON_CHARS = 400

Failure = tuple[str, str]  # (outcome, reason)


def failure_file(cases_dir: Path, cid: str) -> Path:
    """The record of case ``cid`` that did not finish: ``cases/<case>.error``."""
    return cases_dir / f"{cid}.error"


def write_failure(cases_dir: Path, cid: str, outcome: str, reason: str) -> None:
    """Record (atomically) that case ``cid`` did not finish: its outcome (:data:`FAILURES`) and the reason."""
    partial = cases_dir / f".{cid}.error.{os.getpid()}.tmp"  # a leftover of a killed run: removed as the others
    partial.write_text(json.dumps({"outcome": outcome, "reason": one_line(reason)}) + "\n", encoding="utf-8")
    os.replace(partial, failure_file(cases_dir, cid))


def read_failure(cases_dir: Path, cid: str) -> Failure | None:
    """(outcome, reason) of case ``cid``'s record, None without one; a record of the older form, ``Type:
    message``, is an error with that reason."""
    try:
        text = failure_file(cases_dir, cid).read_text(encoding="utf-8")
    except OSError:
        return None
    try:
        record = json.loads(text)
        return str(record["outcome"]), str(record["reason"])
    except (ValueError, KeyError, TypeError):
        return "error", one_line(text)


def one_line(text: str) -> str:
    """``text`` on one line (its whitespace runs one space), at most :data:`REASON_CHARS` characters."""
    line = " ".join(str(text).split())
    return line if len(line) <= REASON_CHARS else line[:REASON_CHARS - 3] + "..."


def error_reason(e: BaseException) -> str:
    """The reason of a case that raised ``e``: ``Type: message``."""
    return one_line(f"{type(e).__name__}: {e}")


def crash_reason(exitcode: int | None) -> str:
    """The reason of a case whose process ended with ``exitcode`` (negative: the signal that killed it)."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the process running the case died of {name} (exit code {exitcode})"
    return f"the process running the case exited with code {exitcode}"


def timeout_reason(time_limit: float) -> str:
    return f"it ran longer than the time limit of {time_limit:g} s; its process was killed"


def discard_partial(cases_dir: Path, cid: str) -> None:
    """Remove what a process that died while running case ``cid`` left: its folder in flight, a partial record."""
    for left in cases_dir.glob(f".{cid}.*"):
        if left.is_dir():
            shutil.rmtree(left, ignore_errors=True)
        else:
            left.unlink(missing_ok=True)


def run_case(campaign: Campaign, values: Mapping[str, Any], out: str | Path, engine: str, keep_trajectories: bool,
             fmu_dir: str | None, master: str = "c") -> str:
    """Run one case (every law) and write ``out/cases/<case>/`` (its metrics.json, with ``--keep-trajectories``
    its CSVs) atomically; return its id.  A case that raises leaves its record (``error``) and raises."""
    cid = case_id(values)
    cases_dir = Path(out) / "cases"
    final = cases_dir / cid
    if (final / "metrics.json").is_file():
        return cid
    tmp = Path(tempfile.mkdtemp(prefix=f".{cid}.{os.getpid()}.", dir=cases_dir))
    try:
        laws = f"simulation.laws={json.dumps(list(campaign.laws))}"
        run = run_scenario(campaign.scenario, engine, overrides=overrides(campaign, values) + [laws], quiet=True,
                           fmu_dir=fmu_dir, source=campaign.scenario_source, master=master)
        if keep_trajectories:
            write_csvs(tmp, run)
        write_json(tmp / "metrics.json", {**metrics_document(run), "case": {"id": cid, "values": dict(values)}})
        os.replace(tmp, final)
        failure_file(cases_dir, cid).unlink(missing_ok=True)  # an earlier attempt's failure no longer stands
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, Exception):
            write_failure(cases_dir, cid, "error", error_reason(e))
        raise
    return cid


def run_in_child(job: tuple, time_limit: float) -> Failure | None:
    """Run one case (``job``: the arguments of :func:`run_case`) in a child process (this thread's: started on
    first use, reused while its cases finish or raise), killed with any process it started after ``time_limit``
    seconds from the request (a new child's start, under a second, is in its first case's); None when the case
    is written, else (outcome, reason).  A child that died or was killed is not reused.  The caller records the
    failure (:func:`write_failure`)."""
    cases_dir, cid = Path(job[2]) / "cases", case_id(job[1])
    if (cases_dir / cid / "metrics.json").is_file():
        return None
    request = pickle.dumps(job)
    request = struct.pack(">Q", len(request)) + request
    child = _child()
    try:
        child.stdin.write(request)
        child.stdin.flush()
    except BrokenPipeError:  # it ended while idle (its Dask thread's end, a kill): the case had not started
        _kill(child)
        child = _child()
        child.stdin.write(request)
        child.stdin.flush()
    deadline = time.monotonic() + time_limit
    try:
        (size,) = struct.unpack(">Q", _read(child, 8, deadline))
        failure = pickle.loads(_read(child, size, deadline))
        child.log.seek(0)
        child.log.truncate()  # its standard error is kept for the reason of the case it may die in
    except TimeoutError:
        _kill(child)
        failure = "timed out", timeout_reason(time_limit)
    except EOFError:  # it died
        try:
            child.wait(timeout=30)
        except subprocess.TimeoutExpired:  # it closed its replies and lives on: not for long
            _kill(child)
        outcome = "crashed" if child.returncode < 0 else "error"
        failure = outcome, crash_reason(child.returncode) + _last_line(child.log)
    except BaseException:  # interrupted: leave nothing running
        _kill(child)
        raise
    if failure is not None:
        discard_partial(cases_dir, cid)
    return failure


_CHILDREN: dict[int, subprocess.Popen] = {}  # a thread's child process (a Dask worker's thread)


def _child() -> subprocess.Popen:
    """This thread's child process that runs cases, started anew when it has ended."""
    child = _CHILDREN.get(threading.get_ident())
    if child is None or child.poll() is not None:
        if child is not None:  # the one that ended
            for stream in (child.stdin, child.stdout, child.log):
                try:
                    stream.close()
                except OSError:
                    pass
        package_root = str(Path(__file__).resolve().parents[2])  # the child imports this package, wherever it is
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH"))
                                                           if p)}
        log = tempfile.TemporaryFile()
        child = subprocess.Popen([sys.executable, "-m", "supercav_cosim.campaigns.isolation"], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=log, env=env, start_new_session=True)
        child.log = log
        _CHILDREN[threading.get_ident()] = child
    return child


def _read(child: subprocess.Popen, n: int, deadline: float) -> bytes:
    """``n`` bytes of ``child``'s replies by ``deadline`` (else TimeoutError); EOFError when it has ended."""
    fd, data = child.stdout.fileno(), b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise TimeoutError
        chunk = os.read(fd, n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return data


def _last_line(log) -> str:
    """``: <the last line>`` of a dead child's standard error, or nothing."""
    log.seek(max(0, log.seek(0, os.SEEK_END) - 4096))
    lines = [line for line in log.read().decode("utf-8", "replace").splitlines() if line.strip()]
    return f": {one_line(lines[-1])}" if lines else ""


def _kill(child: subprocess.Popen) -> None:
    """SIGKILL ``child``'s process group (it leads one) and reap it."""
    try:
        os.killpg(child.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    child.wait()


def _die_with_parent() -> None:
    """On Linux, have the kernel SIGKILL this process when the thread that started it ends (a Dask worker
    restarted or killed), so that no case runs on unbounded."""
    if sys.platform.startswith("linux"):
        import ctypes
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def main() -> int:
    """The child: cases' requests on standard input (each the pickled arguments of :func:`run_case` after its
    length), a reply for each on standard output (None, or ("error", reason) for a case that raised); the
    cases' own output goes to /dev/null.  Ends when its input does."""
    _die_with_parent()
    requests, replies = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # print() and an FMU's printf: not into the replies
    while len(header := requests.read(8)) == 8:
        job = pickle.loads(requests.read(struct.unpack(">Q", header)[0]))
        try:
            run_case(*job)
            reply = None
        except Exception as e:
            reply = "error", error_reason(e)
        data = pickle.dumps(reply)
        replies.write(struct.pack(">Q", len(data)) + data)
        replies.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
