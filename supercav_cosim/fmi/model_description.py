"""modelDescription.xml completed after pythonfmu, from a block's declarations.

pythonfmu writes names, causality, variability, start values and descriptions.  What it leaves out is added
here: units with their SI base units (and deg, deg/s display units), min/max of the parameters and inputs,
``initial``, the real output dependencies (ModelStructure/Outputs) and InitialUnknowns, and the
co-simulation capabilities the slaves implement.
"""
from __future__ import annotations

from xml.dom import minidom
from xml.etree import ElementTree as ET

from ..model.blocks import Block

#: unit -> SI base-unit exponents (FMI 2.0 BaseUnit attributes)
BASE_UNITS = {
    "1": {}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg/m3": {"kg": 1, "m": -3}, "1/m2": {"m": -2}, "1/rad2": {"rad": -2}, "s2/rad2": {"s": 2, "rad": -2},
}
DISPLAY_UNITS = {"rad": ("deg", 57.29577951308232), "rad/s": ("deg/s", 57.29577951308232)}


def _fmt(x: float) -> str:
    if x == float("inf"):
        return "INF"
    if x == float("-inf"):
        return "-INF"
    return repr(float(x))


def add_units(unit_defs: ET.Element, units: set[str]) -> None:
    """A Unit element in ``unit_defs`` per unit, with its SI base units and its display unit (FMI 2.0 and 3.0
    write them alike)."""
    for u in sorted(units):
        ue = ET.SubElement(unit_defs, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[u].items()})
        if u in DISPLAY_UNITS:
            d, factor = DISPLAY_UNITS[u]
            ET.SubElement(ue, "DisplayUnit", name=d, factor=repr(factor))


def output_dependencies(block: type[Block], key: dict[str, int]) -> list[tuple[str, dict[str, str]]]:
    """(output name, its dependency attributes) per output of ``block`` (its FEEDTHROUGH); ``key`` gives what
    a dependency is written as (FMI 2.0: the variable's 1-based index, FMI 3.0: its value reference).  An
    empty list says: no input (without the attribute, an output would depend on every variable)."""
    out = []
    for sig in block.OUTPUTS:
        deps = block.FEEDTHROUGH.get(sig.name, [])
        attrs = {"dependencies": " ".join(str(key[d]) for d in deps)}
        if deps:
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
        out.append((sig.name, attrs))
    return out


def complete_model_description(xml: bytes, block: type[Block], generation_tool: str,
                               needs_execution_tool: bool = False, guid: str | None = None,
                               version: str | None = None) -> bytes:
    """pythonfmu's modelDescription.xml with units, bounds, initial, dependencies, InitialUnknowns and the
    capabilities added, from the declarations of ``block``.

    Parameters
    ----------
    xml : bytes
        The modelDescription.xml pythonfmu wrote for the slave of ``block``.
    block : type[Block]
        The block the FMU carries: its PARAMETERS, INPUTS, OUTPUTS and FEEDTHROUGH.
    generation_tool : str
        The ``generationTool`` attribute.
    needs_execution_tool : bool
        True when the FMU runs on an interpreter the target must have (``--runtime system``).
    guid : str, optional
        The FMU's GUID, in place of pythonfmu's (a random one per build).
    version : str, optional
        The FMU's ``version`` attribute: the package's (supercav_cosim.__version__, its one source).

    Returns
    -------
    bytes
        The completed XML, UTF-8, pretty-printed.
    """
    root = ET.fromstring(xml)
    root.set("generationTool", generation_tool)
    if guid is not None:
        root.set("guid", guid)
    if version is not None:
        root.set("version", version)
    root.set("copyright", "supercav-cosim contributors")
    cs = root.find("CoSimulation")
    for k, v in {"needsExecutionTool": "true" if needs_execution_tool else "false",
                 "canHandleVariableCommunicationStepSize": "true",
                 "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
                 "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
                 "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}.items():
        cs.set(k, v)

    specs = {s.name: s for s in block.PARAMETERS}
    signals = {s.name: s for s in block.INPUTS + block.OUTPUTS}
    variables = root.find("ModelVariables")
    index = {}
    units = set()
    for i, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = i
        typ = sv[0]
        spec = specs.get(name) or signals[name]
        if spec.unit and typ.tag == "Real":
            typ.set("unit", spec.unit)
            units.add(spec.unit)
        if spec.min is not None:
            typ.set("min", _fmt(spec.min) if typ.tag == "Real" else str(int(spec.min)))
        if spec.max is not None:
            typ.set("max", _fmt(spec.max) if typ.tag == "Real" else str(int(spec.max)))
        if "start" in typ.attrib and typ.tag == "Real":
            # the declaration's own value: pythonfmu writes 16 significant digits, which need not read back as
            # the same double (0.17453292519943295 became 0.1745329251994329)
            typ.set("start", _fmt(float(spec.default if name in specs else spec.start)))
        if sv.get("causality") == "output":
            sv.set("initial", "calculated")
        elif sv.get("causality") == "parameter":
            sv.set("initial", "exact")

    # UnitDefinitions go right after CoSimulation
    unit_defs = ET.Element("UnitDefinitions")
    add_units(unit_defs, units)
    root.insert(list(root).index(cs) + 1, unit_defs)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for name, attrs in output_dependencies(block, index):
        ET.SubElement(outputs, "Unknown", {"index": str(index[name]), **attrs})
        # during initialisation an output may depend on any parameter and input: no dependencies attribute
        ET.SubElement(initial, "Unknown", index=str(index[name]))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")
