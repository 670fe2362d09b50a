"""An FMI 3.0 co-simulation modelDescription.xml from a block's declarations (issue 22, first part).

The same declarations as the FMI 2.0 FMUs' (:mod:`.model_description`): names, descriptions, units with their
SI base units and deg display units, bounds, start values, causality and variability, and the outputs'
dependencies.  The value references are the FMI 2.0 ones (the parameters, then the inputs, then the outputs,
from 0: the shim's value buffer is indexed by them), unique across all variables as FMI 3.0 requires; the one
``independent`` variable, ``time``, follows them.  ``build --fmi 3`` writes it into the FMI 3.0 FMUs
(:mod:`.build`), whose native layer is ``native/fmi3_functions.c``.
"""
from __future__ import annotations

from xml.dom import minidom
from xml.etree import ElementTree as ET

from ..model.blocks import Block
from ..model.specs import ParameterSpec, SignalSpec
from .model_description import _fmt, add_units, output_dependencies

#: FMI 3.0 type elements by the declarations' kinds
TYPES = {float: "Float64", int: "Int32", bool: "Boolean"}


def value_references(block: type[Block]) -> dict[str, int]:
    """Variable name -> value reference: the parameters, the inputs and the outputs from 0 (as in the FMI 2.0
    FMUs), then ``time``."""
    names = [s.name for s in block.PARAMETERS + block.INPUTS + block.OUTPUTS]
    return {name: vr for vr, name in enumerate(names + ["time"])}


def _start(kind: type, value) -> str:
    if kind is bool:
        return "true" if value else "false"
    if kind is int:
        return str(int(value))
    return _fmt(float(value))


def _variable(parent: ET.Element, spec: ParameterSpec | SignalSpec, vr: int, causality: str, variability: str,
              start, units: set) -> None:
    kind = spec.kind
    attrs = {"name": spec.name, "valueReference": str(vr), "description": spec.description, "causality": causality,
             "variability": variability}
    if causality == "output":
        attrs["initial"] = "calculated"
    elif causality == "parameter":
        attrs["initial"] = "exact"
    if kind is float and spec.unit:
        attrs["unit"] = spec.unit
        units.add(spec.unit)
    if kind is not bool:
        for bound in ("min", "max"):
            value = getattr(spec, bound)
            if value is not None:
                attrs[bound] = _fmt(value) if kind is float else str(int(value))
    if start is not None:
        attrs["start"] = _start(kind, start)
    ET.SubElement(parent, TYPES[kind], attrs)


def model_description3(block: type[Block], model_identifier: str, instantiation_token: str, description: str,
                       generation_tool: str, version: str, author: str, license_: str,
                       log_categories: dict[str, str], default_experiment: tuple[float, float, float],
                       has_event_mode: bool = False, needs_execution_tool: bool = False) -> bytes:
    """The FMI 3.0 modelDescription.xml of ``block``'s FMU (UTF-8, pretty-printed).

    Parameters
    ----------
    block : type[Block]
        Its PARAMETERS, INPUTS, OUTPUTS, SAMPLED and FEEDTHROUGH.
    model_identifier, instantiation_token, description, generation_tool, version, author, license_
        The FMU's attributes (the instantiation token plays FMI 2.0's GUID).
    log_categories : dict
        Category name -> description.
    default_experiment : (start, stop, step)
        The DefaultExperiment, s.
    has_event_mode : bool
        The CoSimulation element's ``hasEventMode`` and ``mightReturnEarlyFromDoStep``: the block has fault
        events (the actuator and sensor blocks: :func:`.build.has_fault_windows`).
    needs_execution_tool : bool
        True when the FMU runs on an interpreter the target must have.
    """
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": model_identifier, "instantiationToken": instantiation_token,
        "description": description, "author": author, "version": version, "copyright": "supercav-cosim contributors",
        "license": license_, "generationTool": generation_tool, "variableNamingConvention": "flat"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": str(needs_execution_tool).lower(),
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "canHandleVariableCommunicationStepSize": "true",
        "hasEventMode": str(has_event_mode).lower(), "providesIntermediateUpdate": "false",
        # the blocks with fault events return early at them when the importer allows it (fmi3_functions.c)
        "mightReturnEarlyFromDoStep": str(has_event_mode).lower()})
    unit_defs = ET.SubElement(root, "UnitDefinitions")
    categories = ET.SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        ET.SubElement(categories, "Category", name=name, description=text)
    start, stop, step = default_experiment
    ET.SubElement(root, "DefaultExperiment", startTime=_fmt(start), stopTime=_fmt(stop), stepSize=_fmt(step))

    vrs = value_references(block)
    variables = ET.SubElement(root, "ModelVariables")
    units: set[str] = set()
    for spec in block.PARAMETERS:
        _variable(variables, spec, vrs[spec.name], "parameter", "fixed", spec.default, units)
    for sig in block.INPUTS:
        _variable(variables, sig, vrs[sig.name], "input", "continuous" if sig.kind is float else "discrete",
                  sig.start, units)
    for sig in block.OUTPUTS:
        continuous = sig.kind is float and not block.SAMPLED
        _variable(variables, sig, vrs[sig.name], "output", "continuous" if continuous else "discrete", None, units)
    ET.SubElement(variables, "Float64", name="time", valueReference=str(vrs["time"]), causality="independent",
                  variability="continuous", description="Simulation time", unit="s")
    units.add("s")
    add_units(unit_defs, units)

    structure = ET.SubElement(root, "ModelStructure")
    for name, attrs in output_dependencies(block, vrs):
        ET.SubElement(structure, "Output", {"valueReference": str(vrs[name]), **attrs})
    for sig in block.OUTPUTS:
        # during initialisation an output may depend on any parameter and input: no dependencies attribute
        ET.SubElement(structure, "InitialUnknown", valueReference=str(vrs[sig.name]))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")
