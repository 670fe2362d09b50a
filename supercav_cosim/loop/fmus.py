"""The FMUs of the loop (:data:`~.description.LOOP`): built from the slaves in ``fmu_src/``, and whether a
folder holds current ones."""
from __future__ import annotations

from pathlib import Path

from ..fmi.packaging import build_fmu, fmu_is_current, slave_model, source_hash
from .catalog import BUILD_DIR, fmu_src_dir


def slaves() -> list[Path]:
    """The slave modules in ``fmu_src/``, one per FMU."""
    return sorted(fmu_src_dir().glob("*.py"))


def fmu_paths(out: str | Path) -> dict[str, Path]:
    """Model identifier -> FMU path in ``out``."""
    return {slave_model(s): Path(out) / f"{slave_model(s)}.fmu" for s in slaves()}


def fmu_folder(fmi_version: int = 2) -> Path:
    """Where the FMUs of ``fmi_version`` are built by default: ``build/`` for FMI 2.0, ``build/fmi3/`` for
    FMI 3.0 (the same model identifiers, so the same file names)."""
    return BUILD_DIR if fmi_version == 2 else BUILD_DIR / f"fmi{fmi_version}"


def fmus_are_current(out: str | Path, runtime: str = "bundled", fmi_version: int = 2) -> bool:
    """True when every FMU in ``out`` exists and was built for ``fmi_version`` from the current sources with
    ``runtime``."""
    digest = source_hash(slaves(), runtime)
    return all(fmu_is_current(path, model, digest, fmi_version) for model, path in fmu_paths(out).items())


def build_fmus(out: str | Path = BUILD_DIR, quiet: bool = True, runtime: str = "bundled",
               fmi_version: int = 2) -> dict[str, Path]:
    """Build the FMUs into ``out``, one per slave in ``fmu_src/``.

    Parameters
    ----------
    out : str or Path
        The output folder (default ``build/``).
    quiet : bool
        Print nothing; otherwise one line per FMU built.
    runtime : {"bundled", "system"}
        Each FMU carries this interpreter's runtime (self-contained), or uses the one installed here
        (:mod:`.fmi.runtime`).
    fmi_version : {2, 3}
        FMI 2.0 or FMI 3.0 co-simulation FMUs (:func:`~.fmi.packaging.build_fmu`).

    Returns
    -------
    dict
        Model identifier -> FMU path.

    Raises
    ------
    supercav_cosim.fmi.packaging.BuildError
        An FMU could not be built (no gcc, a compile error).
    """
    digest = source_hash(slaves(), runtime)
    built = {}
    for slave in slaves():
        path = build_fmu(slave, out, digest, runtime, fmi_version)
        built[path.stem] = path
        if not quiet:
            print(f"built {path}")
    return built
