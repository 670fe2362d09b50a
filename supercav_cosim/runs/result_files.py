"""Result files of a run (:class:`~.scenario_run.ScenarioRun`): ``<law>.csv`` per law and ``metrics.json``,
written atomically.

Row k of a result is the communication point t_k (columns: :data:`~..loop.simulation.COLUMNS`).  Plant columns are
the plant's outputs at t_k (states, and the diagnostics at the input applied from t_k); controller and
faults columns are the sample taken at t_k and held over [t_k, t_k+1).  At the final time no new sample is taken,
so those columns repeat the values held over the last step.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..analysis.metrics import law_metrics
from ..cosim.trajectory import Trajectory
from .scenario_run import ScenarioRun


def read_csv(path: str | Path) -> Trajectory:
    """Read a result CSV written by :func:`write_results`."""
    with open(path, encoding="utf-8") as f:
        columns = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return Trajectory(columns, data)


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------
def _clean(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats become null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def write_csv(path: Path, traj: Trajectory) -> None:
    """CSV with a header line and full double precision."""
    np.savetxt(path, traj.data, delimiter=",", header=",".join(traj.columns), comments="", fmt="%.17g")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_leftovers(out_dir: Path, name: str) -> None:
    """Temporary folders of runs that were killed before they could clean up (they carry their process id)."""
    for p in out_dir.glob(f".{name}.*"):
        parts = p.name.split(".")
        if len(parts) > 3 and parts[2].isdigit() and not _process_alive(int(parts[2])):
            shutil.rmtree(p, ignore_errors=True)


def metrics_document(run: ScenarioRun) -> dict[str, Any]:
    """metrics.json of ``run``: the scenario, how it was run, and per law its outcome and its metrics
    (:func:`~..analysis.metrics.law_metrics`); non-finite numbers as null."""
    scenario = run.scenario
    metrics: dict[str, Any] = {"scenario": scenario.source, "description": scenario.description,
                               "step": scenario.step, "stop": scenario.stop, **run.settings, "laws": {}}
    for law, traj in run.trajectories.items():
        metrics["laws"][law] = {**run.outcomes.get(law, {"outcome": "ok"}), **law_metrics(traj, scenario, law)}
    return _clean(metrics)


def write_csvs(folder: Path, run: ScenarioRun) -> None:
    """``<law>.csv`` of every law of ``run`` into ``folder``."""
    for law, traj in run.trajectories.items():
        write_csv(folder / f"{law}.csv", traj)


def write_json(path: Path, document: Mapping[str, Any]) -> None:
    """A JSON document as the result files hold it: indented, one trailing newline."""
    path.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")


def write_results(out_dir: str | Path, run: ScenarioRun, also: Callable[[Path], Any] | None = None,
                  csv: bool = True) -> Path:
    """Write ``out_dir/<scenario>/<law>.csv`` (unless ``csv`` is false) and ``metrics.json``
    (:func:`metrics_document`) of ``run``; return the result folder.

    Everything goes to a temporary folder beside the target (``.<scenario>.<pid>.*``), which then takes the
    target's place in one atomic exchange, so a run killed at any moment leaves either the old results or the
    new ones, never a mix or none; the next run removes the temporary folders of killed runs.  ``also``, if given,
    writes more files into the folder before it takes the target's place (``run --plot``'s figure).
    """
    name = run.scenario.name
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(out_dir, name)
    target = out_dir / name
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.{os.getpid()}.", dir=out_dir))
    try:
        if csv:
            write_csvs(tmp, run)
        write_json(tmp / "metrics.json", metrics_document(run))
        if also is not None:
            also(tmp)
        _take_place(tmp, target, out_dir, name)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _take_place(tmp: Path, target: Path, out_dir: Path, name: str) -> None:
    """The folder ``tmp`` in the place of ``target``: one atomic exchange where the system has one."""
    if target.exists() and _exchange(tmp, target):
        shutil.rmtree(tmp, ignore_errors=True)  # now the old results
        return
    old = None
    if target.exists():  # no atomic exchange here: a kill between the two renames leaves the old in .old
        old = Path(tempfile.mkdtemp(prefix=f".{name}.{os.getpid()}.old.", dir=out_dir))
        os.replace(target, old / "r")
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
