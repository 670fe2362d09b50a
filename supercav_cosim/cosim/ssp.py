"""System descriptions for other tools: an SSP 1.0 archive and an Open Simulation Platform configuration.

Both are written from the same :class:`~.system.System` the master runs, with lxml:

* ``SupercavLoop.ssp``: ``SystemStructure.ssd`` (components with their connectors, each bound to a parameter
  set with the scenario's values; the connections; a DefaultExperiment with the OSP fixed-step annotation that
  libcosim reads) and the FMUs in ``resources/``.  It validates against the SSP 1.0 schemas that fmpy ships.
* ``OspSystemStructure.xml`` beside the FMUs, the configuration format of DNV's libcosim.

Parameters equal to the FMU's own start value are left out of the parameter sets (the FMU has them), so no
infinity (the "no limit" defaults of the fault block) has to be written where some readers cannot parse it.
Connections are by connector name, never by value reference.

:func:`read_ssp` reads such an archive back into a System, so the project's master runs the same file.
"""
from __future__ import annotations

import math
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from lxml import etree

from .system import Component, Connection, System

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_ANNOTATION = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_CONFIG = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
# osp is declared on the root: libcosim's reader takes every child of osp:Algorithm, attributes included, for
# an algorithm, so the element itself must carry no xmlns attribute
NSMAP = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP_ANNOTATION}
SSD_FILE = "SystemStructure.ssd"


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


#: the SSP 1.0 type of an FMI variable type that is not one of SSP's (FMI 3.0's, an enumeration)
SSP_TYPES = {"Enumeration": "Integer", "Float64": "Real", "Int32": "Integer"}


def _value_text(kind: str, value: Any) -> str:
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(int(value)) if kind == "Integer" else str(value)


