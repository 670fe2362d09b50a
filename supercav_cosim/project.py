"""Where the project's files are: what the package ships, and the folders a command writes to by default.

The shipped inputs (the FMU slaves of ``fmu_src/``, the scenarios and campaigns of ``scenarios/``) sit at the
top of a checkout and inside the installed package (the wheel maps them to ``supercav_cosim/_shipped/``,
``pyproject.toml``); :func:`shipped_dir` finds them in either.  What a command writes (``build/``,
``results/``, ``docs/``) is relative to the folder it runs in, resolved when the command runs.
"""
from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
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
