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
    ``min_exclusive`` makes ``min`` a strict bound.  ``window_flag``, on the onset or end of a fault window, names
    the Boolean parameter that enables the window: the time is an event source of its block (the master puts a
    communication point on it, an FMI 3.0 FMU returns early at it; ``Block.event_sources``).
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
    window_flag: str | None = None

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
        reason = real_value_error(self, value)
        if reason:
            raise ParameterError(self.name, value, reason)
        return value

    def _check_range(self, value: float) -> None:
        reason = _range_error(self, value)
        if reason:
            raise ParameterError(self.name, value, reason)

    def choice_name(self, code: int) -> str:
        """The enumeration name for an integer code."""
        assert self.choices is not None
        for key, val in self.choices.items():
            if val == code:
                return key
        raise ParameterError(self.name, code, f"expected one of {dict(self.choices)}")


def _range_error(spec: Any, value: float) -> str | None:
    """Why ``value`` is outside the declared [min, max] of ``spec`` (min strict with ``min_exclusive``)."""
    if spec.min is not None and (value < spec.min or (getattr(spec, "min_exclusive", False) and value == spec.min)):
        return f"must be {'>' if getattr(spec, 'min_exclusive', False) else '>='} {spec.min:g}"
    if spec.max is not None and value > spec.max:
        return f"must be <= {spec.max:g}"
    return None


def real_value_error(spec: Any, value: float) -> str | None:
    """Why a real ``value`` is refused for ``spec`` (a :class:`ParameterSpec`, or a :class:`SignalSpec` for an
    input), as an FMU receives it; None when it is taken.  NaN never; an infinity only +inf where ``allow_inf``
    says so; for a Boolean 0 or 1; else within [min, max].  The one rule: :meth:`ParameterSpec.check`, the
    slave's inputs and states (fmi/slave.py), and the FMUs' C side, whose variable table carries these same
    declarations (fmi/packaging.py; the property tests hold the C side to this function)."""
    if math.isnan(value):
        return "NaN is not allowed"
    if math.isinf(value) and not (getattr(spec, "allow_inf", False) and value > 0):
        return "must be finite"
    if spec.kind is bool:
        return None if value in (0.0, 1.0) else "expected a boolean"
    return _range_error(spec, value)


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
    """The same specs under ``prefix.name`` (e.g. the controller's ``nominal.V``), a window's flag with them."""
    out = []
    for s in specs:
        desc = f"{what}{s.description}" if what else s.description
        flag = None if s.window_flag is None else f"{prefix}.{s.window_flag}"
        out.append(ParameterSpec(**{**s.__dict__, "name": f"{prefix}.{s.name}", "description": desc,
                                    "window_flag": flag}))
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
