"""metrics.json: tracking errors against the reference, their windows, IAE, peaks and recovery times, and the
commands' transient quality (total variation, time at the actuators' rate and magnitude limits).

Errors are x - x_d for z, theta, w, q at every row of a result, the reference evaluated at the row's own
time by the controller's own reference generator.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..cosim.trajectory import Trajectory
from ..loop.scenario import SIGNALS, Scenario
from ..model.parameters import FDI_TESTS
from .feasibility import lock_is_feasible


def tracking_errors(traj: Trajectory, scenario: Scenario, law: str) -> dict[str, np.ndarray]:
    """x - x_d for z, theta, w, q at every row, the reference evaluated at the row's own time."""
    cfg = scenario.controller(_ours(scenario, law))
    refs = np.array([r.x1d + r.x2d for r in map(cfg.reference_at, traj.time)])  # (z_d, theta_d, w_d, q_d) per row
    return {s: traj[f"plant.{s}"] - refs[:, i] for i, s in enumerate(SIGNALS)}


def _ours(scenario: Scenario, law: str) -> str:
    """``law``, or for a foreign controller's run the scenario's first law: whose configuration holds the
    scenario's reference (the same for every law) and its monitor's settings (a foreign controller has none)."""
    return law if law in scenario.laws else scenario.laws[0]


def _column(traj: Trajectory, name: str) -> np.ndarray:
    """Column ``name``, or zeros when the run has none (a foreign controller reports no monitor)."""
    return traj[name] if name in traj.columns else np.zeros(len(traj.time))


def window_max(t: np.ndarray, e: np.ndarray, t0: float, t1: float) -> float | None:
    """max |e| over the rows with t0 <= t <= t1 (1e-12 s of slack); None when there is none."""
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return float(np.max(np.abs(e[sel]))) if sel.any() else None


#: the commands whose transient quality is measured, with the actuator each drives
COMMANDS = {"controller.delta_f_cmd": "fin", "controller.delta_c_cmd": "cavitator"}
#: a command within this fraction of a limit is at the limit
LIMIT_SLACK = 1e-9


def command_quality(t: np.ndarray, u: np.ndarray, u_max: float, rate: float, t0: float, t1: float) -> dict:
    """Of a sampled command u (row k held over [t_k, t_k+1)), over the samples of [t0, t1]: its total variation
    sum |u_k+1 - u_k| (rad), the time it spends at the magnitude limit |u_k| >= u_max (s) and the time it moves
    at the rate limit |u_k+1 - u_k| / (t_k+1 - t_k) >= rate (s); limits of inf are never reached."""
    k = np.nonzero((t[:-1] >= t0 - 1e-12) & (t[1:] <= t1 + 1e-12))[0]  # the steps [t_k, t_k+1] in the window
    du, h = np.abs(u[k + 1] - u[k]), t[k + 1] - t[k]
    at_magnitude = np.abs(u[k]) >= u_max * (1.0 - LIMIT_SLACK) if np.isfinite(u_max) else np.zeros(len(k), bool)
    at_rate = du >= rate * h * (1.0 - LIMIT_SLACK) if np.isfinite(rate) else np.zeros(len(k), bool)
    return {"total_variation": float(np.sum(du)), "time_at_magnitude_limit": float(np.sum(h[at_magnitude])),
            "time_at_rate_limit": float(np.sum(h[at_rate]))}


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
        "commands": _commands(traj, scenario, [(scenario.start, scenario.stop)] + windows),
        "fault_onset": onset,
        "fault_onsets": scenario.fault_onsets,  # scenario key of each fault -> its onset
        "recovery_time": None,
        "recovery_tolerance": dict(scenario.metrics.tolerance),
        "finite": bool(np.all(np.isfinite(traj.data))),
        "locks": _locks(traj, scenario, law),
    }
    if onset is not None:
        out["recovery_time"] = {s: recovery_time(t, e, onset, scenario.metrics.tolerance[s])
                                for s, e in errors.items()}
    return out


def _commands(traj: Trajectory, scenario: Scenario, windows: list[tuple[float, float]]) -> dict:
    """Per command: its quality over the whole run, and over each window (``windows``, the first the run)."""
    faults = scenario.config("faults")
    out = {}
    for column, actuator in COMMANDS.items():
        limits = getattr(faults, actuator)
        run, *rest = [command_quality(traj.time, traj[column], limits.u_max, limits.rate, w0, w1)
                      for w0, w1 in windows]
        out[column] = {**run, "windows": [{"window": [w0, w1], **q} for (w0, w1), q in zip(windows[1:], rest)]}
    return out


def _first_at_or_after(t: np.ndarray, flags: np.ndarray, t0: float) -> float | None:
    """The first row time >= t0 at which ``flags`` holds, or None."""
    k = np.nonzero((t >= t0 - 1e-12) & flags)[0]
    return float(t[k[0]]) if len(k) else None


#: the feasibility of a lock is checked at its onset and this often while it lasts, s
FEASIBILITY_EVERY = 0.5


def _time_after(t: np.ndarray, flags: np.ndarray, t0: float) -> float | None:
    """Time from t0 to the first row at or after it where ``flags`` holds (None: never)."""
    first = _first_at_or_after(t, flags, t0)
    return None if first is None else first - t0


