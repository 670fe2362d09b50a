"""Result files: ``<law>.csv`` per law and ``metrics.json``, written atomically.

Row k of a result is the communication point t_k (columns: :data:`~.loop.COLUMNS`).  Plant columns are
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

from .cosim.trajectory import Trajectory
from .metrics import law_metrics
from .scenario import Scenario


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


def write_results(out_dir: str | Path, scenario: Scenario, trajectories: Mapping[str, Trajectory],
                  extra: Mapping[str, Any] | None = None, outcomes: Mapping[str, Mapping[str, Any]] | None = None,
                  also: Callable[[Path], Any] | None = None, csv: bool = True) -> Path:
    """Write ``out_dir/<scenario>/<law>.csv`` (unless ``csv`` is false: a campaign that keeps no
    trajectories) and ``metrics.json``; return the result folder.

    Everything goes to a temporary folder beside the target (``.<scenario>.<pid>.*``), which then takes the
    target's place in one atomic exchange, so a run killed at any moment leaves either the old results or the
    new ones, never a mix or none; the next run removes the temporary folders of killed runs.  ``also``, if given,
    writes more files into the folder before it takes the target's place (``run --plot``'s figure).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(out_dir, scenario.name)
    target = out_dir / scenario.name
    tmp = Path(tempfile.mkdtemp(prefix=f".{scenario.name}.{os.getpid()}.", dir=out_dir))
    try:
        metrics: dict[str, Any] = {"scenario": scenario.source, "description": scenario.description,
                                   "step": scenario.step, "stop": scenario.stop, **(extra or {}), "laws": {}}
        for law, traj in trajectories.items():
            if csv:
                write_csv(tmp / f"{law}.csv", traj)
            metrics["laws"][law] = {**(outcomes or {}).get(law, {"outcome": "ok"}), **law_metrics(traj, scenario, law)}
        (tmp / "metrics.json").write_text(json.dumps(_clean(metrics), indent=2) + "\n", encoding="utf-8")
        if also is not None:
            also(tmp)
        if target.exists() and _exchange(tmp, target):
            shutil.rmtree(tmp, ignore_errors=True)  # now the old results
        else:
            old = None
            if target.exists():  # no atomic exchange here: a kill between the two renames leaves the old in .old
                old = Path(tempfile.mkdtemp(prefix=f".{scenario.name}.{os.getpid()}.old.", dir=out_dir))
                os.replace(target, old / "r")
            os.replace(tmp, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target
