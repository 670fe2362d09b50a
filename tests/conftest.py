import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from paths import ROOT, SCENARIOS  # noqa: F401 - SCENARIOS for the tests that import it from here

if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# Hypothesis: example counts that fit the suite's time; SUPERCAV_HYPOTHESIS_PROFILE=nightly tries 20 times as many
settings.register_profile("suite", max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
settings.register_profile("nightly", max_examples=800, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
settings.load_profile(os.environ.get("SUPERCAV_HYPOTHESIS_PROFILE", "suite"))


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the loop, built once per test session from the current sources."""
    from supercav_cosim.loop.fmus import build_fmus
    return build_fmus(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmus3(tmp_path_factory):
    """The FMI 3.0 FMUs of the loop (``build --fmi 3``), built once per test session."""
    from supercav_cosim.loop.fmus import build_fmus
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


@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    """tests/c_host/fmu_host.c, a host with no Python in it, built once per test session."""
    from fmi_helpers import build_c_host
    return build_c_host(tmp_path_factory.mktemp("host"))
