"""What scenario and campaign files share: their error (``FILE: KEY = VALUE: reason``), reading a TOML file and its
header, the dotted tables of ``--set`` assignments, and values checked against declarations."""
from __future__ import annotations

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
import math
from pathlib import Path
from typing import Any, Mapping

from ..model.parameters import LAWS
from ..model.specs import ParameterError, ParameterSpec


class ScenarioError(ValueError):
    """A bad scenario: ``str()`` is the one-line message ``FILE: KEY = VALUE: reason``."""

    def __init__(self, source: str, key: str, value: Any, reason: str):
        self.source, self.key, self.value, self.reason = source, key, value, reason
        super().__init__(f"{source}: {key} = {value!r}: {reason}" if key else f"{source}: {reason}")


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def number(source: str, key: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, key, value, "expected a number")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(source, key, value, "must be finite")
    if positive and value <= 0.0:
        raise ScenarioError(source, key, value, "must be > 0")
    return value


def checked_table(source: str, section: str, table: Mapping[str, ParameterSpec], given: Mapping[str, Any],
            rename: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Check the flat ``given`` values against ``table``; errors name ``section.key``."""
    values = {name: spec.default for name, spec in table.items()}
    for key, value in given.items():
        name = rename(key) if rename else key
        if name not in table:
            raise ScenarioError(source, f"{section}.{key}", value, "unknown key")
        try:
            values[name] = table[name].check(value)
        except ParameterError as e:
            raise ScenarioError(source, f"{section}.{key}", value, e.reason) from None
    return values


def set_override(raw: dict, assignment: str, source: str) -> None:
    """Apply ``key.path=value`` to the raw TOML dict; value is a TOML literal or a bare string."""
    if "=" not in assignment:
        raise ScenarioError(source, "--set", assignment, "expected KEY=VALUE")
    key, text = (s.strip() for s in assignment.split("=", 1))
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    *parents, leaf = key.split(".")
    table_at(raw, parents, lambda p: ScenarioError(source, "--set", assignment, f"{p} is not a table"))[leaf] = value


def table_at(raw: dict, parts: list[str], not_a_table) -> dict:
    """The table at the dotted path ``parts`` of the raw TOML dict, made where missing; ``not_a_table(part)``
    is the error to raise where a part holds a value instead."""
    node = raw
    for p in parts:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise not_a_table(p)
    return node


def read_toml(path: Path, source: str, error: type[ScenarioError]) -> tuple[str, dict]:
    """(text, table) of a scenario or campaign file; ``error`` (:class:`ScenarioError` or a subclass) names
    ``source`` when it cannot be read or is not TOML."""
    try:
        text = path.read_text(encoding="utf-8")
        return text, tomllib.loads(text)
    except OSError as e:
        raise error(source, "", None, f"cannot be read: {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise error(source, "", None, f"not valid TOML: {e}") from None


def read_header(raw: Mapping[str, Any], source: str, top_keys: set[str], error: type[ScenarioError],
                tables: bool) -> str:
    """The file's description, after its top-level keys are checked against ``top_keys`` (with ``tables``,
    every key but the description must hold a table)."""
    for k, v in raw.items():
        if k not in top_keys:
            raise error(source, k, v, f"unknown key (expected one of {sorted(top_keys)})")
        if tables and k != "description" and not isinstance(v, dict):
            raise error(source, k, v, "expected a table")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise error(source, "description", description, "expected a string")
    return description


def law_list(source: str, key: str, laws: Any, error: type[ScenarioError]) -> list[str]:
    """A law's name or a list of distinct law names (:data:`LAWS`), as a list."""
    if isinstance(laws, str):
        laws = [laws]
    if not isinstance(laws, list) or not laws or any(law not in LAWS for law in laws) or len(set(laws)) != len(laws):
        raise error(source, key, laws, f"expected a list of distinct names from {list(LAWS)}")
    return laws
