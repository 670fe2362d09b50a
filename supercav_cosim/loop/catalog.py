"""The shipped files and the default folders: the FMU slaves, the scenarios and campaigns (found by name or by
path, and listed by ``run --list``), and where a command writes by default.

The shipped inputs (the FMU slaves of ``fmu_src/``, the scenarios and campaigns of ``scenarios/``) sit at the
top of a checkout and inside the installed package (the wheel maps them to ``supercav_cosim/_shipped/``,
``pyproject.toml``); :func:`shipped_dir` finds them in either.  What a command writes (``build/``,
``results/``, ``docs/``) is relative to the folder it runs in, resolved when the command runs.

A scenario or campaign argument is a path when a file is there; otherwise it is the name of a shipped one
(``paper_step_faults``, ``fault_grid``; a trailing ``.toml`` is allowed).  What a run records is the argument
as given, relative to where the command ran, or the shipped name: never an absolute path the user did not
give (:func:`find`).
"""
from __future__ import annotations

import os
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: the installed package's copy of the shipped folders (absent in a checkout, where they sit beside the package)
_INSTALLED = PACKAGE_DIR / "_shipped"

#: default output folders, relative to the working directory of the command
BUILD_DIR = Path("build")
RESULTS_DIR = Path("results")
DOCS_DIR = Path("docs")


def shipped_dir(name: str) -> Path:
    """The shipped folder ``name`` (``"fmu_src"`` or ``"scenarios"``): the installed package's copy, else the
    checkout's."""
    installed = _INSTALLED / name
    return installed if installed.is_dir() else PACKAGE_DIR.parent / name


def fmu_src_dir() -> Path:
    """The pythonfmu slaves, one per FMU."""
    return shipped_dir("fmu_src")


def scenario_dir() -> Path:
    """The shipped scenarios (``*.toml``); their campaigns are in ``campaigns/`` below it."""
    return shipped_dir("scenarios")


def campaign_dir() -> Path:
    """The shipped campaigns (``*.toml``)."""
    return scenario_dir() / "campaigns"


KINDS = ("scenario", "campaign")


def shipped(kind: str) -> dict[str, Path]:
    """Name -> file of the shipped scenarios or campaigns (``kind``), sorted by name."""
    folder = scenario_dir() if kind == "scenario" else campaign_dir()
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def find(given: str | os.PathLike, kind: str) -> tuple[Path, str] | None:
    """(file, label) of a scenario or campaign argument, or None when it is neither a file nor a shipped name.

    The label is what results record: the argument as given when it names a file, else the shipped name.
    """
    path = Path(given)
    if path.is_file():
        return path, os.fspath(given)
    name = path.name[:-len(".toml")] if path.name.endswith(".toml") else path.name
    files = shipped(kind)
    if path.parent == Path(".") and name in files:
        return files[name], name
    return None


def label_of(path: Path, as_given: str) -> str:
    """The label of a file met through another file (a campaign's base scenario): the shipped name when it is a
    shipped scenario, otherwise ``as_given`` normalised (``a/../b.toml`` -> ``b.toml``), still relative to where
    the command ran when it was relative."""
    resolved = path.resolve()
    for name, file in shipped("scenario").items():
        if file.resolve() == resolved:
            return name
    return os.path.normpath(as_given)


def not_found(kind: str) -> str:
    """The reason given for an argument that is neither a file nor a shipped name."""
    return f"no such file, nor a shipped {kind} (shipped: {', '.join(shipped(kind))})"


def one_line(path: Path) -> str:
    """The first sentence of a scenario's or campaign's ``description``, on one line."""
    try:
        text = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return "(unreadable)"
    text = " ".join(str(text).split())
    end = text.find(". ")
    return text if end < 0 else text[:end + 1]


def listing() -> str:
    """The shipped scenarios and campaigns, a line each: name and one-line description."""
    lines = []
    for kind, command in (("scenario", "run NAME --out DIR"), ("campaign", "campaign NAME --out DIR")):
        files = shipped(kind)
        width = max((len(n) for n in files), default=0)
        lines.append(f"{kind}s (python -m supercav_cosim.{command}):")
        lines += [f"  {name:<{width}}  {one_line(path)}" for name, path in files.items()]
    return "\n".join(lines)
