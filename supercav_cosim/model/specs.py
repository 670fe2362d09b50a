"""The declaration types: :class:`ParameterSpec` (a parameter) and :class:`SignalSpec` (an input or output).

Every parameter of every block is declared once, as a :class:`ParameterSpec` in :mod:`.parameters`; the
scenario loader checks TOML values against it, the FMU declares its FMI variables from it (name, unit,
description, min/max, start), and the equations' dataclasses take their defaults from it.  A block's
inputs and outputs are :class:`SignalSpec` lists in :mod:`.blocks`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping


class ParameterError(ValueError):
    """A parameter value that is out of range, of the wrong type, or unknown.

    ``name`` is the parameter's FMU/scenario name, ``value`` the offending value.
    """

    def __init__(self, name: str, value: Any, reason: str):
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"{name} = {value!r}: {reason}")


class EnvelopeError(ValueError):
    """The state left the region in which the model means anything (docs/MODEL.md, "Envelope").

    ``time`` (s) is the end of the step that left it; ``variable``, ``value`` and ``limit`` say how.
    """

    def __init__(self, time: float, variable: str, value: float, limit: float, why: str):
        self.time, self.variable, self.value, self.limit, self.why = time, variable, value, limit, why
        self.reason = f"{variable} = {value:.6g}, limit {limit:.6g} ({why})"
        super().__init__(f"left the model's envelope at t = {time!r} s: {self.reason}")


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a block.

    kind is ``float``, ``int`` or ``bool``.  ``choices`` maps the names of an enumeration to the
    integers that encode it in the FMU (FMI 2 Integer; many importers handle no Enumeration type).
    ``allow_inf`` admits +inf for a float (used where +inf means "no limit" or "never ends").
    ``min_exclusive`` makes ``min`` a strict bound.
    """

    name: str
    kind: type
    default: Any
    description: str
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    allow_inf: bool = False
    choices: Mapping[str, int] | None = None

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's kind, or raise :class:`ParameterError`."""
        if self.kind is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, int) and value in (0, 1):
                return bool(value)
            raise ParameterError(self.name, value, "expected a boolean")
        if self.kind is int:
            if self.choices is not None and isinstance(value, str):
                if value not in self.choices:
                    raise ParameterError(self.name, value, f"expected one of {sorted(self.choices)}")
                return self.choices[value]
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(self.name, value, "expected an integer")
            if self.choices is not None and value not in self.choices.values():
                raise ParameterError(self.name, value, f"expected one of {dict(self.choices)}")
            self._check_range(value)
            return value
        # float
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(self.name, value, "expected a number")
        value = float(value)
        if math.isnan(value):
            raise ParameterError(self.name, value, "NaN is not allowed")
        if math.isinf(value) and not (self.allow_inf and value > 0):
            raise ParameterError(self.name, value, "must be finite")
        self._check_range(value)
        return value

    def _check_range(self, value: float) -> None:
        if self.min is not None:
            if value < self.min or (self.min_exclusive and value == self.min):
                op = ">" if self.min_exclusive else ">="
                raise ParameterError(self.name, value, f"must be {op} {self.min:g}")
        if self.max is not None and value > self.max:
            raise ParameterError(self.name, value, f"must be <= {self.max:g}")

    def choice_name(self, code: int) -> str:
        """The enumeration name for an integer code."""
        assert self.choices is not None
        for key, val in self.choices.items():
            if val == code:
                return key
        raise ParameterError(self.name, code, f"expected one of {dict(self.choices)}")


def spec_table(specs: Iterable[ParameterSpec]) -> dict[str, ParameterSpec]:
    """Index specs by name, refusing duplicates."""
    table: dict[str, ParameterSpec] = {}
    for spec in specs:
        if spec.name in table:
            raise ValueError(f"duplicate parameter {spec.name}")
        table[spec.name] = spec
    return table


def checked_values(specs: Mapping[str, ParameterSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with ``values``, each checked; unknown names raise :class:`ParameterError`."""
    out = {name: spec.default for name, spec in specs.items()}
    for name, value in values.items():
        if name not in specs:
            raise ParameterError(name, value, "unknown parameter")
        out[name] = specs[name].check(value)
    return out


def prefixed(prefix: str, specs: Iterable[ParameterSpec], what: str = "") -> list[ParameterSpec]:
    """The same specs under ``prefix.name`` (e.g. the controller's ``nominal.V``)."""
    out = []
    for s in specs:
        desc = f"{what}{s.description}" if what else s.description
        out.append(ParameterSpec(**{**s.__dict__, "name": f"{prefix}.{s.name}", "description": desc}))
    return out


def unprefixed(prefix: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``values`` under ``prefix.``, with the prefix removed."""
    p = prefix + "."
    return {k[len(p):]: v for k, v in values.items() if k.startswith(p)}


@dataclass(frozen=True)
class SignalSpec:
    """An input or output of a block: its FMU variable name (also the CSV column after ``instance.``)."""

    name: str
    description: str
    unit: str | None = None
    kind: type = float
    min: float | None = None
    max: float | None = None
    start: Any = 0.0
