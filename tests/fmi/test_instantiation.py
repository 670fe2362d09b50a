"""Instantiation, both versions: no memory kept per instantiation, FMU folders whose URI must be encoded, and
instantiations refused with a message (a folder named with %20, another build's GUID)."""
import subprocess
import sys

import pytest
from fmi_helpers import FMI_VERSIONS, Instance, Instance3
from fmpy import extract, read_model_description

from supercav_cosim.cosim.status import FMI2_OK

# ---------------------------------------------------------------------------------------------
# Memory
# ---------------------------------------------------------------------------------------------
#: one cycle's life cycle calls, by FMI version (fmpy's FMU2Slave, FMU3Slave)
_CYCLE = {2: ("FMU2Slave", "f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()"),
          3: ("FMU3Slave", "f.instantiate(); f.enterInitializationMode(startTime=0.0)")}


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", ["SupercavitatingVehicle", "SensorFaultInjector"])
def test_instantiate_and_free_in_a_loop_keeps_memory_flat(fmus_of, tmp_path, model, version):
    """Measured before the fix: 11 KB a cycle (6.4 KB with C-side values), from pythonfmu's findClass running the
    slave module again on every fmi2Instantiate.  Budget: 1 KB a cycle (the issue's 10 MB for 10,000)."""
    slave, start = _CYCLE[version]
    script = tmp_path / "cycles.py"
    script.write_text("\n".join([
        "import gc, sys, tempfile",
        "from fmpy import extract, read_model_description",
        f"from fmpy.fmi{version} import {slave}",
        f"path = {str(fmus_of[version][model])!r}",
        "md = read_model_description(path); d = extract(path, tempfile.mkdtemp())",
        "def rss():",
        "    return int(open('/proc/self/statm').read().split()[1]) * 4096",
        "def cycle():",
        f"    f = {slave}(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,",
        "                  instanceName='x')",
        f"    {start}",
        "    f.exitInitializationMode()",
        "    for k in range(10): f.doStep(k * 1e-3, 1e-3)",
        "    f.terminate(); f.freeInstance()",
        "for _ in range(200): cycle()",
        "gc.collect(); before = rss()",
        "for _ in range(2000): cycle()",
        "gc.collect(); print(rss() - before)",
    ]))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    growth = int(r.stdout.split()[-1])
    assert growth <= 2000 * 1024, f"{growth / 2000:.0f} bytes a cycle"


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("folder", ["a b", "ü#x", "a%41b"])
def test_an_fmu_in_a_folder_whose_uri_must_be_encoded_instantiates(fmus_of, version, folder, tmp_path):
    """fmpy hands an FMI 2.0 FMU its resources as a percent-encoded URI (file:///.../%C3%BC%23x/resources);
    pythonfmu's export library decodes only %20, did not find its slave module and dereferenced a NULL class
    (a segmentation fault of the host, found while testing FMI 3.0; every folder here crashed it but "a b").
    The runtime now decodes the URI itself (FMI 3.0 passes a plain path)."""
    path = fmus_of[version]["SupercavitatingVehicle"]
    unzipped = extract(str(path), str(tmp_path / folder))
    inst = (Instance if version == 2 else Instance3)(path, unzip_dir=unzipped)
    if version == 2:
        inst.initialize()
        inst.fmu.doStep(0.0, 1e-3)
    else:
        inst.initialize()
        assert inst.step(0.0, 1e-3)[0] == FMI2_OK
    inst.free()


def _refused_instantiation(md, guid: str, unzipped: str, version: int) -> list[str]:
    """Instantiate the FMU unzipped in ``unzipped`` with ``guid`` through fmpy, which must fail; the messages it
    logged (an FMI 2.0 message is a format string, '%' doubled, which fmpy passes on unformatted)."""
    logged = []
    if version == 2:
        from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        fmu = FMU2Slave(guid=guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="x")
        logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: logged.append(message.decode()))
        callbacks = fmi2CallbackFunctions()
        callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = (
            logger, defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory)
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(callbacks=callbacks)
        return [m.replace("%%", "%") for m in logged]
    from fmpy.fmi3 import FMU3Slave
    fmu = FMU3Slave(guid=guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, message: logged.append(message.decode()))
    return logged


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_an_fmu_in_a_folder_named_with_percent_20_is_refused_with_a_message(fmus_of, version, tmp_path):
    """A literal "%20" in the folder's name: pythonfmu would read it as a space, whatever it is given, so the
    runtime refuses the instantiation, says why, and the host goes on (it crashed before)."""
    path = fmus_of[version]["SupercavitatingVehicle"]
    unzipped = extract(str(path), str(tmp_path / "a%20b"))
    md = read_model_description(str(path))
    logged = _refused_instantiation(md, md.guid, unzipped, version)
    assert any('has "%20" in its name' in m and "unzip the FMU elsewhere" in m for m in logged), logged


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_an_instantiation_with_another_builds_guid_is_refused_with_a_message(fmus_of, version, tmp_path):
    """The GUID (FMI 3.0: the instantiation token) says which modelDescription.xml the host read; one of another
    build is refused, as the Reference-FMUs refuse theirs (pythonfmu does not check it: the FMU ran)."""
    path = fmus_of[version]["SensorFaultInjector"]
    unzipped = extract(str(path), str(tmp_path / "fmu"))
    md = read_model_description(str(path))
    logged = _refused_instantiation(md, "{00000000-0000-0000-0000-000000000000}", unzipped, version)
    assert any(f"is not this FMU's, {md.guid}" in m for m in logged), logged
    # the right one still instantiates
    inst = (Instance if version == 2 else Instance3)(path, unzip_dir=unzipped)
    inst.free()


