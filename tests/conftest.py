import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the loop, built once per test session from the current sources."""
    from supercav_cosim.fmus import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmus"))
