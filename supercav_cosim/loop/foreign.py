"""A controller FMU that is not the project's, in the loop in place of ours: ``[fmus] controller = "X.fmu"`` with
a variable map ``[fmus.map.controller]`` (our signal = its variable), checked against its modelDescription before
anything runs.

The signals such a controller may take are the loop's: the measured states (the sensor block's outputs), the
servos' reported positions (the actuator block's, of the previous sample) and the reference (the reference
block's, :mod:`..model.blocks.reference_block`); it must give both commands.  A signal left out of the map is
taken by the FMU's variable of the same name when it has one (our own controller FMU needs no map), else not
connected.  Its parameters are set by their own names, from the scenario's ``[controller]`` table or ``--set
controller.<name>=value``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any, Mapping

from fmpy import read_model_description

from ..cosim.system import Connection
from ..model.blocks.block import Block
from ..model.blocks.reference_block import ReferenceBlock
from ..model.specs import SignalSpec
from .description import LOOP, LoopComponent, LoopDescription
from .toml_tables import ScenarioError, flatten

#: what a foreign controller may read: our signal -> its unit
INPUT_SIGNALS = {"z": "m", "theta": "rad", "w": "m/s", "q": "rad/s", "delta_f_meas": "rad", "delta_c_meas": "rad",
                 "z_d": "m", "theta_d": "rad", "w_d": "m/s", "q_d": "rad/s"}
#: what it must give
OUTPUT_SIGNALS = {"delta_f_cmd": "rad", "delta_c_cmd": "rad"}
#: the map's table in a scenario, and the component it maps
MAP_KEY = "map"
CONTROLLER = "controller"
#: the reference block's component (first in a loop with a foreign controller)
REFERENCE = LoopComponent("reference", ReferenceBlock, "ReferenceGenerator", "reference")
_REAL = ("Real", "Float64")
_RECORDED = _REAL + ("Boolean",)
_PARAMETER_TYPES = {"Real": float, "Float64": float, "Float32": float, "Integer": int, "Int32": int, "Int64": int,
                    "Enumeration": int, "Boolean": bool, "String": str}


@dataclass(frozen=True)
class ForeignController:
    """A checked foreign controller FMU: its file, model name and FMI version, the map (our signal -> its
    variable), its parameter values by its own names, and its recorded outputs."""

    fmu: Path
    model_name: str
    fmi_version: int
    mapping: Mapping[str, str]
    parameters: Mapping[str, Any] = field(default_factory=dict)
    outputs: tuple[tuple[str, str | None, type], ...] = ()   # (name, unit, float or bool)

    @property
    def block(self) -> type[Block]:
        """A block class with the FMU's connected inputs and recorded outputs: what the loop description checks
        its connections against and takes its columns from (it is never stepped: only the co-simulation runs it)."""
        inputs = [SignalSpec(var, f"{ours} (foreign)", INPUT_SIGNALS[ours]) for ours, var in self.mapping.items()
                  if ours in INPUT_SIGNALS]
        outputs = [SignalSpec(name, f"{self.model_name}: {name}", unit, kind=kind)
                   for name, unit, kind in self.outputs]
        return type(f"Foreign{self.model_name}", (Block,), {"INPUTS": inputs, "OUTPUTS": outputs})

    @cached_property
    def loop(self) -> LoopDescription:
        """:data:`~.description.LOOP` with this controller in place of ours and the reference block first (built
        once: a run asks for it for its parameters and for its system)."""
        return with_foreign_controller(self)


def with_foreign_controller(foreign: ForeignController, loop: LoopDescription = LOOP) -> LoopDescription:
    """``loop`` with ``foreign`` as its controller, wired by the map, and the reference block first."""
    theirs = foreign.mapping
    connections = []
    for c in loop.connections:
        if c.target == CONTROLLER:
            if c.input in theirs:
                connections.append(Connection(c.source, c.output, CONTROLLER, theirs[c.input]))
        elif c.source == CONTROLLER:
            connections.append(Connection(CONTROLLER, theirs[c.output], c.target, c.input))
        else:
            connections.append(c)
    connections += [Connection(REFERENCE.name, s.name, CONTROLLER, theirs[s.name])
                    for s in ReferenceBlock.OUTPUTS if s.name in theirs]
    components = [REFERENCE] + [LoopComponent(CONTROLLER, foreign.block, foreign.model_name, c.section)
                                if c.name == CONTROLLER else c for c in loop.components]
    return LoopDescription(tuple(components), tuple(connections))


def _unit(v) -> str | None:
    unit = getattr(v, "unit", None) or (getattr(v, "declaredType", None) and v.declaredType.unit)
    return unit or None


def load_foreign(fmu: Path, given_map: Any, given_parameters: Mapping[str, Any], source: str,
                 at: str = "fmus.controller") -> ForeignController:
    """Check ``fmu`` (FMI 2.0 or 3.0 co-simulation), the map ``given_map`` (our signal -> its variable) and the
    parameter values ``given_parameters`` (its names) against its modelDescription.

    Raises
    ------
    ScenarioError
        One line naming the key and what is missing or wrong: an unknown signal of ours, a variable it does not
        have, of the wrong causality, type or unit, a command it does not give, a parameter it does not have or
        a value of the wrong type.
    """
    where = f"fmus.{MAP_KEY}.{CONTROLLER}"
    try:
        md = model_description(fmu)
    except Exception as e:  # noqa: BLE001 - fmpy raises many kinds for a file that is not an FMU
        raise ScenarioError(source, at, str(fmu), f"not an FMU: {e}") from None
    version = int(str(md.fmiVersion).split(".")[0])
    if md.coSimulation is None or version not in (2, 3):
        raise ScenarioError(source, at, str(fmu), f"expected an FMI 2.0 or 3.0 co-simulation FMU (it is FMI "
                            f"{md.fmiVersion}{'' if md.coSimulation else ', without co-simulation'})")
    if not isinstance(given_map, Mapping):
        raise ScenarioError(source, where, given_map, "expected a table: our signal = its variable")
    variables = {v.name: v for v in md.modelVariables}
    name = md.coSimulation.modelIdentifier
    mapping: dict[str, str] = {}
    for ours, theirs in given_map.items():
        if ours not in INPUT_SIGNALS and ours not in OUTPUT_SIGNALS:
            raise ScenarioError(source, f"{where}.{ours}", theirs, f"unknown signal (expected one of "
                                f"{sorted(INPUT_SIGNALS)} or {sorted(OUTPUT_SIGNALS)})")
        if not isinstance(theirs, str):
            raise ScenarioError(source, f"{where}.{ours}", theirs, "expected the FMU's variable name")
        mapping[ours] = theirs
    for ours in [*INPUT_SIGNALS, *OUTPUT_SIGNALS]:  # a variable of the same name and causality needs no map
        if ours not in mapping and ours in variables and variables[ours].causality == _causality(ours):
            mapping[ours] = ours
    for ours, unit in {**INPUT_SIGNALS, **OUTPUT_SIGNALS}.items():
        if ours not in mapping:
            if ours in OUTPUT_SIGNALS:
                raise ScenarioError(source, f"{where}.{ours}", None, f"missing: {name} must give {ours} ({unit}); "
                                    f"map it to one of its outputs")
            continue
        problem = _variable_problem(name, variables.get(mapping[ours]), mapping[ours], _causality(ours), unit)
        fed = [o for o in INPUT_SIGNALS if o in mapping and o != ours and mapping[o] == mapping[ours]]
        if ours in INPUT_SIGNALS and fed and not problem:
            problem = f"{name}'s input {mapping[ours]!r} is fed by {fed[0]} too: one signal per input"
        if problem:
            raise ScenarioError(source, f"{where}.{ours}", mapping[ours], problem)
    parameters = {key: _parameter(name, variables.get(key), key, value, source)
                  for key, value in given_parameters.items()}
    outputs = tuple((v.name, _unit(v), float if v.type in _REAL else bool) for v in md.modelVariables
                    if v.causality == "output" and v.type in _RECORDED)
    return ForeignController(Path(fmu), name, version, mapping, parameters, outputs)


def _variable_problem(name: str, v, theirs: str, causality: str, unit: str) -> str | None:
    """What is wrong with the FMU's variable ``v`` (named ``theirs``) as the map's ``causality`` signal in
    ``unit``, or None."""
    if v is None:
        return f"{name} has no variable {theirs!r}"
    if v.causality != causality:
        return f"{name}'s {theirs!r} has causality {v.causality!r}, expected {causality!r}"
    if v.type not in _REAL:
        return f"{name}'s {theirs!r} is of type {v.type}, expected a real (Real, Float64)"
    if _unit(v) is not None and _unit(v) != unit:
        return f"{name}'s {theirs!r} is in {_unit(v)!r}, expected {unit!r}"
    return None


def _parameter(name: str, v, key: str, value: Any, source: str) -> Any:
    """``value`` for the FMU's parameter ``v`` (named ``key``), checked against its type."""
    if v is None or v.causality != "parameter":
        raise ScenarioError(source, f"{CONTROLLER}.{key}", value, f"{name} has no parameter {key!r}")
    kind = _PARAMETER_TYPES.get(v.type)
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)
    else:
        ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
    if not ok:
        raise ScenarioError(source, f"{CONTROLLER}.{key}", value, f"{name}'s {key!r} is of type {v.type}")
    return value