def _holdable_through(traj: Trajectory, scenario: Scenario, locked: str, u_max_free: float, rows: np.ndarray) -> bool:
    """Whether :func:`~.feasibility.lock_is_feasible` holds at the first of ``rows`` (the lock's onset) and every
    :data:`FEASIBILITY_EVERY` s after it: for the locked deflection reaching the vehicle there, the free
    actuator's deliverable range Gamma_g [-u_max, u_max] + Gamma_d there, and the flight at the onset."""
    t = traj.time[rows]
    picks = sorted({int(rows[0])} | {int(rows[min(int(np.searchsorted(t, s - 1e-9)), len(rows) - 1)])
                                     for s in np.arange(t[0], t[-1] + 1e-9, FEASIBILITY_EVERY)})
    letter, free = ("f", "c") if locked == "fin" else ("c", "f")
    delivered, g, d = (traj[f"faults.delta_{letter}"], traj[f"faults.g_{free}"], traj[f"faults.d_{free}"])
    start = tuple(float(traj[f"plant.{s}"][rows[0]]) for s in ("theta", "w", "q"))
    for k in picks:
        reach = abs(g[k]) * u_max_free if g[k] != 0.0 else 0.0
        if not lock_is_feasible(scenario, locked, float(delivered[k]), (d[k] - reach, d[k] + reach), start):
            return False
    return True


def _locks(traj: Trajectory, scenario: Scenario, law: str) -> dict:
    """Each locked actuator's lock (onset, end, angle, the deflections reaching the vehicle while locked, whether
    level flight can be held) and what ftc_active's monitor made of it (detection, isolation and release times
    after the onset), and the isolations of an actuator while it was not locked (false isolations).

    The deflections reaching the vehicle move while locked when Gamma_g or Gamma_d of (18) do, the locked one's and
    the free one's alike.  ``feasible``: at the onset and every :data:`FEASIBILITY_EVERY` seconds of the lock, a
    level trim exists at the locked deflection reaching the vehicle, with the free deflection within what the free
    actuator delivers then (Gamma_g u_max + Gamma_d, its command within u_max) and, with the fin locked, its
    diverging pitch modes recoverable from the flight at the onset (:func:`~.feasibility.recoverable`).
    ``trim_exists``: the first reading, a trim at the locked actuator's smallest, largest and onset deflection
    with the free one within u_max."""
    t = traj.time
    faults = scenario.config("faults")
    parameters = scenario.controller_parameters(_ours(scenario, law))
    # ftc_active's detection: the threshold test's residual above its threshold, or the sequential test's alarm
    # (the other laws report no residual and no alarm, so none is detected)
    sequential = parameters["fdi.test"] == FDI_TESTS["cusum"]
    threshold = parameters["fdi.residual_threshold"]
    # false alarms: alarms raised while the actuator's servo had no fault (no lock, no slowing down); counted only
    # where the residual was ever nonzero, else they are vacuous (residual_nonzero says which)
    out: dict[str, Any] = {"false_isolations": 0, "false_alarms": 0, "residual_nonzero": False}
    for actuator, f, letter in (("fin", faults.fin, "f"), ("cavitator", faults.cavitator, "c")):
        locked = _column(traj, f"controller.{actuator}_locked") > 0.5
        alarm = _column(traj, f"controller.{actuator}_alarm") > 0.5
        residual = _column(traj, f"controller.{actuator}_residual")
        w = f.stuck_window
        in_window = (t >= w.onset - 1e-9) & (t < w.end - 1e-9) if w.enabled else np.zeros(len(t), bool)
        rises = np.nonzero(locked[1:] & ~locked[:-1])[0] + 1
        out["false_isolations"] += int(np.sum(~in_window[rises])) + int(locked[0] and not in_window[0])
        servo_fault = in_window.copy()
        slowing = f.fault_onsets(scenario.start).get("rate_limit")
        if slowing is not None:
            servo_fault |= (t >= slowing - 1e-9) & (t < f.rate_window.end - 1e-9)
        alarm_rises = np.nonzero(alarm[1:] & ~alarm[:-1])[0] + 1
        out["false_alarms"] += int(np.sum(~servo_fault[alarm_rises])) + int(alarm[0] and not servo_fault[0])
        out["residual_nonzero"] = out["residual_nonzero"] or bool(np.any(residual != 0.0))
        if slowing is not None and slowing < scenario.stop:
            slow = _column(traj, f"controller.{actuator}_slow") > 0.5
            out[f"slow_{actuator}"] = {"onset": slowing, "rate": f.rate,
                                       "isolation_time": _time_after(t, slow, slowing)}
        if not w.enabled or w.onset >= scenario.stop:
            continue
        # the row of the onset; a run that ended before it gives its last row (the lock it would have met)
        k = min(int(np.searchsorted(t, w.onset - 1e-9)), len(t) - 1)
        angle = float(traj[f"faults.delta_{letter}_pos"][k])
        rows = np.nonzero(in_window)[0] if in_window.any() else np.array([k])  # the lock's rows
        reaching = traj[f"faults.delta_{letter}"][rows]
        at_onset, low, high = float(reaching[0]), float(np.min(reaching)), float(np.max(reaching))
        other = faults.cavitator if actuator == "fin" else faults.fin
        feasible = _holdable_through(traj, scenario, actuator, other.u_max, rows)
        detected = _first_at_or_after(t, (alarm if sequential else residual > threshold) & in_window, w.onset)
        isolated = _first_at_or_after(t, locked & in_window, w.onset)
        released = (_first_at_or_after(t, ~locked, w.end) if w.end < scenario.stop and isolated is not None
                    else None)
        out[actuator] = {"onset": w.onset, "end": w.end if w.end < math.inf else None, "angle": angle,
                         "deflection": at_onset, "deflection_min": low, "deflection_max": high,
                         "feasible": feasible,
                         "trim_exists": all(lock_is_feasible(scenario, actuator, d) for d in {at_onset, low, high}),
                         "detection_time": None if detected is None else detected - w.onset,
                         "isolation_time": None if isolated is None else isolated - w.onset,
                         "release_time": None if released is None else released - w.end}
    return out
