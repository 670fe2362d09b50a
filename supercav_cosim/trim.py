"""Level-flight trims with one actuator locked: the feasibility map over the lock angle (docs/BEYOND.md).

    python -m supercav_cosim.trim [SCENARIO] [--step DEG] [--plot FILE.png]

For each actuator locked at each angle of its range (its magnitude limit in the scenario's actuator block, or
+-25 deg without one), the level-flight trim of :func:`~.model.trim.level_trim` with the other actuator within
its limit, for the scenario's plant (Table 1, planing model, envelope).  Prints a table; ``--plot`` draws the
map.  A lock case is feasible when such a trim exists at its angle (:func:`lock_is_feasible`).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .model.trim import LOCKABLE, Trim, level_trim
from .scenario import ScenarioError, load_scenario

DEFAULT_SCENARIO = "limits_step_faults"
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


def lock_is_feasible(scenario, locked: str, angle: float) -> bool:
    """Whether level flight can be held with ``locked`` held at ``angle`` (rad): a feasible trim exists."""
    trim = lock_trim(scenario, locked, angle)
    return trim is not None and trim.feasible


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


def table_rows(fmap: dict[str, list[tuple[float, Trim | None]]], every_deg: float = 5.0) -> list[str]:
    """Markdown rows: locked actuator, angle, feasible, theta, the free deflection, on the wall, why not."""
    rows = []
    for locked, points in fmap.items():
        other = "delta_c" if locked == "fin" else "delta_f"
        for angle, t in points:
            deg = math.degrees(angle)
            if abs(deg / every_deg - round(deg / every_deg)) > 1e-9:
                continue
            if t is None:
                rows.append(f"| {locked} | {deg:g} | no | | | | no level trim with \\|theta\\| <= 10 deg |")
            else:
                free = t.delta_c if locked == "fin" else t.delta_f
                rows.append(f"| {locked} | {deg:g} | {'yes' if t.feasible else 'no'} | {math.degrees(t.theta):.2f} | "
                            f"{other} = {math.degrees(free):.2f} | {'yes' if t.on_wall else 'no'} | {t.reason} |")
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


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.trim") -> int:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"a scenario file or a shipped name (default {DEFAULT_SCENARIO}): its plant and limits")
    p.add_argument("--step", type=float, default=1.0, metavar="DEG", help="lock-angle step, deg (default 1)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="also draw the map")
    args = p.parse_args(argv)
    if not (math.isfinite(args.step) and args.step > 0.0):
        print(f"error: --step = {args.step!r}: must be a finite number > 0", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    fmap = feasibility_map(scenario, args.step)
    print("| locked | angle [deg] | feasible | theta [deg] | free deflection [deg] | tail on the wall | why not |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(table_rows(fmap, args.step)))
    for locked, points in fmap.items():
        ranges = ", ".join(f"{math.degrees(a):g} to {math.degrees(b):g}" for a, b in feasible_ranges(points))
        print(f"{locked} locked: level flight can be held for lock angles {ranges or 'none'} deg")
    if args.plot:
        print(f"map: {plot_map(fmap, scenario, args.plot)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
