"""The FMI 3.0 co-simulation modelDescription.xml of a block's FMU, from its variables table (:mod:`.variables`).

The same declarations as the FMI 2.0 FMUs' (:mod:`.fmi2_description`): names, descriptions, units with their SI
base units and deg display units, bounds, start values, causality and variability, and the outputs'
dependencies.  The value references are the FMI 2.0 ones (the parameters, then the inputs, then the outputs,
from 0: the shim's value buffer is indexed by them), unique across all variables as FMI 3.0 requires; the one
``independent`` variable, ``time``, follows them.  ``build --fmi 3`` writes it into the FMI 3.0 FMUs, whose
native layer is ``native/fmi3_functions.c``.
"""
from __future__ import annotations

from xml.dom import minidom
from xml.etree import ElementTree as ET

from .fmi2_description import add_units, output_dependencies, real_text, start_text
from .variables import Variable

#: FMI 3.0 type elements by the declarations' kinds
TYPES = {float: "Float64", int: "Int32", bool: "Boolean"}


def _variable(parent: ET.Element, v: Variable, units: set) -> None:
    attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description, "causality": v.causality,
             "variability": v.variability}
    if v.initial:
        attrs["initial"] = v.initial
    if v.kind is float and v.unit:
        attrs["unit"] = v.unit
        units.add(v.unit)
    if v.kind is not bool:
        for bound in ("min", "max"):
            value = getattr(v, bound)
            if value is not None:
                attrs[bound] = real_text(value) if v.kind is float else str(int(value))
    if v.causality != "output":   # an output is calculated: no start
        attrs["start"] = start_text(v.kind, v.start)
    ET.SubElement(parent, TYPES[v.kind], attrs)


def model_description3(table: list[Variable], model: str, instantiation_token: str, description: str,
                       generation_tool: str, version: str, author: str, license_: str,
                       log_categories: dict[str, str], default_experiment: tuple[float, float, float],
                       has_event_mode: bool = False, needs_execution_tool: bool = False) -> bytes:
    """The FMI 3.0 modelDescription.xml of the FMU ``model`` whose variables are ``table`` (UTF-8, pretty-printed).

    Parameters
    ----------
    table : list of Variable
        The block's variables (:func:`~.variables.variables`).
    model, instantiation_token, description, generation_tool, version, author, license_
        The FMU's attributes (the model name is its model identifier; the instantiation token plays FMI 2.0's
        GUID).
    log_categories : dict
        Category name -> description.
    default_experiment : (start, stop, step)
        The DefaultExperiment, s.
    has_event_mode : bool
        The CoSimulation element's ``hasEventMode`` and ``mightReturnEarlyFromDoStep``: the block has fault
        events (the actuator and sensor blocks: :func:`~.variables.has_events`).
    needs_execution_tool : bool
        True when the FMU runs on an interpreter the target must have.
    """
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": model, "instantiationToken": instantiation_token,
        "description": description, "author": author, "version": version, "copyright": "supercav-cosim contributors",
        "license": license_, "generationTool": generation_tool, "variableNamingConvention": "flat"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model, "needsExecutionTool": str(needs_execution_tool).lower(),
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
    ET.SubElement(root, "DefaultExperiment", startTime=real_text(start), stopTime=real_text(stop),
                  stepSize=real_text(step))
    variables = ET.SubElement(root, "ModelVariables")
    units: set[str] = set()
    for v in table:
        _variable(variables, v, units)
    time_vr = len(table)
    ET.SubElement(variables, "Float64", name="time", valueReference=str(time_vr), causality="independent",
                  variability="continuous", description="Simulation time", unit="s")
    units.add("s")
    add_units(unit_defs, units)
    structure = ET.SubElement(root, "ModelStructure")
    vrs = {v.name: v.vr for v in table}
    dependencies = output_dependencies(table, vrs)
    for v, attrs in dependencies:
        ET.SubElement(structure, "Output", {"valueReference": str(v.vr), **attrs})
    for v, _ in dependencies:
        # during initialisation an output may depend on any parameter and input: no dependencies attribute
        ET.SubElement(structure, "InitialUnknown", valueReference=str(v.vr))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")
