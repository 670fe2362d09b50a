"""Whether level flight can be held with one actuator locked: the feasibility of a lock case and the map over
the lock angle (docs/BEYOND.md; the command is ``python -m supercav_cosim.trim``).

For each actuator locked at each angle of its range (its magnitude limit in the scenario's actuator block, or
+-25 deg without one), the level-flight trim of :func:`~..model.level_flight.level_trim` with the other actuator
within its limit, for the scenario's plant (Table 1, planing model, envelope): :func:`feasibility_map`, its table
(:func:`table_rows`) and its figure (:func:`plot_map`).  A lock case is feasible when level flight can be held
through it (:func:`lock_is_feasible`): a trim within the envelope at the locked deflection, the free actuator
within what it can deliver and, with the fin locked (the cavitator makes no moment, Eq 8, so nothing else acts on
the pitch), the trim's diverging modes within the cavitator's reach from the flight the lock finds
(:func:`recoverable`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..model.level_flight import LOCKABLE, Trim, level_trim, level_trims, linearised

#: the lock range of an actuator without a magnitude limit, rad
UNLIMITED_RANGE = math.radians(25.0)


def _limits(scenario) -> dict[str, float]:
    faults = scenario.config("faults")
    return {"fin": faults.fin.u_max, "cavitator": faults.cavitator.u_max}


def lock_trim(scenario, locked: str, angle: float) -> Trim | None:
    """The trim of ``scenario``'s plant with ``locked`` held at ``angle`` (rad), the other actuator within the
    scenario's limit."""
    plant = scenario.config("plant")
    other = "cavitator" if locked == "fin" else "fin"
    return level_trim(locked, angle, plant.vehicle, plant.planing_model, _limits(scenario)[other], plant.envelope)


def lock_is_feasible(scenario, locked: str, angle: float, free_range: tuple[float, float] | None = None,
                     start: tuple[float, float, float] | None = None) -> bool:
    """Whether level flight can be held with ``locked`` held at ``angle`` (rad): a feasible trim exists (within the
    envelope) whose free deflection lies in ``free_range`` (rad: the deflections the free actuator can make reach
    the vehicle; default, its magnitude limit) and, with the fin locked and ``start`` given (theta, w, q of the
    flight when the lock begins), whose diverging pitch modes can be brought back from there
    (:func:`recoverable`)."""
    plant = scenario.config("plant")
    other = "cavitator" if locked == "fin" else "fin"
    u_max = _limits(scenario)[other]
    lo, hi = (-u_max, u_max) if free_range is None else free_range
    for t in level_trims(locked, angle, plant.vehicle, plant.planing_model, math.inf, plant.envelope):
        free = t.delta_c if locked == "fin" else t.delta_f
        if t.feasible and lo <= free <= hi and (start is None or locked != "fin" or
                                                recoverable(scenario, t, start, (lo, hi))):
            return True
    return False


def trim_linearisation(scenario, trim: Trim, locked: str):
    """(A, b) of the scenario's plant at ``trim`` with ``locked`` held at its deflection there, b the free
    actuator's column (:func:`~..model.level_flight.linearised`)."""
    plant = scenario.config("plant")
    free, angle, u = (1, trim.delta_f, trim.delta_c) if locked == "fin" else (0, trim.delta_c, trim.delta_f)
    return linearised(free, angle, trim.theta, trim.w, u, plant.vehicle, plant.planing_model)


def recoverable(scenario, trim: Trim, start: tuple[float, float, float], free_range: tuple[float, float]) -> bool:
    """With the fin locked, whether each diverging mode of the trim can be brought back from the flight ``start``
    (theta, w, q) with the cavitator in ``free_range``: nothing but the cavitator's force acts on the pitch then
    (it makes no moment, Eq 8), and a real mode xi' = lambda xi + beta du (xi = the left eigenvector times the
    state's distance from the trim, lambda > 0) returns to 0 only if lambda |xi_0| < |beta| du_max, du_max the
    cavitator's room from its trim deflection the way that reduces xi (:func:`~..model.level_flight.linearised`, the
    scenario's plant; the rate limit only makes it harder).  On the upper wall with the fin at 8-22 deg the pitch
    diverges at 31-50 /s, and from level flight lambda |xi_0| is 1.5-2.8 times |beta| du_max with the cavitator's
    whole 15 deg (docs/MODEL.md)."""
    a4, b4 = trim_linearisation(scenario, trim, "fin")
    lam, right = np.linalg.eig(np.array(a4))
    left = np.linalg.inv(right)
    dx = np.array([0.0, start[0] - trim.theta, start[1] - trim.w, start[2]])
    lo, hi = free_range
    for k in np.nonzero((lam.real > 1e-6) & (np.abs(lam.imag) < 1e-9))[0]:
        xi, beta = float((left[k] @ dx).real), float((left[k] @ np.array(b4)).real)
        room = hi - trim.delta_c if xi * beta < 0.0 else trim.delta_c - lo
        if lam[k].real * abs(xi) >= abs(beta) * max(room, 0.0):
            return False
    return True


