"""Packaging: one FMU built from a pythonfmu slave that names a block of ``model/``.

An FMU is built by pythonfmu from its slave and then completed:

* the code that runs inside the FMU is ``model/`` copied whole, plus the slave base (:data:`SLAVE_FILES`), in
  ``resources/`` under a package name that carries the model and a hash of the sources
  (``_supercav_<model>_<hash>``); the slave module gets the same suffix, and its ``supercav_cosim`` imports
  are renamed to that package (the only rewriting: the vendored modules import each other relatively).  So
  two FMUs, FMUs of different builds, and a host that has ``supercav_cosim`` imported itself never share
  module objects (a package shared by name would keep the search path of the first FMU loaded, which a host
  may already have deleted);
* ``binaries/linux64/<id>.so`` (FMI 3.0: ``binaries/x86_64-linux/``) is the native shim
  (``native/shim_*.c``) that makes libpython available to any host and forwards to pythonfmu's export
  library, which sits beside it as ``<id>-pythonfmu.so``, linked with the version's function table
  (``native/fmi2_*.c``, ``native/fmi3_*.c``); ``resources/python.cfg`` names the interpreter
  the shim loads (the FMU's runtime: :mod:`.runtime`);
* modelDescription.xml (:mod:`.fmi2_description`, or for FMI 3.0 :mod:`.fmi3_description`) and
  ``resources/variables.tsv``, the native shim's table, are rendered from one table of the block's variables
  (:mod:`.variables`), which the slave also registers with pythonfmu; the build checks that pythonfmu's own
  modelDescription.xml (discarded) lists the same variables.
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
from .fmi2_description import model_description2, registered_variables
from .fmi3_description import model_description3
from .slave import PLATFORMS
from .variables import has_events, native_table, variables

PACKAGE_DIR = Path(__file__).resolve().parents[1]
MODEL_DIR = PACKAGE_DIR / "model"
NATIVE_DIR = Path(__file__).resolve().parent / "native"
#: the native shim, a file per job (interpreter loading, the Python bridge, logging, instances, values, serialized
#: states: native/shim.h says what the function tables call)
SHIM_SOURCES = sorted(NATIVE_DIR.glob("shim_*.c"))
#: the function table and state machine of each FMI version, linked with the shim into the FMU's binary
FUNCTION_TABLES = {2: sorted(NATIVE_DIR.glob("fmi2_*.c")), 3: sorted(NATIVE_DIR.glob("fmi3_*.c"))}
#: the FMI versions an FMU can be built for, and each one's platform folder for Linux x86-64 (the slave's, which
#: finds the runtime there)
FMI_VERSIONS = (2, 3)
PLATFORM_FOLDERS = dict(zip(FMI_VERSIONS, PLATFORMS))
#: what runs inside an FMU besides model/: the package markers and the slave base
SLAVE_FILES = ["__init__.py", "fmi/__init__.py", "fmi/slave.py", "fmi/slave_states.py", "fmi/state_machine.py",
               "fmi/variables.py"]
#: the build's own code: a change to it changes what an FMU contains
BUILD_FILES = [Path(__file__).resolve(), *(Path(__file__).resolve().parent / name for name in
                                            ("fmi2_description.py", "fmi3_description.py", "runtime.py")),
               *SHIM_SOURCES, *(f for table in FUNCTION_TABLES.values() for f in table),
               *sorted(NATIVE_DIR.glob("*.h"))]
#: pythonfmu finds the slave class by this literal pattern in the slave module's source
SLAVE_CLASS = re.compile(r"^class (\w+)\(\s*Fmi2Slave\s*\)\s*:", re.MULTILINE)
#: an import line of the project's package, renamed to the vendored package
PROJECT_IMPORT = re.compile(r"^(\s*(?:from|import)\s+)supercav_cosim\b", re.MULTILINE)


def vendored_files() -> list[tuple[Path, str]]:
    """(source file, path inside the vendored package) of everything an FMU carries: ``model/`` whole (its laws and
    blocks included) and :data:`SLAVE_FILES`."""
    files = [(p, f"model/{p.relative_to(MODEL_DIR).as_posix()}") for p in sorted(MODEL_DIR.rglob("*.py"))
             if "__pycache__" not in p.parts]
    return files + [(PACKAGE_DIR / rel, rel) for rel in SLAVE_FILES]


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
    sources = [str(p) for p in SHIM_SOURCES + FUNCTION_TABLES[fmi_version]]
    cmd = [_shim_cc(), "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-Wno-format-truncation",
           f'-DSHIM_REAL_LIBRARY="{real_library}"', *_shim_cflags(), f"-I{_fmi_headers()}", f"-I{include}",
           *sources, "-o", str(dest), "-ldl", "-lpthread"]
    try:
        subprocess.run(cmd, check=True, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"{_shim_cc()} not found: it is needed to compile the FMUs' native loader") from None
    except subprocess.CalledProcessError as e:
        raise BuildError(f"compiling {' and '.join(sources)} failed: {' '.join(e.stderr.split())}") from None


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
        modelDescription.xml from :mod:`.fmi3_description`, the native FMI 3.0 table of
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
    slave_class = getattr(_import_module(slave, f"_supercav_build_{module}"), model)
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
            _write_fmu(raw, partial, model, slave_class, tool, runtime, runtime_files, shim, export_lib,
                       fmu_guid(model, digest, fmi_version), fmi_version)
        except BaseException:
            partial.unlink(missing_ok=True)
            raise
        os.replace(partial, final)
    return final


def model_description(slave_class: type, model: str, guid: str, tool: str, runtime: str, fmi_version: int) -> bytes:
    """The modelDescription.xml of ``fmi_version`` of the FMU of ``slave_class`` (its block's variables table, its
    description, author, licence, log categories and default experiment)."""
    ex = slave_class.default_experiment
    arguments = (variables(slave_class.block), model, guid, slave_class.description, tool, __version__,
                 slave_class.author, slave_class.license, slave_class.log_categories,
                 (ex.start_time, ex.stop_time, ex.step_size))
    if fmi_version == 3:
        return model_description3(*arguments, has_event_mode=has_events(slave_class.block),
                                  needs_execution_tool=runtime == "system")
    return model_description2(*arguments, needs_execution_tool=runtime == "system")


def _check_registration(registered: bytes, block: type, model: str) -> None:
    """pythonfmu's modelDescription.xml (written from the slave's registration) lists the table's variables, with
    the same value references, causality and variability; raises :class:`BuildError` otherwise."""
    table = [(v.name, v.vr, v.causality, v.variability) for v in variables(block)]
    if registered_variables(registered) != table:
        raise BuildError(f"{model}: the variables the slave registered with pythonfmu are not its block's table")


def _write_fmu(raw: Path, partial: Path, model: str, slave_class: type, tool: str, runtime: str,
               runtime_files: dict[str, bytes], shim: Path, export_lib: Path, guid: str, fmi_version: int) -> None:
    """pythonfmu's FMU ``raw`` completed: modelDescription.xml and the shim's table from the block's variables
    table, the binaries, the runtime."""
    platform = PLATFORM_FOLDERS[fmi_version]
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            name = item.filename
            if name.startswith("binaries/") or "__pycache__" in name:
                continue  # binaries replaced below: shim + export library, linux64 only
            data = zin.read(name)
            if name == "modelDescription.xml":
                _check_registration(data, slave_class.block, model)
                zout.writestr("resources/variables.tsv", native_table(slave_class.block, guid))
                data = model_description(slave_class, model, guid, tool, runtime, fmi_version)
            zout.writestr(name, data)
        zout.write(shim, f"binaries/{platform}/{model}.so")
        zout.write(export_lib, f"binaries/{platform}/{model}-pythonfmu.so")
        for arc, content in runtime_files.items():
            zout.writestr(arc, content)
