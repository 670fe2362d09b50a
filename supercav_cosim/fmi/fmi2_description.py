"""The FMI 2.0 co-simulation modelDescription.xml of a block's FMU, from its variables table (:mod:`.variables`).

It declares everything the table holds: names, value references, descriptions, causality, variability,
``initial``, start values, units with their SI base units (and deg, deg/s display units), min/max, the outputs'
real dependencies (ModelStructure/Outputs) and InitialUnknowns, and the co-simulation capabilities the slaves
implement.  The text keeps the layout these FMUs' modelDescription has always had: pythonfmu's pretty-printed
XML (which its build still writes, and :func:`registered_variables` reads back to check the slave registered
the table), indented again with the declarations pythonfmu cannot write.
"""
from __future__ import annotations

import datetime
from typing import Any
from xml.dom import minidom
from xml.etree import ElementTree as ET

from .variables import Variable

#: unit -> SI base-unit exponents (FMI 2.0 BaseUnit attributes)
BASE_UNITS = {
    "1": {}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg/m3": {"kg": 1, "m": -3}, "1/m2": {"m": -2}, "1/rad2": {"rad": -2}, "s2/rad2": {"s": 2, "rad": -2},
    # the estimator's process noise: variance rates of white noise (docs/MODEL.md, "State estimation")
    "m2/s3": {"m": 2, "s": -3}, "rad2/s3": {"rad": 2, "s": -3}, "m2/s5": {"m": 2, "s": -5},
    "rad2/s5": {"rad": 2, "s": -5},
}
DISPLAY_UNITS = {"rad": ("deg", 57.29577951308232), "rad/s": ("deg/s", 57.29577951308232)}
#: FMI 2.0 type elements by the declarations' kinds
TYPES = {float: "Real", int: "Integer", bool: "Boolean"}


def real_text(x: float) -> str:
    """A Real attribute: the double itself (repr reads back as the same double), INF for infinity."""
    if x == float("inf"):
        return "INF"
    if x == float("-inf"):
        return "-INF"
    return repr(float(x))


def start_text(kind: type, value: Any) -> str:
    """A start attribute of a variable of ``kind``."""
    if kind is bool:
        return "true" if value else "false"
    if kind is int:
        return str(int(value))
    return real_text(float(value))


def add_units(unit_defs: ET.Element, units: set[str]) -> None:
    """A Unit element in ``unit_defs`` per unit, with its SI base units and its display unit (FMI 2.0 and 3.0
    write them alike)."""
    for u in sorted(units):
        ue = ET.SubElement(unit_defs, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[u].items()})
        if u in DISPLAY_UNITS:
            d, factor = DISPLAY_UNITS[u]
            ET.SubElement(ue, "DisplayUnit", name=d, factor=repr(factor))


def output_dependencies(table: list[Variable], key: dict[str, int]) -> list[tuple[Variable, dict[str, str]]]:
    """(output, its dependency attributes) per output of the table (its ``feedthrough``); ``key`` gives what a
    dependency is written as (FMI 2.0: the variable's 1-based index, FMI 3.0: its value reference).  An empty
    list says: no input (without the attribute, an output would depend on every variable)."""
    out = []
    for v in table:
        if v.causality == "output":
            attrs = {"dependencies": " ".join(str(key[d]) for d in v.feedthrough)}
            if v.feedthrough:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in v.feedthrough)
            out.append((v, attrs))
    return out


def _type_attributes(v: Variable, units: set[str]) -> dict[str, str]:
    attrs = {}
    if v.causality != "output":   # an output is calculated: no start
        attrs["start"] = start_text(v.kind, v.start)
    if v.unit and v.kind is float:
        attrs["unit"] = v.unit
        units.add(v.unit)
    for bound in ("min", "max"):
        value = getattr(v, bound)
        if value is not None:
            attrs[bound] = real_text(value) if v.kind is float else str(int(value))
    return attrs


def model_description2(table: list[Variable], model: str, guid: str, description: str, generation_tool: str,
                       version: str, author: str, license_: str, log_categories: dict[str, str],
                       default_experiment: tuple[float, float, float], needs_execution_tool: bool = False) -> bytes:
    """The FMI 2.0 modelDescription.xml of the FMU ``model`` whose variables are ``table`` (UTF-8, pretty-printed).

    Parameters
    ----------
    table : list of Variable
        The block's variables (:func:`~.variables.variables`).
    model, guid, description, generation_tool, version, author, license_
        The FMU's attributes (the model name is its model identifier).
    log_categories : dict
        Category name -> description.
    default_experiment : (start, stop, step)
        The DefaultExperiment, s.
    needs_execution_tool : bool
        True when the FMU runs on an interpreter the target must have (``--runtime system``).
    """
    stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model, "guid": guid, "generationTool": generation_tool,
        "generationDateAndTime": stamp, "variableNamingConvention": "structured", "description": description,
        "author": author, "license": license_, "version": version, "copyright": "supercav-cosim contributors"})
    ET.SubElement(root, "CoSimulation", {
        "needsExecutionTool": str(needs_execution_tool).lower(), "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "modelIdentifier": model,
        "canNotUseMemoryManagementFunctions": "true", "providesDirectionalDerivative": "false"})
    categories = ET.SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        ET.SubElement(categories, "Category", name=name, description=text)
    start, stop, step = default_experiment
    ET.SubElement(root, "DefaultExperiment", startTime=str(start), stopTime=str(stop), stepSize=str(step))
    variables = ET.SubElement(root, "ModelVariables")
    units: set[str] = set()
    for v in table:
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": v.name, "valueReference": str(v.vr), "description": v.description, "causality": v.causality,
            "variability": v.variability, **({"initial": v.initial} if v.initial else {})})
        ET.SubElement(sv, TYPES[v.kind], _type_attributes(v, units))
    structure = ET.SubElement(root, "ModelStructure")
    ET.SubElement(structure, "Outputs")
    # pythonfmu's layout (a tab-indented pretty print), then the parts it does not write, indented again
    root = ET.fromstring(minidom.parseString(ET.tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8"))
    unit_defs = ET.Element("UnitDefinitions")
    add_units(unit_defs, units)
    root.insert(1, unit_defs)   # right after CoSimulation
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    index = {v.name: v.vr + 1 for v in table}
    for v, attrs in output_dependencies(table, index):
        ET.SubElement(outputs, "Unknown", {"index": str(index[v.name]), **attrs})
        # during initialisation an output may depend on any parameter and input: no dependencies attribute
        ET.SubElement(initial, "Unknown", index=str(index[v.name]))
    return minidom.parseString(ET.tostring(root, encoding="unicode")).toprettyxml(indent="  ", encoding="UTF-8")


def registered_variables(xml: bytes) -> list[tuple[str, int, str, str]]:
    """(name, value reference, causality, variability) of each variable of a modelDescription.xml, in order:
    what pythonfmu's build wrote from the slave's registration, against which the build checks the table."""
    return [(sv.get("name"), int(sv.get("valueReference")), sv.get("causality"), sv.get("variability"))
            for sv in ET.fromstring(xml).iter("ScalarVariable")]
