"""Packaging: one FMU built from a pythonfmu slave that names a block of ``model/``.

An FMU is built by pythonfmu from its slave and then completed:

* the code that runs inside the FMU is ``model/`` copied whole, plus the slave base ``fmi/slave.py``, in
  ``resources/`` under a package name that carries the model and a hash of the sources
  (``_supercav_<model>_<hash>``); the slave module gets the same suffix, and its ``supercav_cosim`` imports
  are renamed to that package (the only rewriting: the vendored modules import each other relatively).  So
  two FMUs, FMUs of different builds, and a host that has ``supercav_cosim`` imported itself never share
  module objects (a package shared by name would keep the search path of the first FMU loaded, which a host
  may already have deleted);
* ``binaries/linux64/<id>.so`` (FMI 3.0: ``binaries/x86_64-linux/``) is the native runtime
  (``native/fmu_shim.c``) that makes libpython available to any host and forwards to pythonfmu's export
  library, which sits beside it as ``<id>-pythonfmu.so``, linked with the version's function table
  (``native/fmi2_functions.c``, ``native/fmi3_functions.c``); ``resources/python.cfg`` names the interpreter
  the runtime loads;
* modelDescription.xml is completed from the block's declarations (:mod:`.model_description`), or for FMI 3.0
  written from them (:mod:`.model_description3`).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Iterable

from .. import __version__
from . import runtime as runtimes
from .errors import BuildError
from .model_description import complete_model_description
from .model_description3 import model_description3
from .slave import AUTHOR, LICENSE, LOG_CATEGORIES, PLATFORMS

PACKAGE_DIR = Path(__file__).resolve().parents[1]
MODEL_DIR = PACKAGE_DIR / "model"
NATIVE_DIR = Path(__file__).resolve().parent / "native"
#: the FMU runtime (interpreter loader, Python bridge, C-side values, state header: native/shim.h)
SHIM_SOURCE = NATIVE_DIR / "fmu_shim.c"
#: the function table and state machine of each FMI version, linked with the runtime into the FMU's binary
FUNCTION_TABLES = {2: NATIVE_DIR / "fmi2_functions.c", 3: NATIVE_DIR / "fmi3_functions.c"}
#: the FMI versions an FMU can be built for, and each one's platform folder for Linux x86-64 (the slave's, which
#: finds the runtime there)
FMI_VERSIONS = (2, 3)
PLATFORM_FOLDERS = dict(zip(FMI_VERSIONS, PLATFORMS))
#: what runs inside an FMU besides model/: the package markers and the slave base
RUNTIME_FILES = ["__init__.py", "fmi/__init__.py", "fmi/slave.py"]
#: the build's own code: a change to it changes what an FMU contains
BUILD_FILES = [Path(__file__).resolve(), *(Path(__file__).resolve().parent / name for name in
                                            ("model_description.py", "runtime.py", "model_description3.py")),
               SHIM_SOURCE, *FUNCTION_TABLES.values(), NATIVE_DIR / "shim.h"]
#: pythonfmu finds the slave class by this literal pattern in the slave module's source
SLAVE_CLASS = re.compile(r"^class (\w+)\(\s*Fmi2Slave\s*\)\s*:", re.MULTILINE)
#: an import line of the project's package, renamed to the vendored package
PROJECT_IMPORT = re.compile(r"^(\s*(?:from|import)\s+)supercav_cosim\b", re.MULTILINE)


def vendored_files() -> list[tuple[Path, str]]:
    """(source file, path inside the vendored package) of everything an FMU carries: ``model/`` whole and
    :data:`RUNTIME_FILES`."""
    files = [(p, f"model/{p.name}") for p in sorted(MODEL_DIR.glob("*.py"))]
    return files + [(PACKAGE_DIR / rel, rel) for rel in RUNTIME_FILES]


#: extra compiler flags for the native shim, and another compiler than gcc, from the environment: the
#: sanitizer tests build FMUs with ``-fsanitize=address,undefined`` (tests/fmi/test_sanitizers.py), the fuzzer with
#: clang and its coverage (tests/fuzz/run.sh); part of the source hash, so such a build is another build
#: (another GUID)
SHIM_CFLAGS_VARIABLE, SHIM_CC_VARIABLE = "SUPERCAV_SHIM_CFLAGS", "SUPERCAV_SHIM_CC"


def _shim_cflags() -> list[str]:
    return os.environ.get(SHIM_CFLAGS_VARIABLE, "").split()


def _shim_cc() -> str:
    return os.environ.get(SHIM_CC_VARIABLE) or "gcc"


def source_hash(slaves: Iterable[Path], runtime: str = "bundled") -> str:
    """Hash of everything that goes into the FMUs of ``slaves``: the vendored code, the slaves, the build, the
    runtime choice, the shim's extra flags and the interpreter (its installation, so a virtual environment of
    it builds the same FMUs), never where the files are."""
    import pythonfmu
    h = hashlib.sha256(f"{runtime} {sys.version} {sys.base_prefix} pythonfmu {pythonfmu.__version__}".encode())
    if _shim_cflags() or _shim_cc() != "gcc":
        h.update(" ".join([_shim_cc(), *_shim_cflags()]).encode())
    for p in [src for src, _ in vendored_files()] + sorted(Path(s) for s in slaves) + BUILD_FILES:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:10]


def vendored_package(model: str, digest: str) -> str:
    """Name of the vendored package inside the FMU ``model``."""
    return f"_supercav_{model}_{digest}"


def fmu_guid(model: str, digest: str, fmi_version: int = 2) -> str:
    """The GUID (FMI 3.0: instantiation token) of the FMU ``model`` built from the sources whose hash is
    ``digest``: the same sources give the same GUID (a rebuild is the same FMU), any change gives another, and
    the FMI 3.0 FMU is another FMU than the FMI 2.0 one."""
    suffix = "" if fmi_version == 2 else f":fmi{fmi_version}"
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"supercav-cosim:{model}:{digest}{suffix}"))


def slave_model(slave: Path) -> str:
    """The model identifier of a slave module: the name of its ``class X(Fmi2Slave):``."""
    found = SLAVE_CLASS.search(Path(slave).read_text(encoding="utf-8"))
    if not found:
        raise BuildError(f"{slave}: no 'class X(Fmi2Slave):' (pythonfmu finds the slave class by that pattern)")
    return found.group(1)


def fmu_is_current(path: Path, model: str, digest: str, fmi_version: int = 2) -> bool:
    """True when ``path`` is an FMU of ``model`` for ``fmi_version`` built from the sources whose hash is
    ``digest``."""
    marker = f"resources/{vendored_package(model, digest)}/"
    binary = f"binaries/{PLATFORM_FOLDERS[fmi_version]}/{model}.so"
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            return binary in names and any(n.startswith(marker) for n in names)
    except (FileNotFoundError, zipfile.BadZipFile):
        return False


# ---------------------------------------------------------------------------------------------
# Native shim and interpreter configuration
# ---------------------------------------------------------------------------------------------
def _fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def compile_shim(dest: Path, real_library: str, fmi_version: int = 2) -> None:
    """Compile the FMU's binary against this interpreter's headers (gcc): the runtime and the function table of
    ``fmi_version`` (:data:`FUNCTION_TABLES`), which with the runtime's Python module is all it exports (the
    runtime's functions are hidden: shim.h); raises :class:`BuildError`."""
    include = sysconfig.get_paths()["include"]
    sources = [str(SHIM_SOURCE), str(FUNCTION_TABLES[fmi_version])]
    cmd = [_shim_cc(), "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-Wno-format-truncation",
           f'-DSHIM_REAL_LIBRARY="{real_library}"', *_shim_cflags(), f"-I{_fmi_headers()}", f"-I{include}",
           *sources, "-o", str(dest), "-ldl", "-lpthread"]
    try:
        subprocess.run(cmd, check=True, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"{_shim_cc()} not found: it is needed to compile the FMUs' native loader") from None
    except subprocess.CalledProcessError as e:
        raise BuildError(f"compiling {' and '.join(sources)} failed: {' '.join(e.stderr.split())}") from None