def non_default_parameters(fmu: Path, values: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """(name, FMI type, value) of the parameters whose value differs from the FMU's start value."""
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    out = []
    for name, value in values.items():
        v = by_name.get(name)
        if v is None or v.causality != "parameter":
            raise ValueError(f"{fmu.name} has no parameter {name!r}")
        kind = SSP_TYPES.get(v.type, v.type)
        start = v.start
        if kind == "Real":
            same = start is not None and float(start) == float(value)
            if not same and not math.isfinite(float(value)):
                raise ValueError(f"{name} = {value}: a non-finite parameter cannot be written to a parameter set")
        elif kind == "Boolean":
            same = start is not None and (str(start).lower() in ("true", "1")) == bool(value)
        else:
            same = start is not None and int(start) == int(value)
        if not same:
            out.append((name, kind, value))
    return out


def _connectors(parent, fmu: Path) -> None:
    md = read_model_description(str(fmu))
    connectors = etree.SubElement(parent, _q(SSD, "Connectors"))
    for v in md.modelVariables:
        if v.causality not in ("input", "output"):
            continue
        c = etree.SubElement(connectors, _q(SSD, "Connector"), name=v.name, kind=v.causality)
        kind = SSP_TYPES.get(v.type, v.type)
        t = etree.SubElement(c, _q(SSC, kind))
        if kind == "Real" and v.unit:
            t.set("unit", v.unit)


#: libcosim's fixed-step algorithm steps the FMUs on this many worker threads (its default: one).  The FMUs
#: run Python under one interpreter lock, so workers cannot step them in parallel; each step handed to a worker
#: and back costs two cross-core wake-ups, about 100 us on a 2-core machine (docs/PERFORMANCE.md).  With 0
#: libcosim steps them on the calling thread.  libcosim's OSP reader (OspSystemStructure.xml) has no such
#: setting; libcosimpy's ``from_ssp_file(path, step_size=...)`` ignores this annotation, ``from_ssp_file(path)``
#: honours it.
LIBCOSIM_WORKER_THREADS = 0
LIBCOSIM_WORKER_THREADS_WHY = (" numWorkerThreads=\"0\": libcosim steps the FMUs on its own thread. They run "
                               "Python under one interpreter lock, so worker threads cannot step them in parallel "
                               "and each step handed to a worker costs two cross-core wake-ups (about 100 us on 2 "
                               "cores). ")

#: Every component's parameter set has this name, so that Ecos, which groups the sets of all components by
#: name, sees one system-wide set (``init(parameter_set="scenario")``); libcosim takes each component's first.
PARAMETER_SET = "scenario"


def system_structure(system: System, name: str, start: float, stop: float, step: float,
                     description: str = "", fmu_paths: dict[str, str] | None = None) -> etree._Element:
    """The SystemStructure.ssd tree; FMU sources default to ``resources/<file name>``."""
    root = etree.Element(_q(SSD, "SystemStructureDescription"), nsmap=NSMAP, version="1.0", name=name,
                         generationTool="supercav-cosim")
    sysel = etree.SubElement(root, _q(SSD, "System"), name=name)
    if description:
        sysel.set("description", description)
    elements = etree.SubElement(sysel, _q(SSD, "Elements"))
    for comp in system.components:
        source = (fmu_paths or {}).get(comp.name, f"resources/{comp.fmu.name}")
        el = etree.SubElement(elements, _q(SSD, "Component"), name=comp.name, type="application/x-fmu-sharedlibrary",
                              source=source)
        _connectors(el, comp.fmu)
        params = non_default_parameters(comp.fmu, dict(comp.parameters))
        if params:
            bindings = etree.SubElement(el, _q(SSD, "ParameterBindings"))
            binding = etree.SubElement(bindings, _q(SSD, "ParameterBinding"))
            pv = etree.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = etree.SubElement(pv, _q(SSV, "ParameterSet"), version="1.0", name=PARAMETER_SET)
            plist = etree.SubElement(pset, _q(SSV, "Parameters"))
            for pname, kind, value in params:
                p = etree.SubElement(plist, _q(SSV, "Parameter"), name=pname)
                etree.SubElement(p, _q(SSV, kind), value=_value_text(kind, value))
    conns = etree.SubElement(sysel, _q(SSD, "Connections"))
    for c in system.connections:
        etree.SubElement(conns, _q(SSD, "Connection"), startElement=c.source, startConnector=c.output,
                         endElement=c.target, endConnector=c.input)
    de = etree.SubElement(root, _q(SSD, "DefaultExperiment"), startTime=repr(float(start)), stopTime=repr(float(stop)))
    annotations = etree.SubElement(de, _q(SSD, "Annotations"))
    ann = etree.SubElement(annotations, _q(SSC, "Annotation"), type="com.opensimulationplatform")
    alg = etree.SubElement(ann, _q(OSP_ANNOTATION, "Algorithm"))
    alg.append(etree.Comment(LIBCOSIM_WORKER_THREADS_WHY))
    etree.SubElement(alg, _q(OSP_ANNOTATION, "FixedStepAlgorithm"), baseStepSize=repr(float(step)),
                     numWorkerThreads=str(LIBCOSIM_WORKER_THREADS))
    return root


#: the system-level parameter set inside the archive, for readers that take parameters only as a set passed
#: to them (FMPy's simulate_ssp): ``read_ssv(ssp, resource=SYSTEM_PARAMETER_SET)``
SYSTEM_PARAMETER_SET = "resources/scenario.ssv"


def system_parameter_set(system: System) -> etree._Element:
    """An SSV ParameterSet of every component's non-default parameters, named ``<component>.<variable>``."""
    root = etree.Element(_q(SSV, "ParameterSet"), nsmap={"ssv": SSV, "ssc": SSC}, version="1.0", name=PARAMETER_SET)
    plist = etree.SubElement(root, _q(SSV, "Parameters"))
    for comp in system.components:
        for pname, kind, value in non_default_parameters(comp.fmu, dict(comp.parameters)):
            p = etree.SubElement(plist, _q(SSV, "Parameter"), name=f"{comp.name}.{pname}")
            etree.SubElement(p, _q(SSV, kind), value=_value_text(kind, value))
    return root


def write_ssp(path: str | Path, system: System, name: str, start: float, stop: float, step: float,
              description: str = "") -> Path:
    """Write the SSP archive: SystemStructure.ssd (each component bound to its parameter set), the FMUs in
    resources/, and the same parameters as one system-level set in :data:`SYSTEM_PARAMETER_SET`."""
    path = Path(path)
    root = system_structure(system, name, start, stop, step, description)
    partial = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_FILE, etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))
        z.writestr(SYSTEM_PARAMETER_SET, etree.tostring(system_parameter_set(system), xml_declaration=True,
                                                        encoding="UTF-8", pretty_print=True))
        for fmu in dict.fromkeys(c.fmu for c in system.components):
            z.write(fmu, f"resources/{fmu.name}")
    partial.replace(path)
    return path


