"""Result files: ``<law>.csv`` per law and ``metrics.json``, written atomically.

Row k of a result is the communication point t_k (columns: :data:`~.loop.COLUMNS`).  Plant columns are
the plant's outputs at t_k (states, and the diagnostics at the input applied from t_k); controller and
faults columns are the sample taken at t_k and held over [t_k, t_k+1).  At the final time no new sample is taken, so those
columns repeat the values held over the last step.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping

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


def write_results(out_dir: str | Path, scenario: Scenario, trajectories: Mapping[str, Trajectory],
                  extra: Mapping[str, Any] | None = None) -> Path:
    """Write ``out_dir/<scenario>/<law>.csv`` and ``metrics.json``; return the result folder.

    Everything goes to a temporary folder beside the target, which then replaces the target in one
    rename, so an interrupted run leaves either the old results or the new ones, never a mix.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / scenario.name
    tmp = Path(tempfile.mkdtemp(prefix=f".{scenario.name}.", dir=out_dir))
    try:
        metrics: dict[str, Any] = {"scenario": str(scenario.path), "description": scenario.description,
                                   "step": scenario.step, "stop": scenario.stop, **(extra or {}), "laws": {}}
        for law, traj in trajectories.items():
            write_csv(tmp / f"{law}.csv", traj)
            metrics["laws"][law] = law_metrics(traj, scenario, law)
        (tmp / "metrics.json").write_text(json.dumps(_clean(metrics), indent=2) + "\n", encoding="utf-8")
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{scenario.name}.old.", dir=out_dir))
            os.replace(target, old / "r")
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target
