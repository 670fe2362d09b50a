"""Build the three FMUs:  python -m supercav_cosim.build [--out DIR]

Each FMU is built by pythonfmu from its slave in ``fmu_src/`` and then completed:

* the library modules the slave uses are vendored into ``resources/`` under a package name that carries the
  model and a hash of the sources (``_supercav_<model>_<hash>``), and the slave module gets the same suffix, so
  two FMUs, FMUs of different builds, and a host that has ``supercav_cosim`` imported itself never share module
  objects (a package shared by name would keep the search path of the first FMU loaded, which a host may
  already have deleted);
* ``binaries/linux64/<id>.so`` is the native shim (``native/fmu_shim.c``) that makes libpython available to any
  host and forwards to pythonfmu's export library, which sits beside it as ``<id>-pythonfmu.so``;
  ``resources/python.cfg`` names the interpreter the shim loads;
* modelDescription.xml gets what pythonfmu leaves out: units with base units, min/max, initial, output
  dependencies, InitialUnknowns, a DefaultExperiment, the FMU-state capabilities, a generation tool.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from . import __version__

PACKAGE_DIR = Path(__file__).resolve().parent
ROOT = PACKAGE_DIR.parent
FMU_SRC = ROOT / "fmu_src"
SHIM_SOURCE = PACKAGE_DIR / "native" / "fmu_shim.c"

#: slave file in fmu_src/ -> model identifier (the class name)
SLAVES = {
    "supercavitating_vehicle.py": "SupercavitatingVehicle",
    "adaptive_ftc_controller.py": "AdaptiveFTCController",
    "actuator_fault_injector.py": "ActuatorFaultInjector",
}
#: library modules the FMUs import (standard library only; no numpy inside an FMU)
FMU_MODULES = ["__init__.py", "parameters.py", "vehicle.py", "plant.py", "nominal.py", "reference.py",
               "control.py", "faults.py", "fmu_support.py"]

#: unit -> SI base-unit exponents (FMI 2.0 BaseUnit attributes)
BASE_UNITS = {
    "1": {}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg/m3": {"kg": 1, "m": -3},
}
DISPLAY_UNITS = {"rad": ("deg", 57.29577951308232), "rad/s": ("deg/s", 57.29577951308232)}


def source_hash() -> str:
    """Hash of everything that goes into an FMU: the vendored modules, the slaves and the shim."""
    h = hashlib.sha256()
    for p in [PACKAGE_DIR / m for m in FMU_MODULES] + [FMU_SRC / s for s in SLAVES] + [SHIM_SOURCE, Path(__file__)]:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:10]


def vendored_package(model: str, digest: str) -> str:
    """Name of the library package inside the FMU ``model``."""
    return f"_supercav_{model}_{digest}"


def fmu_paths(out: str | Path) -> dict[str, Path]:
    """Model identifier -> FMU path in ``out``."""
    return {model: Path(out) / f"{model}.fmu" for model in SLAVES.values()}


def fmus_are_current(out: str | Path) -> bool:
    """True when every FMU in ``out`` exists and was built from the current sources."""
    digest = source_hash()
    for model, path in fmu_paths(out).items():
        marker = f"resources/{vendored_package(model, digest)}/"
        if not path.is_file():
            return False
        try:
            with zipfile.ZipFile(path) as z:
                if not any(n.startswith(marker) for n in z.namelist()):
                    return False
        except zipfile.BadZipFile:
            return False
    return True


# ---------------------------------------------------------------------------------------------
# Native shim
# ---------------------------------------------------------------------------------------------
def _fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def compile_shim(dest: Path, real_library: str) -> None:
    """Compile the loader shim against this interpreter's headers (gcc)."""
    include = sysconfig.get_paths()["include"]
    cmd = ["gcc", "-shared", "-fPIC", "-O2", "-Wall", f'-DSHIM_REAL_LIBRARY="{real_library}"',
           f"-I{_fmi_headers()}", f"-I{include}", str(SHIM_SOURCE), "-o", str(dest), "-ldl", "-lpthread"]
    try:
        subprocess.run(cmd, check=True, capture_output=True, text=True)
    except FileNotFoundError:
        raise SystemExit("error: gcc not found: it is needed to compile the FMUs' native loader") from None
    except subprocess.CalledProcessError as e:
        raise SystemExit(f"error: compiling {SHIM_SOURCE} failed:\n{e.stderr}") from None


