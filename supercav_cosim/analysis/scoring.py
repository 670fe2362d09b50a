"""The fault-tolerance benchmark's score: its suites of fault classes and the score card of a controller over them
(docs/BENCHMARK.md).

A suite (``quick`` or ``full``) is a campaign per fault class in ``scenarios/benchmark/<suite>/<class>.toml``, each on
limits_step_faults; a controller's card is, per class, what its rows of the campaigns' tables (``cases.csv``) say:
the success rate with its Wilson interval, the worst and the median error, the IAE, the control effort, the
divergences and the cases that failed to run.  :data:`SCORING_VERSION` names the suites and these rules: a card
of another version is not comparable.
"""
from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..loop import catalog

#: the version of the suites and the scoring rules; raise it when either changes
SCORING_VERSION = "1"
SUITES = ("quick", "full")
#: the fault classes, in the card's order, with what each holds
CLASSES = {
    "nominal": "Nominal flight (no actuator fault)",
    "loss_of_effectiveness": "Loss of effectiveness and additive faults (41), (42)",
    "monte_carlo": "Monte Carlo: random faults and a plant +-5 % off the nominal model",
    "locked": "Locked actuators (lock-in-place, with (41), (42))",
    "sensors": "Sensor faults: depth bias, pitch noise (with (41), (42))",
}
#: what every class's rates hold for (the suites' base scenario, limits_step_faults), said beside each card
CONDITIONS = ("Flown on limits_step_faults: the paper's step to z = -1 m, h = 1 ms, fin +-25 deg and cavitator "
              "+-15 deg, both 200 deg/s, ideal servos (no servo dynamics), the true state measured (the sensors class "
              "alone adds a depth bias or pitch noise); the faults are each class's (docs/BENCHMARK.md).")
#: the error a case's success is judged on (the classes' [success] bound) and the card's error columns
ERROR_COLUMN = "max_abs_error[12,20].z"
IAE_COLUMN = "iae.z"
COMMANDS = {"fin": "controller.delta_f_cmd", "cavitator": "controller.delta_c_cmd"}
#: outcomes of a case that did not run to a result (the campaign runner's)
FAILED_OUTCOMES = ("error", "crashed", "timed out")


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default; Wilson, J. Amer. Statist. Assoc. 22, 1927)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def suite_campaigns(suite: str) -> dict[str, Path]:
    """Fault class -> its campaign file in the suite ``suite``."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r} (expected one of {SUITES})")
    folder = catalog.scenario_dir() / "benchmark" / suite
    return {name: folder / f"{name}.toml" for name in CLASSES}


def _number(row: Mapping[str, str], column: str) -> float | None:
    text = row.get(column)
    if text in (None, ""):
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def _stats(values: Sequence[float | None]) -> tuple[float | None, float | None]:
    """(worst, median) of the values that exist."""
    present = [v for v in values if v is not None]
    return (max(present), statistics.median(present)) if present else (None, None)


def card(rows: Sequence[Mapping[str, str]]) -> dict[str, Any]:
    """The card of one controller over ``rows`` (its rows of cases.csv, one per case).

    ``success_rate`` with its Wilson 95 % interval (``wilson``); ``worst_error`` and ``median_error``: max |z - z_d|
    over 12-20 s (m) over the cases whose run reached 12 s; ``median_iae``: of |z - z_d| over the run (m s);
    ``median_total_variation`` and ``median_time_at_magnitude_limit``, ``median_time_at_rate_limit`` per
    actuator: the commands' effort (rad, s); ``divergences``: runs whose vehicle left the model's envelope;
    ``failed``: cases that did not run to a result (error, crashed, timed out), by outcome.
    """
    n = len(rows)
    successes = sum(r.get("success") == "true" for r in rows)
    lo, hi = wilson(successes, n) if n else (0.0, 1.0)
    worst, median = _stats([_number(r, ERROR_COLUMN) for r in rows])
    effort: dict[str, dict[str, float | None]] = {}
    for actuator, column in COMMANDS.items():
        effort[actuator] = {key: _stats([_number(r, f"{key}.{column}") for r in rows])[1]
                            for key in ("total_variation", "time_at_magnitude_limit", "time_at_rate_limit")}
    return {"cases": n, "successes": successes, "success_rate": successes / n if n else None,
            "wilson": [lo, hi], "worst_error": worst, "median_error": median,
            "median_iae": _stats([_number(r, IAE_COLUMN) for r in rows])[1],
            "effort": effort, "divergences": sum(r.get("outcome") == "diverged" for r in rows),
            "failed": {o: sum(r.get("outcome") == o for r in rows) for o in FAILED_OUTCOMES}}


def scorecard(rows_by_class: Mapping[str, Sequence[Mapping[str, str]]], run: str, suite: str,
              controller: Mapping[str, Any]) -> dict[str, Any]:
    """The score card document (scorecard.json) of the run named ``run`` (an FMU's model name or a shipped law)
    in each class's rows."""
    classes = {name: card([r for r in rows if r.get("law") == run]) for name, rows in rows_by_class.items()}
    every = [r for rows in rows_by_class.values() for r in rows if r.get("law") == run]
    return {"benchmark": "supercav-cosim fault-tolerance benchmark", "scoring_version": SCORING_VERSION,
            "suite": suite, "controller": dict(controller), "classes": classes, "overall": card(every),
            "cases": {name: [{k: r.get(k) for k in ("case", "outcome", "success", "reason", ERROR_COLUMN)}
                             for r in rows if r.get("law") == run] for name, rows in rows_by_class.items()}}