def feasibility_map(scenario, step_deg: float = 1.0) -> dict[str, list[tuple[float, Trim | None]]]:
    """Per actuator, (lock angle in rad, trim or None) over its range in steps of ``step_deg``."""
    out = {}
    for locked in LOCKABLE:
        limit = _limits(scenario)[locked]
        span = math.degrees(limit if math.isfinite(limit) else UNLIMITED_RANGE)
        n = int(math.floor(span / step_deg + 1e-9))
        out[locked] = [(math.radians(k * step_deg), lock_trim(scenario, locked, math.radians(k * step_deg)))
                       for k in range(-n, n + 1)]
    return out


def feasible_ranges(points: list[tuple[float, Trim | None]]) -> list[tuple[float, float]]:
    """The runs of consecutive feasible lock angles, (first, last) in rad."""
    runs, start, last = [], None, None
    for angle, trim in points:
        if trim is not None and trim.feasible:
            start = angle if start is None else start
            last = angle
        elif start is not None:
            runs.append((start, last))
            start = None
    if start is not None:
        runs.append((start, last))
    return runs


#: the head of :func:`table_rows`' table
TABLE_HEAD = ["| locked | angle [deg] | feasible | theta [deg] | free deflection [deg] | tail on the wall | "
              "growth rate, both deflections fixed [1/s] | why not |", "|---|---|---|---|---|---|---|---|"]


def growth_rate(scenario, trim: Trim, locked: str) -> float:
    """The largest real part of the eigenvalues of the linearisation at ``trim`` with both deflections fixed
    (:func:`trim_linearisation`), 1/s: > 0, the trim diverges unless a law holds it."""
    a4, _ = trim_linearisation(scenario, trim, locked)
    return float(max(np.linalg.eigvals(np.array(a4)).real))


def table_rows(fmap: dict[str, list[tuple[float, Trim | None]]], scenario, every_deg: float = 5.0) -> list[str]:
    """Markdown rows: locked actuator, angle, feasible, theta, the free deflection, on the wall, the growth rate
    (:func:`growth_rate`), why not."""
    rows = []
    for locked, points in fmap.items():
        other = "delta_c" if locked == "fin" else "delta_f"
        for angle, t in points:
            deg = math.degrees(angle)
            if abs(deg / every_deg - round(deg / every_deg)) > 1e-9:
                continue
            if t is None:
                rows.append(f"| {locked} | {deg:g} | no | | | | | no level trim with \\|theta\\| <= 10 deg |")
            else:
                free = t.delta_c if locked == "fin" else t.delta_f
                rows.append(f"| {locked} | {deg:g} | {'yes' if t.feasible else 'no'} | {math.degrees(t.theta):.2f} | "
                            f"{other} = {math.degrees(free):.2f} | {'yes' if t.on_wall else 'no'} | "
                            f"{growth_rate(scenario, t, locked):.2f} | {t.reason} |")
    return rows


def plot_map(fmap, scenario, path: Path) -> Path:
    """The map: per locked actuator, the trim's pitch and the free deflection against the lock angle."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    limits = _limits(scenario)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (locked, points) in zip(axes, fmap.items()):
        other = "cavitator" if locked == "fin" else "fin"
        for feasible, style in ((True, "o"), (False, "x")):
            sel = [(math.degrees(a), t) for a, t in points if t is not None and t.feasible == feasible]
            ax.plot([a for a, _ in sel], [math.degrees(t.delta_c if locked == "fin" else t.delta_f) for _, t in sel],
                    style, ms=4, color="C0", label=f"{other} deflection" + ("" if feasible else " (infeasible)"))
            ax.plot([a for a, _ in sel], [math.degrees(t.theta) for _, t in sel], style, ms=4, color="C1",
                    label="theta" + ("" if feasible else " (infeasible)"))
        none = [math.degrees(a) for a, t in points if t is None]
        ax.plot(none, [0.0] * len(none), "|", color="red", ms=10, label="no trim")
        if math.isfinite(limits[other]):
            for sign in (1, -1):
                ax.axhline(sign * math.degrees(limits[other]), color="C0", ls=":", lw=0.8)
        ax.set_xlabel(f"{locked} locked at [deg]")
        ax.set_ylabel("level-flight trim [deg]")
        ax.set_title(f"{locked} locked: the {other} and theta that hold level flight", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