def variable_table(model_description: bytes, block: type, guid: str | None = None) -> str:
    """resources/variables.tsv, the native shim's table of the FMU's variables: per value reference, in order,
    its type, causality, whether it is an output with direct feedthrough, and the checks of its values
    (``min_exclusive``, ``allow_inf``, min, max; ``-`` for no bound), and for the onset or end of a fault window
    (``X.onset``, ``X.end`` beside a Boolean ``X.enabled``) the value reference of its ``enabled`` flag, else
    -1 (the FMI 3.0 FMUs' events), from the block's declarations; with ``guid``, first the FMU's GUID (FMI 3.0:
    instantiation token), which the runtime checks at instantiation."""
    from xml.etree import ElementTree as ET

    specs = {s.name: s for s in block.PARAMETERS + block.INPUTS + block.OUTPUTS}
    rows = ["# supercav-cosim variable table 2: "
            "vr type causality feedthrough min_exclusive allow_inf min max event name",
            f"sampled {int(block.SAMPLED)}"] + ([f"guid {guid}"] if guid else [])
    variables = sorted(ET.fromstring(model_description).iter("ScalarVariable"),
                       key=lambda v: int(v.get("valueReference")))
    vrs = {sv.get("name"): int(sv.get("valueReference")) for sv in variables}
    for expected, sv in enumerate(variables):
        vr, name = int(sv.get("valueReference")), sv.get("name")
        if vr != expected or not re.fullmatch(r"[\w.\[\]]{1,127}", name):
            raise BuildError(f"{name}: value references must run 0, 1, 2, ... and names be plain for the shim's table")
        spec = specs[name]
        bound = lambda x: "-" if x is None else repr(float(x))  # noqa: E731
        rows.append("\t".join([str(vr), sv[0].tag[0], sv.get("causality"), str(int(name in block.FEEDTHROUGH)),
                                str(int(getattr(spec, "min_exclusive", False))),
                                str(int(getattr(spec, "allow_inf", False))),
                                bound(spec.min), bound(spec.max), str(_window_flag(name, specs, vrs)), name]))
    return "\n".join(rows) + "\n"


