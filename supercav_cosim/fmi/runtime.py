"""The interpreter an FMU runs on: bundled into the FMU (the default) or the building one, found on the target.

``bundled``: ``resources/python/`` holds this interpreter's shared library (stripped), exactly the part of the
standard library that the FMU's code imports (compiled, in ``lib/pythonXY.zip``, stored uncompressed so that
``zipimport`` needs no zlib to read it), the extension modules those imports need
(``lib/pythonX.Y/lib-dynload/``) and the shared libraries those need beyond the C library (zlib).  The native
shim loads them from there when the host process has no Python of its own; modelDescription.xml then says
``needsExecutionTool="false"``.  Which modules: the build imports the slave in a fresh, isolated interpreter,
runs it through a short life cycle (initialisation, steps, FMU state) and records every standard-library
module that was loaded.

``system``: ``resources/python.cfg`` records the building interpreter's library and home, which the target
must have at that path (or name with SUPERCAV_FMU_LIBPYTHON / SUPERCAV_FMU_PYTHONHOME).
"""
from __future__ import annotations

import json
import py_compile
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from .errors import BuildError

RUNTIMES = ("bundled", "system")
#: libraries every Linux process has; anything else an extension module needs is bundled or the module left out
SYSTEM_LIBRARIES = ("linux-vdso", "libc.so", "libm.so", "ld-linux", "libpthread", "libdl", "librt")
#: libraries the bundle may carry for an extension module (their licences allow it; they need only libc)
BUNDLEABLE_LIBRARIES = ("libz.so",)
#: modules the slave imports only on paths the build's life cycle does not take (the shim's module loader), and
#: the codecs the interpreter may look up at start-up (the shim starts it in UTF-8 mode)
LAZY_IMPORTS = ("importlib.machinery", "importlib.util", "encodings.utf_8", "encodings.ascii", "encodings.latin_1",
                "encodings.utf_8_sig", "encodings.aliases")

_PROBE = r"""
import json, sys
resources, module, cls = sys.argv[1:4]
sys.path.insert(0, resources)
import importlib
slave_class = getattr(importlib.import_module(module), cls)
s = slave_class(instance_name="probe", resources=None)
s.setup_experiment(0.0)
s.enter_initialization_mode()
s.exit_initialization_mode()
for k in range(3):
    s.do_step(k * 1e-3, 1e-3)
s._fmu_state_from_bytes(s._fmu_state_to_bytes(s._get_fmu_state()))
for name in sys.argv[4:]:
    importlib.import_module(name)
print(json.dumps({n: getattr(getattr(m, "__spec__", None), "origin", None) for n, m in list(sys.modules.items())}))
"""


def _stdlib_dirs() -> list[Path]:
    paths = sysconfig.get_paths()
    return [Path(paths["stdlib"]).resolve(), Path(paths["platstdlib"]).resolve()]


def stdlib_imports(resources: Path, module: str, cls: str) -> dict[str, Path]:
    """Standard-library module name -> file, for every module the slave ``module.cls`` loads, start-up included."""
    r = subprocess.run([sys.executable, "-I", "-S", "-c", _PROBE, str(resources), module, cls, *LAZY_IMPORTS],
                       capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise BuildError(f"importing the slave {module} in a fresh interpreter failed: {r.stderr.strip()[-2000:]}")
    roots = _stdlib_dirs()
    out = {}
    for name, origin in json.loads(r.stdout.strip().splitlines()[-1]).items():
        if origin and origin not in ("built-in", "frozen"):
            path = Path(origin).resolve()
            if any(root in path.parents for root in roots) and "site-packages" not in path.parts:
                out[name] = path
    return out


def _needed_libraries(extension: Path) -> list[Path]:
    r = subprocess.run(["ldd", str(extension)], capture_output=True, text=True)
    libs = []
    for line in r.stdout.splitlines():
        parts = line.split()
        if not parts or any(parts[0].startswith(s) for s in SYSTEM_LIBRARIES):
            continue
        if "=>" in parts and len(parts) > parts.index("=>") + 1:
            libs.append(Path(parts[parts.index("=>") + 1]))
    return libs


def libpython() -> Path:
    """This interpreter's shared library."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    lib = Path(libdir) / soname
    if not lib.is_file():
        lib = Path(libdir) / (sysconfig.get_config_var("MULTIARCH") or "") / soname
    if not lib.is_file() or ".so" not in lib.name:
        raise BuildError(f"this Python ({sys.executable}) has no shared library ({lib}): the FMUs need a shared "
                         "build (pyenv with --enable-shared, Debian's, conda's)")
    return lib


def bundle(modules: dict[str, Path]) -> dict[str, bytes]:
    """The files of ``resources/python/`` for the modules ``modules`` (archive name -> content)."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    lib_dir = "resources/python/lib"
    zip_name = f"{lib_dir}/python{sys.version_info.major}{sys.version_info.minor}.zip"
    dynload = f"{lib_dir}/python{version}/lib-dynload"
    files: dict[str, bytes] = {}
    preload: list[str] = []
    roots = _stdlib_dirs()
    with tempfile.TemporaryDirectory(prefix="supercav_runtime_") as tmp:
        tmp = Path(tmp)
        stripped = tmp / libpython().name
        subprocess.run(["strip", "--strip-unneeded", "-o", str(stripped), str(libpython())], check=True)
        files[f"{lib_dir}/{libpython().name}"] = stripped.read_bytes()
        zpath = tmp / "stdlib.zip"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_STORED) as z:
            for _, path in sorted(modules.items()):
                if path.suffix == ".py":
                    root = next(r for r in roots if r in path.parents)
                    arc = path.relative_to(root).with_suffix(".pyc").as_posix()
                    pyc = tmp / "pyc" / arc
                    pyc.parent.mkdir(parents=True, exist_ok=True)
                    py_compile.compile(str(path), cfile=str(pyc), dfile=arc[:-1], doraise=True,
                                       invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
                    z.write(pyc, arc)
                elif path.suffix == ".so":
                    libs = _needed_libraries(path)
                    if all(any(lib.name.startswith(b) for b in BUNDLEABLE_LIBRARIES) for lib in libs):
                        small = tmp / path.name
                        subprocess.run(["strip", "--strip-unneeded", "-o", str(small), str(path)], check=True)
                        files[f"{dynload}/{path.name}"] = small.read_bytes()
                        for lib in libs:
                            arc = f"{lib_dir}/{lib.name}"
                            if arc not in files:
                                files[arc] = lib.resolve().read_bytes()
                                preload.append(f"python/lib/{lib.name}")
                    # else left out: the modules that import it do so optionally (bz2, lzma, uuid)
        files[zip_name] = zpath.read_bytes()
    files["resources/python.cfg"] = (
        "# The FMU's own Python runtime (resources/python), loaded when the host has no Python of its own.\n"
        f"runtime=bundled\nversion={version}\nlibpython=python/lib/{libpython().name}\nhome=python\n"
        f"preload={':'.join(preload)}\n").encode()
    return files


def system_config() -> bytes:
    """resources/python.cfg for ``--runtime system``: the building interpreter, found on the target."""
    return (f"# The Python interpreter this FMU's binary loads in a host without Python (Python "
            f"{sys.version_info.major}.{sys.version_info.minor}).\n"
            f"# Override with SUPERCAV_FMU_LIBPYTHON / SUPERCAV_FMU_PYTHONHOME.\n"
            f"runtime=system\nversion={sys.version_info.major}.{sys.version_info.minor}\n"
            f"libpython={libpython()}\nhome={sys.base_prefix}\n").encode()

