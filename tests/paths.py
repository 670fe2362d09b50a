"""Where the tests find the repository's files: its root, defined once (conftest.py's ``root`` fixture is it too;
test_layers.py checks that no test module defines it again)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
