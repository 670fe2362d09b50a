import sys
from pathlib import Path

import pytest
from paths import ROOT, SCENARIOS  # noqa: F401 - SCENARIOS for the tests that import it from here

if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the loop, built once per test session from the current sources."""
    from supercav_cosim.loop_fmus import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmus3(tmp_path_factory):
    """The FMI 3.0 FMUs of the loop (``build --fmi 3``), built once per test session."""
    from supercav_cosim.loop_fmus import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmus3"), fmi_version=3)


@pytest.fixture(scope="session")
def fmus_of(request):
    """FMI version -> the loop's FMUs of that version (``fmus`` or ``fmus3``), each set built on first use."""
    fixtures = {2: "fmus", 3: "fmus3"}

    class Built(dict):
        def __missing__(self, version):
            self[version] = request.getfixturevalue(fixtures[version])
            return self[version]
    return Built()
