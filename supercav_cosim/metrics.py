"""metrics.json: tracking errors against the reference, their windows, IAE, peaks and recovery times.

Errors are x - x_d for z, theta, w, q at every row of a result, the reference evaluated at the row's own
time by the controller's own reference generator.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .cosim.trajectory import Trajectory
from .scenario import SIGNALS, Scenario


def tracking_errors(traj: Trajectory, scenario: Scenario, law: str) -> dict[str, np.ndarray]:
    """x - x_d for z, theta, w, q at every row, the reference evaluated at the row's own time."""
    cfg = scenario.controller(law)
    refs = np.array([r.x1d + r.x2d for r in map(cfg.reference_at, traj.time)])  # (z_d, theta_d, w_d, q_d) per row
    return {s: traj[f"plant.{s}"] - refs[:, i] for i, s in enumerate(SIGNALS)}


def window_max(t: np.ndarray, e: np.ndarray, t0: float, t1: float) -> float | None:
    """max |e| over the rows with t0 <= t <= t1 (1e-12 s of slack); None when there is none."""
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
    onset = scenario.fault_onset
    windows = list(scenario.metrics.windows)
    if onset is not None:
        windows += [(onset, scenario.stop), (onset + 1.0, scenario.stop), (onset + 3.0, scenario.stop)]
    windows = [w for w in dict.fromkeys(windows) if w[0] < scenario.stop]
    out: dict[str, Any] = {
        "final_error": {s: float(e[-1]) for s, e in errors.items()},
        "iae": {s: float(np.trapezoid(np.abs(e), t)) for s, e in errors.items()},
        "max_abs_error": [{"window": [w0, w1], **{s: window_max(t, e, w0, w1) for s, e in errors.items()}}
                          for w0, w1 in windows],
        "max_abs_error_run": {s: float(np.max(np.abs(e))) for s, e in errors.items()},  # the whole run
        "peak_deflection": {c: float(np.max(np.abs(traj[c]))) for c in
                            ("controller.delta_f_cmd", "controller.delta_c_cmd", "faults.delta_f", "faults.delta_c")},
        "fault_onset": onset,
        "fault_onsets": scenario.fault_onsets,  # scenario key of each fault -> its onset
        "recovery_time": None,
        "recovery_tolerance": dict(scenario.metrics.tolerance),
        "finite": bool(np.all(np.isfinite(traj.data))),
    }
    if onset is not None:
        out["recovery_time"] = {s: recovery_time(t, e, onset, scenario.metrics.tolerance[s])
                                for s, e in errors.items()}
    return out
