"""FMU calls from native threads (tests/c_host/thread_host.c, pthreads), as libcosim and Ecos make them: two
instances stepped at the same time from two threads, and one instance stepped from alternating threads, give
what a sequential run gives, bit for bit; for the FMI 2.0 and the FMI 3.0 FMUs."""
import subprocess

import pytest
from fmi_helpers import FMI_VERSIONS, MODELS, build_c_host
from fmpy import extract, read_model_description

INPUTS = {"SupercavitatingVehicle": {"delta_f": 0.02, "delta_c": -0.01},
          "AdaptiveFTCController": {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02},
          "ActuatorFaultInjector": {"delta_f_cmd": 0.5, "delta_c_cmd": -0.3},
          "SensorFaultInjector": {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02},
          "ReferenceGenerator": {}}   # no inputs
assert set(INPUTS) == set(MODELS), "every FMU of the loop needs its inputs here"


@pytest.fixture(scope="module")
def thread_host(tmp_path_factory):
    return build_c_host(tmp_path_factory.mktemp("threads"), "thread_host.c", libs=("-ldl", "-lpthread"))


def _run(thread_host, fmu, unzipped, mode, steps=300, h=0.01):
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")]
    args = [f"{vr[n]}={v!r}" for n, v in INPUTS[md.coSimulation.modelIdentifier].items()]
    r = subprocess.run([str(thread_host), str(unzipped), md.coSimulation.modelIdentifier, md.guid, mode, str(steps),
                        repr(h), *args, "--", *map(str, outs)], capture_output=True, text=True, timeout=300,
                       env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stdout + r.stderr
    assert outs, "no Real output to compare"
    values, status = {}, {}
    for line in r.stdout.splitlines():
        parts = line.split()
        if parts[0] == "out":
            values.setdefault(parts[1], {})[int(parts[2])] = parts[3]
        elif parts[0] == "status":
            status[parts[1]] = int(parts[2])
    assert all(s == 0 for s in status.values()), (status, r.stderr)
    return values


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", list(INPUTS))
def test_threads_give_the_sequential_results_bit_for_bit(fmus_of, thread_host, model, version, tmp_path):
    fmus = fmus_of[version]
    unzipped = tmp_path / "fmu"
    extract(str(fmus[model]), str(unzipped))
    sequential = _run(thread_host, fmus[model], unzipped, "sequential")["a"]
    concurrent = _run(thread_host, fmus[model], unzipped, "concurrent")
    assert concurrent["a"] == sequential and concurrent["b"] == sequential
    assert _run(thread_host, fmus[model], unzipped, "alternating")["a"] == sequential
