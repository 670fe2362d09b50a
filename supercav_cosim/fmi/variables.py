"""The FMI variables of a block's FMU, one table from the block's declarations.

Every variable of the FMU is a row of :func:`variables`: the block's parameters, then its inputs, then its
outputs, value references 0, 1, 2, ... in that order (the slave's value buffer is indexed by them, FMI 3.0's
``time`` follows them).  The table is the one source of what the FMU declares: the slave registers its
pythonfmu variables from it (:mod:`.slave`), and it renders the FMI 2.0 modelDescription.xml
(:mod:`.fmi2_description`), the FMI 3.0 one (:mod:`.fmi3_description`) and the native shim's
``resources/variables.tsv`` (:func:`native_table`).

This module runs inside the FMUs (the slave registers from it): standard library and ``model/`` only.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from ..model.blocks.block import Block
from ..model.specs import ParameterSpec, SignalSpec


@dataclass(frozen=True)
class Variable:
    """One variable of a block's FMU.

    ``kind`` is float, int or bool (FMI 2.0 Real, Integer, Boolean; FMI 3.0 Float64, Int32, Boolean);
    ``causality`` parameter, input or output; ``variability`` fixed (parameters), continuous or discrete (the
    outputs of a sampled block and Booleans are discrete); ``initial`` exact (parameters), calculated (outputs) or
    None (inputs); ``start`` the declared default or start value (an output's is where its buffer starts; it is
    calculated, so the modelDescription gives none); ``feedthrough`` the inputs an output depends on directly;
    ``window_flag`` the name of the Boolean parameter that enables the fault window whose onset or end this
    parameter is (an event source of the block), else None.
    """

    vr: int
    name: str
    kind: type
    causality: str
    variability: str
    initial: str | None
    description: str
    unit: str | None
    min: float | None
    max: float | None
    min_exclusive: bool
    allow_inf: bool
    start: Any
    feedthrough: tuple[str, ...]
    window_flag: str | None
    spec: ParameterSpec | SignalSpec


def _row(vr: int, spec: ParameterSpec | SignalSpec, causality: str, variability: str, initial: str | None,
         start: Any, feedthrough: tuple[str, ...] = ()) -> Variable:
    return Variable(vr, spec.name, spec.kind, causality, variability, initial, spec.description, spec.unit, spec.min,
                    spec.max, bool(getattr(spec, "min_exclusive", False)), bool(getattr(spec, "allow_inf", False)),
                    start, feedthrough, getattr(spec, "window_flag", None), spec)


def output_variability(block: type[Block], sig: SignalSpec) -> str:
    """discrete for a sampled block's outputs and for Booleans, continuous otherwise."""
    return "continuous" if sig.kind is float and not block.SAMPLED else "discrete"


def variables(block: type[Block]) -> list[Variable]:
    """The FMU variables of ``block``, in value-reference order: its parameters, its inputs, its outputs."""
    rows: list[Variable] = []
    for spec in block.PARAMETERS:
        rows.append(_row(len(rows), spec, "parameter", "fixed", "exact", spec.default))
    for sig in block.INPUTS:
        rows.append(_row(len(rows), sig, "input", "continuous" if sig.kind is float else "discrete", None, sig.start))
    for sig in block.OUTPUTS:
        rows.append(_row(len(rows), sig, "output", output_variability(block, sig), "calculated", sig.start,
                         tuple(block.FEEDTHROUGH.get(sig.name, ()))))
    return rows


#: what the native shim's table calls each kind
_TYPE_LETTERS = {float: "R", int: "I", bool: "B"}
#: the header line of resources/variables.tsv (the shim reads the version in it: fmi/native/shim_variables.c)
NATIVE_TABLE_HEADER = ("# supercav-cosim variable table 2: vr type causality feedthrough min_exclusive allow_inf min "
                       "max event name")


def _bound(x: float | None) -> str:
    """A bound in the shim's table: the double itself, ``-`` for none."""
    return "-" if x is None else repr(float(x))


def native_table(block: type[Block], guid: str | None = None) -> str:
    """``resources/variables.tsv``, the native shim's table of the FMU's variables: whether the block is sampled;
    with ``guid``, the FMU's GUID (FMI 3.0: instantiation token), which the shim checks at instantiation; then per
    value reference, in order, its type, causality, whether it is an output with direct feedthrough, the checks of
    its values (``min_exclusive``, ``allow_inf``, min, max; ``-`` for no bound), the value reference of the
    ``enabled`` flag of its fault window when it is an event source (the FMI 3.0 FMUs' events), else -1, and its
    name."""
    table = variables(block)
    vrs = {v.name: v.vr for v in table}
    rows = [NATIVE_TABLE_HEADER, f"sampled {int(block.SAMPLED)}"] + ([f"guid {guid}"] if guid else [])
    for v in table:
        if not re.fullmatch(r"[\w.\[\]]{1,127}", v.name):
            raise ValueError(f"{v.name}: names must be plain for the shim's table")
        event = vrs[v.window_flag] if v.window_flag is not None else -1
        rows.append("\t".join([str(v.vr), _TYPE_LETTERS[v.kind], v.causality,
                               str(int(v.causality == "output" and v.name in block.FEEDTHROUGH)),
                               str(int(v.min_exclusive)), str(int(v.allow_inf)), _bound(v.min), _bound(v.max),
                               str(event), v.name]))
    return "\n".join(rows) + "\n"


def has_events(block: type[Block]) -> bool:
    """True when ``block`` declares event sources (fault windows): its FMI 3.0 FMU has event mode and may return
    early from a step (fmi/native/fmi3_functions.c)."""
    return bool(block.event_sources())
