"""The FMI tests that run in a C host, again: with the FMUs' shim built with AddressSanitizer and
UndefinedBehaviorSanitizer (``SUPERCAV_SHIM_CFLAGS``, fmi/packaging.py) and the hosts built with them.

The tests are the same functions as in test_fmus, test_fmi_call_sequences and test_threads, collected here with this
module's fixtures (sanitized FMUs and hosts) in place of theirs.  A sanitizer report fails a test: UBSan is
built not to recover (the host exits non-zero), ASan exits non-zero on its first report, LeakSanitizer at exit
(the interpreter's own allocations, never freed by design, are suppressed: tests/c_host/sanitizer_hooks.h),
and any report on a host's stderr fails the test even where the test expects the host to fail.
"""
import os
import subprocess
from pathlib import Path

import pytest
from fmi_helpers import build_c_host
from hypothesis import settings
from test_fmi_call_sequences import (  # noqa: F401 - collected here
    test_random_fmi_call_sequences_get_the_state_machines_answers,
    unzipped,
)
from test_fmus import (  # noqa: F401 - collected here
    test_controller_and_faults_run_in_a_c_host,
    test_nan_input_in_a_c_host_is_an_error_that_is_logged,
    test_plant_runs_in_a_c_host,
)
from test_threads import test_threads_give_the_sequential_results_bit_for_bit  # noqa: F401

from supercav_cosim.fmi.packaging import SHIM_CFLAGS_VARIABLE

#: 10 random call sequences an FMU here (conftest.py's "suite" profile: 40): a sanitized host runs about
#: 3 x slower.  SUPERCAV_HYPOTHESIS_PROFILE=nightly still runs 800.
settings.register_profile("sanitized", parent=settings.get_profile("suite"), max_examples=10)
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]
REPORTS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:", "UndefinedBehaviorSanitizer")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The loop's FMUs with a sanitized shim (another build: another GUID)."""
    from supercav_cosim.loop.fmus import build_fmus
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(SHIM_CFLAGS_VARIABLE, " ".join(SANITIZE))
        return build_fmus(tmp_path_factory.mktemp("sanitized_fmus"))


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    """The FMI 3.0 FMUs with a sanitized shim."""
    from supercav_cosim.loop.fmus import build_fmus
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(SHIM_CFLAGS_VARIABLE, " ".join(SANITIZE))
        return build_fmus(tmp_path_factory.mktemp("sanitized_fmus3"), fmi_version=3)


@pytest.fixture(scope="module")
def fmus_of(fmus, fmus3):
    """conftest's ``fmus_of`` with the sanitized FMUs of both versions (the thread test runs over both)."""
    return {2: fmus, 3: fmus3}


def _sanitized_host(tmp_path_factory, source: str, *libs: str) -> Path:
    return build_c_host(tmp_path_factory.mktemp("sanitized_host"), source, tuple(SANITIZE), ("-ldl", *libs))


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return _sanitized_host(tmp_path_factory, "fmu_host.c", "-lm")


@pytest.fixture(scope="module")
def thread_host(tmp_path_factory):
    return _sanitized_host(tmp_path_factory, "thread_host.c", "-lpthread")


@pytest.fixture(autouse=True)
def sanitizer_reports_fail(monkeypatch):
    """Every subprocess the tests start: a sanitizer report on its stderr fails the test."""
    real_run = subprocess.run

    def run(*args, **kwargs):
        r = real_run(*args, **kwargs)
        err = r.stderr.decode(errors="replace") if isinstance(r.stderr, bytes) else (r.stderr or "")
        if any(marker in err for marker in REPORTS):
            pytest.fail(f"sanitizer report from {args[0][0] if args else '?'}:\n{err[-4000:]}")
        return r
    monkeypatch.setattr(subprocess, "run", run)
    if os.environ.get("SUPERCAV_HYPOTHESIS_PROFILE", "suite") == "suite":
        monkeypatch.setenv("SUPERCAV_HYPOTHESIS_PROFILE", "sanitized")


def test_the_sanitized_shim_is_instrumented(fmus, c_host):
    """The FMUs here really carry a sanitized shim (its ASan symbols), so the tests above exercise it."""
    import zipfile
    with zipfile.ZipFile(fmus["SupercavitatingVehicle"]) as z:
        shim = z.read("binaries/linux64/SupercavitatingVehicle.so")
    assert b"__asan_report" in shim and b"__ubsan_handle" in shim


def test_a_sanitizer_report_fails_the_test(tmp_path):
    """The guard above works: a heap read past an allocation, in a host built like the others, fails."""
    source = tmp_path / "overflow.c"
    source.write_text("#include <stdlib.h>\nint main(int c, char **v) { (void)v; int *p = malloc(4 * sizeof *p);"
                      " int x = p[c + 3]; free(p); return x & 0; }\n")
    exe = tmp_path / "overflow"
    subprocess.run(["gcc", "-O0", *SANITIZE, str(source), "-o", str(exe)], check=True)
    with pytest.raises(pytest.fail.Exception, match="heap-buffer-overflow"):
        subprocess.run([str(exe)], capture_output=True, text=True)
