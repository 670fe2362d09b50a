"""The scenario's ``[metrics]`` table: the windows and tolerances metrics.json uses."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from .toml_tables import ScenarioError, number

SIGNALS = ("z", "theta", "w", "q")
#: Default recovery tolerances: the paper's 5e-4 m for z (Fig 9); for the others, about what Figs 11-16
#: show as "converged" (0.01 deg, 1 mm/s, 0.01 deg/s).
DEFAULT_TOLERANCE = {"z": 5e-4, "theta": 1.745e-4, "w": 1e-3, "q": 1.745e-4}


@dataclass(frozen=True)
class MetricsConfig:
    """Which windows and tolerances metrics.json uses."""

    windows: tuple[tuple[float, float], ...] = ()
    tolerance: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_TOLERANCE))


def metrics_config(source: str, table: Mapping[str, Any]) -> MetricsConfig:
    """The ``[metrics]`` table checked (errors name the file, the key and the value)."""
    windows = []
    tol = dict(DEFAULT_TOLERANCE)
    for k, v in table.items():
        if k == "windows":
            if not isinstance(v, list):
                raise ScenarioError(source, "metrics.windows", v, "expected a list of [t0, t1] pairs")
            for w in v:
                if not (isinstance(w, list) and len(w) == 2):
                    raise ScenarioError(source, "metrics.windows", w, "expected a [t0, t1] pair")
                t0 = number(source, "metrics.windows", w[0])
                t1 = number(source, "metrics.windows", w[1])
                if t1 <= t0:
                    raise ScenarioError(source, "metrics.windows", w, "need t0 < t1")
                windows.append((t0, t1))
        elif k == "tolerance":
            if not isinstance(v, dict):
                raise ScenarioError(source, "metrics.tolerance", v, "expected a table")
            for s, x in v.items():
                if s not in SIGNALS:
                    raise ScenarioError(source, f"metrics.tolerance.{s}", x, f"unknown signal (expected {SIGNALS})")
                tol[s] = number(source, f"metrics.tolerance.{s}", x, positive=True)
        else:
            raise ScenarioError(source, f"metrics.{k}", v, "unknown key (expected windows or tolerance)")
    return MetricsConfig(tuple(windows), tol)
