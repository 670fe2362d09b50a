"""Result columns, CSV and metrics files, written atomically.

Row k of a result is the communication point t_k.  Plant columns are the plant's outputs at t_k
(states, and the diagnostics at the input applied from t_k); controller and faults columns are the
sample taken at t_k and held over [t_k, t_k+1).  At the final time no new sample is taken, so those
columns repeat the values held over the last step.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from .control import CONTROLLER_OUTPUTS
from .faults import FAULT_OUTPUTS
from .plant import PLANT_OUTPUTS
from .reference import reference_sample
from .scenario import SIGNALS, Scenario

#: Component instances and their output signals, in column order.
INSTANCE_OUTPUTS = {"plant": PLANT_OUTPUTS, "controller": CONTROLLER_OUTPUTS, "faults": FAULT_OUTPUTS}
COLUMNS: list[str] = ["time"] + [f"{inst}.{s.name}" for inst, specs in INSTANCE_OUTPUTS.items() for s in specs]


class Trajectory(NamedTuple):
    """A result table: column names and a 2-D float array (one row per communication point)."""

    columns: list[str]
    data: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:  # type: ignore[override]
        return self.data[:, self.columns.index(name)]

    @property
    def time(self) -> np.ndarray:
        return self["time"]


def read_csv(path: str | Path) -> Trajectory:
    """Read a result CSV written by :func:`write_results`."""
    with open(path, encoding="utf-8") as f:
        columns = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return Trajectory(columns, data)


# ---------------------------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------------------------
def tracking_errors(traj: Trajectory, scenario: Scenario, law: str) -> dict[str, np.ndarray]:
    """x - x_d for z, theta, w, q at every row, the reference evaluated at the row's own time."""
    cfg = scenario.controller(law)
    V = cfg.model.vehicle.V
    t = traj.time
    samples = (reference_sample(cfg.reference, ti, V) for ti in t)
    refs = np.array([r.x1d + r.x2d for r in samples])  # (z_d, theta_d, w_d, q_d) per row
    return {s: traj[f"plant.{s}"] - refs[:, i] for i, s in enumerate(SIGNALS)}


def _window_max(t: np.ndarray, e: np.ndarray, t0: float, t1: float) -> float | None:
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return float(np.max(np.abs(e[sel]))) if sel.any() else None


def recovery_time(t: np.ndarray, e: np.ndarray, onset: float, tol: float) -> float | None:
    """Time after ``onset`` from which |e| stays within ``tol`` to the end; None if it never does."""
    after = t >= onset - 1e-12
    bad = after & (np.abs(e) > tol)
    if not bad.any():
        return 0.0
    last = np.nonzero(bad)[0][-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - onset)


def law_metrics(traj: Trajectory, scenario: Scenario, law: str) -> dict[str, Any]:
    """Final errors, max |error| over windows, IAE, peak deflections and recovery after the fault onset."""
    t = traj.time
    errors = tracking_errors(traj, scenario, law)
    onsets = scenario.faults.event_times()
    onset = onsets[0] if onsets else None
    windows = list(scenario.metrics.windows)
    if onset is not None:
        windows += [(onset, scenario.stop), (onset + 1.0, scenario.stop), (onset + 3.0, scenario.stop)]
    windows = [w for w in dict.fromkeys(windows) if w[0] < scenario.stop]
    out: dict[str, Any] = {
        "final_error": {s: float(e[-1]) for s, e in errors.items()},
        "iae": {s: float(np.trapezoid(np.abs(e), t)) for s, e in errors.items()},
        "max_abs_error": [{"window": [w0, w1], **{s: _window_max(t, e, w0, w1) for s, e in errors.items()}}
                          for w0, w1 in windows],
        "peak_deflection": {c: float(np.max(np.abs(traj[c]))) for c in
                            ("controller.delta_f_cmd", "controller.delta_c_cmd", "faults.delta_f", "faults.delta_c")},
        "fault_onset": onset,
        "recovery_time": None,
        "recovery_tolerance": dict(scenario.metrics.tolerance),
        "finite": bool(np.all(np.isfinite(traj.data))),
    }
    if onset is not None:
        out["recovery_time"] = {s: recovery_time(t, e, onset, scenario.metrics.tolerance[s])
                                for s, e in errors.items()}
    return out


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