def python_runtime_config() -> str:
    """resources/python.cfg: the libpython and home of the interpreter building the FMU."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    lib = Path(libdir) / soname
    if not lib.is_file():
        multiarch = sysconfig.get_config_var("MULTIARCH") or ""
        alt = Path(libdir) / multiarch / soname
        lib = alt if alt.is_file() else Path(soname)
    return (f"# The Python interpreter this FMU's binary loads in a host without Python (Python "
            f"{sys.version_info.major}.{sys.version_info.minor}).\n"
            f"# Override with SUPERCAV_FMU_LIBPYTHON / SUPERCAV_FMU_PYTHONHOME.\n"
            f"libpython={lib}\nhome={sys.base_prefix}\n")


# ---------------------------------------------------------------------------------------------
# modelDescription.xml
# ---------------------------------------------------------------------------------------------
def _fmt(x: float) -> str:
    if x == float("inf"):
        return "INF"
    if x == float("-inf"):
        return "-INF"
    return repr(float(x))


def complete_model_description(xml: bytes, slave_class) -> bytes:
    """Add units, bounds, initial, dependencies, InitialUnknowns and capabilities to pythonfmu's XML."""
    root = ET.fromstring(xml)
    root.set("generationTool", f"supercav-cosim {__version__} (PythonFMU 0.7.0)")
    root.set("copyright", "supercav-cosim contributors")
    cs = root.find("CoSimulation")
    for k, v in {"needsExecutionTool": "true", "canHandleVariableCommunicationStepSize": "true",
                 "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
                 "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
                 "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}.items():
        cs.set(k, v)

    specs = {s.name: s for s in slave_class.PARAMETERS}
    signals = {s.name: s for s in slave_class.INPUTS + slave_class.OUTPUTS}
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
            typ.set("start", _fmt(float(typ.get("start"))))
        if sv.get("causality") == "output":
            sv.set("initial", "calculated")
        elif sv.get("causality") == "parameter":
            sv.set("initial", "exact")

    # UnitDefinitions go right after CoSimulation
    unit_defs = ET.Element("UnitDefinitions")
    for u in sorted(units):
        ue = ET.SubElement(unit_defs, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[u].items()})
        if u in DISPLAY_UNITS:
            d, factor = DISPLAY_UNITS[u]
            ET.SubElement(ue, "DisplayUnit", name=d, factor=repr(factor))
    root.insert(list(root).index(cs) + 1, unit_defs)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for sig in slave_class.OUTPUTS:
        deps = slave_class.FEEDTHROUGH.get(sig.name, [])
        attrs = {"index": str(index[sig.name]), "dependencies": " ".join(str(index[d]) for d in deps)}
        if deps:
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
        ET.SubElement(outputs, "Unknown", attrs)
        # during initialisation an output may depend on any parameter and input: no dependencies attribute
        ET.SubElement(initial, "Unknown", index=str(index[sig.name]))
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")


# ---------------------------------------------------------------------------------------------
# Build
# ---------------------------------------------------------------------------------------------
def build_fmus(out: str | Path = ROOT / "build", quiet: bool = True) -> dict[str, Path]:
    """Build the three FMUs into ``out``; returns model identifier -> path."""
    digest = source_hash()
    built = {}
    for slave_file, model in SLAVES.items():
        built[model] = build_fmu(FMU_SRC / slave_file, out, digest)
        if not quiet:
            print(f"built {built[model]}")
    return built