def _causality(ours: str) -> str:
    return "output" if ours in OUTPUT_SIGNALS else "input"


def model_description(fmu: Path):
    """fmpy's modelDescription of ``fmu``, read once per file version (the scenario loader asks twice)."""
    return _read(str(fmu), Path(fmu).stat().st_mtime_ns)


@lru_cache(maxsize=32)
def _read(path: str, _mtime_ns: int):
    return read_model_description(path)


def parameter_names(fmu: Path) -> frozenset:
    """The names of ``fmu``'s parameters (to tell its keys in ``[controller]`` from ours)."""
    try:
        md = model_description(fmu)
    except Exception:  # noqa: BLE001 - load_foreign says what is wrong with the file
        return frozenset()
    return frozenset(v.name for v in md.modelVariables if v.causality == "parameter")


def foreign_from_raw(raw: dict, source: str, folder: Path, is_ours) -> tuple[ForeignController | None, str]:
    """The foreign controller a raw scenario names (``[fmus] controller`` with ``[fmus.map.controller]``), and the
    note that says what of the scenario does not apply to it ("" when there is none).

    Takes the map out of ``raw["fmus"]`` and the foreign FMU's parameters out of ``raw["controller"]`` (the keys
    that are also our controller's parameters stay: ``is_ours(key)`` tells them; the reference and metrics are
    read from them), so that the rest of the scenario is checked as before."""
    fmus = raw.get("fmus")
    if not isinstance(fmus, dict) or MAP_KEY not in fmus:
        return None, ""
    maps = fmus.pop(MAP_KEY)
    if not isinstance(maps, dict) or set(maps) != {CONTROLLER}:
        raise ScenarioError(source, f"fmus.{MAP_KEY}", maps, f"expected one table, [fmus.{MAP_KEY}.{CONTROLLER}]")
    if not isinstance(fmus.get(CONTROLLER), str):
        raise ScenarioError(source, f"fmus.{CONTROLLER}", fmus.get(CONTROLLER),
                            f"[fmus.{MAP_KEY}.{CONTROLLER}] maps a controller FMU: name it (a path)")
    path = (folder / fmus[CONTROLLER]).resolve()
    if not path.is_file():
        raise ScenarioError(source, f"fmus.{CONTROLLER}", fmus[CONTROLLER], f"no such FMU ({path})")
    given = flatten(raw.get(CONTROLLER, {}))
    theirs = parameter_names(path)
    for key, value in given.items():
        if key not in theirs and not is_ours(key):
            raise ScenarioError(source, f"{CONTROLLER}.{key}", value,
                                f"neither a parameter of {path.name} nor of the project's controller")
    foreign = load_foreign(path, maps[CONTROLLER], {k: v for k, v in given.items() if k in theirs}, source)
    kept = {k: v for k, v in given.items() if is_ours(k)}
    raw[CONTROLLER] = {}
    for key, value in kept.items():
        *parents, leaf = key.split(".")
        node = raw[CONTROLLER]
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    unused = [k for k in given if k not in theirs]
    laws = "laws" in (raw.get("simulation") or {})
    if not (laws or unused):
        return foreign, ""
    what = " and ".join(x for x in ("simulation.laws" if laws else "",
                                    f"{len(unused)} key(s) of [controller] (the project's laws' gains)" if unused
                                    else "") if x)
    label = source.split(" (with --set ")[0]
    return foreign, (f"{label}: the controller is {path.name} ({foreign.model_name}): {what} do not apply; one "
                     f"run, {foreign.model_name}.csv")