def validate_ssd(ssd: bytes) -> list[str]:
    """Problems found by the SSP 1.0 XML schema (fmpy's copy); empty when valid."""
    import fmpy
    schema_file = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(schema_file)))
    doc = etree.fromstring(ssd)
    if schema.validate(doc):
        return []
    return [str(e) for e in schema.error_log]


def write_osp_config(path: str | Path, system: System, start: float, stop: float, step: float) -> Path:
    """OspSystemStructure.xml (libcosim); FMU sources relative to the file's folder."""
    path = Path(path)
    root = etree.Element(_q(OSP_CONFIG, "OspSystemStructure"), nsmap={None: OSP_CONFIG}, version="0.1")
    etree.SubElement(root, _q(OSP_CONFIG, "StartTime")).text = repr(float(start))
    etree.SubElement(root, _q(OSP_CONFIG, "EndTime")).text = repr(float(stop))
    etree.SubElement(root, _q(OSP_CONFIG, "BaseStepSize")).text = repr(float(step))
    etree.SubElement(root, _q(OSP_CONFIG, "Algorithm")).text = "fixedStep"
    sims = etree.SubElement(root, _q(OSP_CONFIG, "Simulators"))
    for comp in system.components:
        rel = Path(comp.fmu).resolve()
        try:
            source = str(rel.relative_to(path.parent.resolve()))
        except ValueError:
            source = rel.as_uri()
        sim = etree.SubElement(sims, _q(OSP_CONFIG, "Simulator"), name=comp.name, source=source,
                               stepSize=repr(float(step)))
        params = non_default_parameters(comp.fmu, dict(comp.parameters))
        if params:
            iv = etree.SubElement(sim, _q(OSP_CONFIG, "InitialValues"))
            for pname, kind, value in params:
                v = etree.SubElement(iv, _q(OSP_CONFIG, "InitialValue"), variable=pname)
                etree.SubElement(v, _q(OSP_CONFIG, kind), value=_value_text(kind, value))
    conns = etree.SubElement(root, _q(OSP_CONFIG, "Connections"))
    for c in system.connections:
        vc = etree.SubElement(conns, _q(OSP_CONFIG, "VariableConnection"))
        etree.SubElement(vc, _q(OSP_CONFIG, "Variable"), simulator=c.source, name=c.output)
        etree.SubElement(vc, _q(OSP_CONFIG, "Variable"), simulator=c.target, name=c.input)
    path.write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))
    return path


# ---------------------------------------------------------------------------------------------
def _parse_value(kind: str, text: str) -> Any:
    if kind == "Real":
        return float(text)
    if kind == "Integer":
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def read_ssp(path: str | Path, unzip_dir: str | Path | None = None):
    """(System, start, stop, step) from an SSP archive written by :func:`write_ssp` (or any SSP 1.0 whose
    components are FMUs with inline or .ssv parameter sets).  The archive is extracted to ``unzip_dir``."""
    path = Path(path)
    unzip_dir = Path(unzip_dir or tempfile.mkdtemp(prefix="supercav_ssp_"))
    with zipfile.ZipFile(path) as z:
        z.extractall(unzip_dir)
    root = etree.parse(str(unzip_dir / SSD_FILE)).getroot()
    ns = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP_ANNOTATION}
    comps = []
    for el in root.findall("ssd:System/ssd:Elements/ssd:Component", ns):
        params: dict[str, Any] = {}
        for binding in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", ns):
            pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", ns)
            if pset is None and binding.get("source"):
                pset = etree.parse(str(unzip_dir / binding.get("source"))).getroot()
            for p in pset.findall("ssv:Parameters/ssv:Parameter", ns) if pset is not None else []:
                typed = p[0]
                params[p.get("name")] = _parse_value(etree.QName(typed).localname, typed.get("value"))
        comps.append(Component(el.get("name"), unzip_dir / el.get("source"), params))
    conns = [Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", ns)]
    de = root.find("ssd:DefaultExperiment", ns)
    start = float(de.get("startTime", 0.0)) if de is not None else 0.0
    stop = float(de.get("stopTime")) if de is not None and de.get("stopTime") else None
    step_el = root.find(".//osp:FixedStepAlgorithm", ns)
    step = float(step_el.get("baseStepSize")) if step_el is not None else None
    return System(comps, conns), start, stop, step
