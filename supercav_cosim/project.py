"""Where the project's files are: the repository root and its folders (the application's defaults)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FMU_SRC = ROOT / "fmu_src"
BUILD_DIR = ROOT / "build"
SCENARIO_DIR = ROOT / "scenarios"
DOCS_DIR = ROOT / "docs"