def build_fmu(slave: str | Path, out: str | Path, digest: str | None = None) -> Path:
    """Build one FMU from a slave module written like those in ``fmu_src/`` (it imports ``supercav_cosim``
    and declares ``class Model(Fmi2Slave):``); the model identifier is the class name.  Returns its path."""
    import re
    from pythonfmu import FmuBuilder

    slave = Path(slave)
    src = slave.read_text(encoding="utf-8")
    found = re.search(r"^class (\w+)\(\s*Fmi2Slave\s*\)\s*:", src, re.MULTILINE)
    if not found:
        raise ValueError(f"{slave}: no 'class X(Fmi2Slave):' (pythonfmu finds the slave class by that pattern)")
    model = found.group(1)
    if digest is None:
        digest = hashlib.sha256(source_hash().encode() + src.encode()).hexdigest()[:10]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    export_lib = Path(sys.modules["pythonfmu"].__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"
    package = vendored_package(model, digest)
    module = f"{slave.stem}_{digest}"
    with tempfile.TemporaryDirectory(prefix="supercav_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / "src" / package  # beside the slave script: pythonfmu imports it from there
        pkg.mkdir(parents=True)
        for m in FMU_MODULES:
            shutil.copy2(PACKAGE_DIR / m, pkg / m)
        shim = tmp / "shim.so"
        compile_shim(shim, f"{model}-pythonfmu.so")
        script = pkg.parent / f"{module}.py"
        script.write_text(src.replace("supercav_cosim.", f"{package}."), encoding="utf-8")
        raw = Path(FmuBuilder.build_FMU(script, dest=tmp / "raw", project_files=[pkg]))
        sys.path.insert(0, str(pkg.parent))
        try:
            cls = getattr(_import_script(script), model)
        finally:
            # forget what building imported, so an FMU loaded into this process imports its own resources
            while str(pkg.parent) in sys.path:
                sys.path.remove(str(pkg.parent))
            for name in [n for n in sys.modules if n in (package, module) or n.startswith(package + ".")]:
                del sys.modules[name]
        final = out / f"{model}.fmu"
        partial = out / f".{model}.fmu.tmp"
        with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                name = item.filename
                if name.startswith("binaries/"):
                    continue  # replaced below: shim + export library, linux64 only
                data = zin.read(name)
                if name == "modelDescription.xml":
                    data = complete_model_description(data, cls)
                zout.writestr(name, data)
            zout.write(shim, f"binaries/linux64/{model}.so")
            zout.write(export_lib, f"binaries/linux64/{model}-pythonfmu.so")
            zout.writestr("resources/python.cfg", python_runtime_config())
        os.replace(partial, final)
    return final


def _import_script(script: Path):
    import importlib.util
    spec = importlib.util.spec_from_file_location(script.stem, script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_system_files(out: str | Path, scenario_path: str | Path, law: str, quiet: bool = True) -> tuple[Path, Path]:
    """SupercavLoop.ssp and OspSystemStructure.xml in ``out`` for one scenario and law (FMUs must be in out)."""
    from .master import loop_system
    from .scenario import load_scenario
    from .ssp import write_osp_config, write_ssp

    out = Path(out)
    scenario = load_scenario(scenario_path)
    if law not in scenario.laws:
        from .scenario import ScenarioError
        raise ScenarioError(str(scenario_path), "--law", law, f"the scenario's laws are {list(scenario.laws)}")
    if scenario.fmus:
        from .scenario import ScenarioError
        raise ScenarioError(str(scenario_path), "fmus", dict(scenario.fmus), "the system files use the built FMUs")
    system = loop_system(scenario, law, out)
    desc = f"{scenario.name}, law {law}: {scenario.description}".strip()
    ssp = write_ssp(out / "SupercavLoop.ssp", system, "SupercavLoop", scenario.start, scenario.stop, scenario.step,
                    " ".join(desc.split()))
    osp = write_osp_config(out / "OspSystemStructure.xml", system, scenario.start, scenario.stop, scenario.step)
    if not quiet:
        print(f"built {ssp}\nbuilt {osp}")
    return ssp, osp


DEFAULT_SCENARIO = ROOT / "scenarios" / "paper_step_faults.toml"


def main(argv: list[str] | None = None) -> int:
    from .scenario import ScenarioError

    p = argparse.ArgumentParser(prog="python -m supercav_cosim.build",
                                description="Build the FMUs, SupercavLoop.ssp and OspSystemStructure.xml.")
    p.add_argument("--out", default=str(ROOT / "build"), metavar="DIR", help="output folder (default: build/)")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), metavar="SCENARIO.toml",
                   help="scenario whose parameters the SSP and OSP files carry (default: paper_step_faults)")
    p.add_argument("--law", default="ftc", help="control law of the system files: ftc (default) or backstepping")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        from .scenario import load_scenario
        load_scenario(args.scenario)  # a bad scenario fails before anything is written
        build_fmus(args.out, quiet=args.quiet)
        write_system_files(args.out, args.scenario, args.law, quiet=args.quiet)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