def _window_enabled_flag(name: str, specs: dict):
    """The ``enabled`` flag (a Boolean parameter) of the fault window whose onset or end ``name`` is, or None."""
    stem, _, last = name.rpartition(".")
    flag = specs.get(f"{stem}.enabled")
    if last not in ("onset", "end") or flag is None or flag.kind is not bool or name not in specs:
        return None
    return flag


def _window_flag(name: str, specs: dict, vrs: dict[str, int]) -> int:
    """The value reference of :func:`_window_enabled_flag`, or -1."""
    flag = _window_enabled_flag(name, specs)
    return -1 if flag is None else vrs[flag.name]


def has_fault_windows(block: type) -> bool:
    """True when ``block`` declares a fault window (its FMI 3.0 FMU has event mode: fmi3_functions.c)."""
    specs = {s.name: s for s in block.PARAMETERS}
    return any(_window_enabled_flag(name, specs) is not None for name in specs)


def _fmi3_description(fmi2_description: bytes, block: type, model: str, guid: str, runtime: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of the FMU whose FMI 2.0 one is ``fmi2_description``: its attributes,
    log categories and default experiment, the block's declarations (:func:`.model_description3`)."""
    from xml.etree import ElementTree as ET

    root = ET.fromstring(fmi2_description)
    ex = root.find("DefaultExperiment")
    experiment = tuple(float(ex.get(k)) for k in ("startTime", "stopTime", "stepSize"))
    return model_description3(block, model, guid, root.get("description", ""), root.get("generationTool"),
                              __version__, AUTHOR, LICENSE, LOG_CATEGORIES, experiment,
                              has_event_mode=has_fault_windows(block), needs_execution_tool=runtime == "system")


# ---------------------------------------------------------------------------------------------
# Build
# ---------------------------------------------------------------------------------------------
def _import_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_BUNDLES: dict[frozenset, dict[str, bytes]] = {}


def build_fmu(slave: str | Path, out: str | Path, digest: str | None = None, runtime: str = "bundled",
              fmi_version: int = 2) -> Path:
    """Build one FMU from a slave module written like those in ``fmu_src/``.

    Parameters
    ----------
    slave : str or Path
        The slave module: it imports ``supercav_cosim`` and declares ``class Model(Fmi2Slave):`` with a
        ``block``; the model identifier is the class name.
    out : str or Path
        The folder the FMU is written to, as ``<Model>.fmu`` (created if missing).  The FMU is written beside
        it and renamed into place, so a failed build leaves the previous FMU or none.
    digest : str, optional
        The source hash to build under (:func:`source_hash`); by default that of this slave alone.
    runtime : {"bundled", "system"}
        Carry this interpreter's runtime in the FMU (:mod:`.runtime`), or record where it is on this machine.
    fmi_version : {2, 3}
        An FMI 2.0 co-simulation FMU (``binaries/linux64``), or an FMI 3.0 one (``binaries/x86_64-linux``, its
        modelDescription.xml from :mod:`.model_description3`, the native FMI 3.0 table of
        ``native/fmi3_functions.c``), of the same block, declarations and value references.

    Returns
    -------
    Path
        The FMU.

    Raises
    ------
    BuildError
        The slave has no slave class, the native shim could not be compiled, or this interpreter cannot be
        bundled (not a shared build).
    """
    from pythonfmu import FmuBuilder

    if runtime not in runtimes.RUNTIMES:
        raise BuildError(f"runtime {runtime!r}: expected one of {runtimes.RUNTIMES}")
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version!r}: expected one of {FMI_VERSIONS}")
    slave = Path(slave).resolve()
    model = slave_model(slave)
    digest = digest or source_hash([slave], runtime)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    export_lib = Path(sys.modules["pythonfmu"].__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"
    package = vendored_package(model, digest)
    module = f"{slave.stem}_{digest}"
    block = getattr(_import_module(slave, f"_supercav_build_{module}"), model).block
    with tempfile.TemporaryDirectory(prefix="supercav_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / "src" / package  # beside the slave script: pythonfmu imports it from there
        for src, rel in vendored_files():
            (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, pkg / rel)
        shim = tmp / "shim.so"
        compile_shim(shim, f"{model}-pythonfmu.so", fmi_version)
        script = pkg.parent / f"{module}.py"
        script.write_text(PROJECT_IMPORT.sub(rf"\g<1>{package}", slave.read_text(encoding="utf-8")), encoding="utf-8")
        try:
            raw = Path(FmuBuilder.build_FMU(script, dest=tmp / "raw", project_files=[pkg]))
        finally:
            # forget what pythonfmu imported, so an FMU loaded into this process imports its own resources
            while str(pkg.parent) in sys.path:
                sys.path.remove(str(pkg.parent))
            for name in [n for n in sys.modules if n in (package, module) or n.startswith(package + ".")]:
                del sys.modules[name]
        if runtime == "bundled":
            probe = tmp / "probe"
            with zipfile.ZipFile(raw) as zin:
                zin.extractall(probe, [n for n in zin.namelist() if n.startswith("resources/")])
            modules = runtimes.stdlib_imports(probe / "resources", module, model)
            key = frozenset(modules.items())
            if key not in _BUNDLES:
                _BUNDLES[key] = runtimes.bundle(modules)
            runtime_files = _BUNDLES[key]
        else:
            runtime_files = {"resources/python.cfg": runtimes.system_config()}
        final = out / f"{model}.fmu"
        partial = out / f".{model}.{os.getpid()}.fmu.tmp"  # several processes may build the same FMUs
        tool = f"supercav-cosim {__version__} (PythonFMU 0.7.0)"
        try:
            _write_fmu(raw, partial, model, block, tool, runtime, runtime_files, shim, export_lib,
                       fmu_guid(model, digest, fmi_version), fmi_version)
        except BaseException:
            partial.unlink(missing_ok=True)
            raise
        os.replace(partial, final)
    return final


def _write_fmu(raw: Path, partial: Path, model: str, block: type, tool: str, runtime: str,
               runtime_files: dict[str, bytes], shim: Path, export_lib: Path, guid: str, fmi_version: int) -> None:
    """pythonfmu's FMU ``raw`` completed: modelDescription (FMI 2.0, or FMI 3.0 in its place), the shim's
    table, binaries, the runtime."""
    platform = PLATFORM_FOLDERS[fmi_version]
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            name = item.filename
            if name.startswith("binaries/") or "__pycache__" in name:
                continue  # binaries replaced below: shim + export library, linux64 only
            data = zin.read(name)
            if name == "modelDescription.xml":
                data = complete_model_description(data, block, tool, needs_execution_tool=runtime == "system",
                                                  guid=guid, version=__version__)
                table = variable_table(data, block, guid)
                zout.writestr("resources/variables.tsv", table)
                if fmi_version == 3:
                    data = _fmi3_description(data, block, model, guid, runtime)
            zout.writestr(name, data)
        zout.write(shim, f"binaries/{platform}/{model}.so")
        zout.write(export_lib, f"binaries/{platform}/{model}-pythonfmu.so")
        for arc, content in runtime_files.items():
            zout.writestr(arc, content)
