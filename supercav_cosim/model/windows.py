"""Fault windows and oscillations: the time shape every fault of the actuator block and the sensor block shares.

Each fault has its own window onset <= t < end (end = inf: permanent), switched on by its ``enabled`` flag; t is
the absolute simulation time, as printed in (41)-(42).  A periodic fault is offset + amplitude f(omega t + phase)
(:class:`Oscillation`; f = cos for the effectiveness (41), sin for the additive fault (42) and the sensor bias).
The onsets and ends are the blocks' event sources: the parameters declared with ``window_flag``
(:func:`~.parameters.window_specs`), on which the master puts communication points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .parameters import OSCILLATION_SPECS, WINDOW_SPECS, default_field
from .specs import ParameterError

#: A fault whose onset lies within this many seconds after t is treated as active at t, so that a host
#: whose time accumulates round-off (t = 4.999999999999 for 5) still switches at the intended point.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Window:
    """onset <= t < end, when enabled."""

    enabled: bool = default_field(WINDOW_SPECS, "enabled")
    onset: float = default_field(WINDOW_SPECS, "onset")
    end: float = default_field(WINDOW_SPECS, "end")

    def active(self, t: float) -> bool:
        return self.enabled and self.onset - TIME_TOLERANCE <= t < self.end - TIME_TOLERANCE


def window_times(windows) -> list[float]:
    """The onsets and finite ends of the enabled windows, sorted, once each: the master puts a communication
    point on each."""
    times = set()
    for w in windows:
        if w.enabled:
            times |= {w.onset} | ({w.end} if w.end < math.inf else set())
    return sorted(times)


@dataclass(frozen=True)
class Oscillation:
    """offset + amplitude f(omega t + phase)."""

    offset: float = default_field(OSCILLATION_SPECS, "offset")
    amplitude: float = default_field(OSCILLATION_SPECS, "amplitude")
    omega: float = default_field(OSCILLATION_SPECS, "omega")
    phase: float = default_field(OSCILLATION_SPECS, "phase")


def window_from_values(v: Mapping[str, Any], name: str, prefix: str = "") -> Window:
    """The window ``name`` (``rate_limit``, ``bias``, ``noise``, ...) from flat values of one actuator or signal;
    an end before the onset raises :class:`~.specs.ParameterError` naming ``prefix`` + ``name.end``."""
    w = Window(v[f"{name}.enabled"], v[f"{name}.onset"], v[f"{name}.end"])
    if w.end <= w.onset:
        raise ParameterError(f"{prefix}{name}.end", w.end, f"must be > {name}.onset = {w.onset:g}")
    return w


def oscillation_from_values(v: Mapping[str, Any], name: str) -> Oscillation:
    """The oscillation ``name`` (``effectiveness``, ``bias``) from flat values of one actuator or signal."""
    return Oscillation(v[f"{name}.offset"], v[f"{name}.amplitude"], v[f"{name}.omega"], v[f"{name}.phase"])
