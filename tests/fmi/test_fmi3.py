"""The FMI 3.0 co-simulation FMUs (``build --fmi 3``: fmi/native/fmi3_*.c over the shim of shim_*.c):
complete (every FMI 3.0 function exported, nothing else of the standard), valid for FMPy, the same values as the
FMI 2.0 FMUs, fault events with early return and event mode, and the same loop through the project's master and
through Ecos.

The behaviours the two versions share are tested over both, in the other files of tests/fmi/: the state machines,
values, FMU states, instantiation, threads, and no Python on the machine."""
import ctypes
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmi_helpers import BLOCKS, FMI3_ERROR, FMI3_OK, MODELS, Instance3
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from paths import ROOT

from supercav_cosim.fmi.variables import has_events
from supercav_cosim.loop.system_files import write_system_files
from supercav_cosim.run import write_run
from supercav_cosim.runs.scenario_run import run_scenario

FAULTS = ROOT / "scenarios" / "paper_step_faults.toml"
#: every function of the FMI 3.0 standard: the function types of its header
STANDARD = sorted(set(re.findall(r"\b(fmi3\w+)TYPE\b",
                                 (Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h").read_text())))


# ---- the build ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_every_fmi3_function_is_exported_and_no_fmi2_one(fmus3, model, tmp_path):
    assert len(STANDARD) == 75   # fmi3FunctionTypes.h of FMI 3.0
    d = extract(str(fmus3[model]), str(tmp_path / "fmu"))
    with zipfile.ZipFile(fmus3[model]) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
    assert binaries == [f"binaries/x86_64-linux/{model}-pythonfmu.so", f"binaries/x86_64-linux/{model}.so"]
    lib = ctypes.CDLL(str(Path(d) / "binaries" / "x86_64-linux" / f"{model}.so"))
    missing = [name for name in STANDARD if not hasattr(lib, name)]
    assert missing == []
    assert not any(hasattr(lib, name) for name in ("fmi2Instantiate", "fmi2DoStep", "fmi2GetReal"))


@pytest.mark.parametrize("model", MODELS)
def test_the_description_is_valid_and_honest(fmus, fmus3, model):
    assert validate_fmu(str(fmus3[model])) == []
    md3, md2 = read_model_description(str(fmus3[model])), read_model_description(str(fmus[model]))
    cs = md3.coSimulation
    assert (md3.fmiVersion, cs.modelIdentifier) == ("3.0", model)
    with zipfile.ZipFile(fmus3[model]) as z:
        claims = ET.fromstring(z.read("modelDescription.xml")).find("CoSimulation").attrib
    assert (claims["canGetAndSetFMUState"], claims["canSerializeFMUState"], claims["needsExecutionTool"]) == (
        "true", "true", "false")
    # event mode and early return where the block has fault windows: the actuator and sensor blocks
    events = model in ("ActuatorFaultInjector", "SensorFaultInjector")
    assert cs.hasEventMode == cs.mightReturnEarlyFromDoStep == has_events(BLOCKS[model]) == events
    assert md3.guid != md2.guid   # another FMU: its twin's state is refused (tests/fmi/test_state.py)
    vrs = [v.valueReference for v in md3.modelVariables]
    assert len(set(vrs)) == len(vrs)


# ---- the same values as FMI 2.0 --------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulates_each_fmu_as_its_fmi2_twin(fmus, fmus3, model):
    starts = {"SupercavitatingVehicle": {"delta_f": 0.02, "w0": 3.0},
              "AdaptiveFTCController": {"z": -0.2, "reference.z": -1.0},
              "ActuatorFaultInjector": {"delta_f_cmd": 0.3, "fin.rate_limit.rate": 0.5},
              "SensorFaultInjector": {"z": -0.2, "z.bias.enabled": True, "z.bias.offset": 0.1},
              "ReferenceGenerator": {"reference.kind": 4, "reference.amplitude": 0.5}}[model]
    r2, r3 = (simulate_fmu(str(f[model]), stop_time=2.0, step_size=1e-3, output_interval=1e-3,
                           start_values=starts) for f in (fmus, fmus3))
    assert r2.dtype.names == r3.dtype.names and len(r2) == len(r3) == 2001
    for name in r2.dtype.names:
        assert np.array_equal(r2[name], r3[name]), name


@pytest.mark.parametrize("master", ["c", "python"])
def test_run_with_fmi3_gives_the_fmi2_csv_bytes(fmus, fmus3, master, tmp_path):
    folders = {}
    for version, built in ((2, fmus), (3, fmus3)):
        # 10 s: the faults (from 5 s) and their recovery
        run = run_scenario(FAULTS, overrides=["simulation.stop=10"], fmu_dir=Path(built[MODELS[0]]).parent,
                           master=master, fmi_version=version)
        folders[version] = write_run(tmp_path / str(version), run)
    for law in ("ftc", "backstepping"):
        assert (folders[3] / f"{law}.csv").read_bytes() == (folders[2] / f"{law}.csv").read_bytes(), law


@pytest.mark.parametrize("master", ["c", "python"])
def test_a_divergence_is_the_same_outcome_with_fmi3(fmus, fmus3, master):
    """The paper's gains with 25 deg limits lose the vehicle: the FMI 3.0 loop reports the same divergence, at the
    same time, with the same rows (a failed fmi3DoStep, in either stepping loop)."""
    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import Diverged, simulate
    scenario = load_scenario(FAULTS, ["faults.fin.u_max=0.4363", "faults.cavitator.u_max=0.4363"])
    outcomes = []
    for version, built in ((2, fmus), (3, fmus3)):
        with pytest.raises(Diverged) as d:
            simulate(scenario, "ftc", "cosim", fmu_dir=Path(built[MODELS[0]]).parent, master=master,
                     fmi_version=version)
        outcomes.append((d.value.time, d.value.reason, d.value.trajectory.data.tobytes()))
    assert outcomes[0] == outcomes[1]


# ---- fault events ----------------------------------------------------------------------------------------
BIAS = {"fin.bias.enabled": True, "fin.bias.onset": 0.05, "fin.bias.offset": 0.01}


@pytest.mark.parametrize("event_mode", [False, True])
@pytest.mark.parametrize("early_return", [False, True])
def test_a_step_across_a_fault_onset_returns_early_at_it(fmus3, event_mode, early_return):
    """A step of 0.1 s from 0 across the bias onset at 0.05 s: with early return it ends at the onset; event
    handling is asked for (with event mode) whether or not it returned early.  The controller has no faults."""
    inst = Instance3(fmus3["ActuatorFaultInjector"], event_mode=event_mode, early_return=early_return)
    inst.initialize(**BIAS)
    if event_mode:
        assert inst.raw("fmi3EnterStepMode") == FMI3_OK   # exit initialization goes to event mode
    status, event, terminate, early, last = inst.step(0.0, 0.1)
    assert (status, early, terminate, event) == (FMI3_OK, early_return, False, event_mode)
    assert last == (0.05 if early_return else 0.1)
    assert inst.get_status("time") == (FMI3_OK, last)
    inst.free()
    ctrl = Instance3(fmus3["AdaptiveFTCController"], event_mode=False, early_return=True)
    ctrl.initialize()
    assert ctrl.step(0.0, 0.1) == (FMI3_OK, False, False, False, 0.1)
    ctrl.free()


def test_an_importer_with_a_coarse_step_applies_the_fault_at_its_time(fmus, fmus3):
    """FMPy with steps of 0.1 s and the bias onset at 0.05 s.  With early return the bias is applied from 0.05 s
    (the value held after the step from 0.05 is 0.01); without it from the next step at 0.1 s, as the FMI 2.0
    FMU (the project's master hits the onset with its grid instead)."""
    def run(path, **kw):
        r = simulate_fmu(str(path), stop_time=0.3, step_size=0.1, output_interval=0.1, start_values=BIAS,
                         output=["d_f"], **kw)
        return [(round(float(t), 12), float(d)) for t, d in r]

    fmi2 = run(fmus["ActuatorFaultInjector"])
    assert fmi2 == [(0.0, 0.0), (0.1, 0.0), (0.2, 0.01), (0.3, 0.01)]
    assert run(fmus3["ActuatorFaultInjector"]) == fmi2
    early = run(fmus3["ActuatorFaultInjector"], early_return_allowed=True)
    assert early == [(0.0, 0.0), (0.05, 0.0), (0.1, 0.01), (0.2, 0.01), (0.3, 0.01)]
    # with event mode FMPy also records the event (a second row at its time)
    events = run(fmus3["ActuatorFaultInjector"], early_return_allowed=True, use_event_mode=True)
    assert events == [(0.0, 0.0), (0.05, 0.0), (0.05, 0.0), (0.1, 0.01), (0.2, 0.01), (0.3, 0.01)]


def test_update_discrete_states_gives_the_next_fault_event(fmus3):
    inst = Instance3(fmus3["ActuatorFaultInjector"], event_mode=True)
    inst.initialize(**BIAS, fin__bias__end=0.25)
    need, term, nominals, values, defined, nxt = inst.fmu.updateDiscreteStates()
    assert (need, term, defined, nxt) == (False, False, True, 0.05)
    inst.fmu.enterStepMode()
    inst.step(0.0, 0.05)
    assert inst.raw("fmi3EnterEventMode") == FMI3_OK
    assert inst.fmu.updateDiscreteStates()[4:] == (True, 0.25)
    inst.free()


# ---- the state machine, bad input, unsupported calls -----------------------------------------------------
def test_event_mode_is_refused_to_an_instance_created_without_it(fmus3):
    inst = Instance3(fmus3["ActuatorFaultInjector"])
    inst.initialize()
    assert inst.raw("fmi3EnterEventMode") == FMI3_ERROR
    assert any("without eventModeUsed" in m for m in inst.errors())
    assert inst.step(0.0, 1e-3)[0] == FMI3_OK   # still in step mode
    inst.free()


def test_fmi3_s_own_value_checks_refuse_with_fmi3_names(fmus3):
    """What FMI 3.0 adds to the value checks of both versions (tests/fmi/test_fmus.py): `time` and outputs cannot be
    set, nValues must be the count of value references, and a value reference must be of the call's type."""
    inst = Instance3(fmus3["SupercavitatingVehicle"])
    inst.initialize()
    for name, value, expected in (("time", 1.0, "fmi3SetFloat64: time (value reference"),
                                  ("z", 1.0, "output z cannot be set")):
        vr = (ctypes.c_uint * 1)(inst.vr[name])
        assert inst.raw("fmi3SetFloat64", vr, ctypes.c_size_t(1), (ctypes.c_double * 1)(value),
                        ctypes.c_size_t(1)) == FMI3_ERROR
        assert any(expected in m for m in inst.errors()), (name, inst.log)
    # a count of values that is not the count of value references; a value reference of another type
    vr = (ctypes.c_uint * 1)(inst.vr["delta_f"])
    assert inst.raw("fmi3SetFloat64", vr, ctypes.c_size_t(1), (ctypes.c_double * 2)(), ctypes.c_size_t(2)) \
        == FMI3_ERROR
    assert any("nValues = 2 but nValueReferences = 1" in m for m in inst.errors())
    assert inst.raw("fmi3GetInt32", vr, ctypes.c_size_t(1), (ctypes.c_int32 * 1)(), ctypes.c_size_t(1)) == FMI3_ERROR
    assert any("fmi3GetInt32: delta_f (value reference" in m and "not a Integer" in m for m in inst.errors()), \
        inst.log
    assert inst.step(0.0, 1e-3)[0] == FMI3_OK   # the refusals changed nothing
    inst.free()


def test_model_exchange_and_scheduled_execution_are_refused_at_instantiation(fmus3, tmp_path):
    md = read_model_description(str(fmus3["SupercavitatingVehicle"]))
    d = extract(str(fmus3["SupercavitatingVehicle"]), str(tmp_path / "fmu"))
    lib = ctypes.CDLL(str(Path(d) / "binaries" / "x86_64-linux" / "SupercavitatingVehicle.so"))
    logged = []
    callback = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)(
        lambda env, status, category, message: logged.append(message.decode()))
    lib.fmi3InstantiateModelExchange.restype = ctypes.c_void_p
    assert lib.fmi3InstantiateModelExchange(b"x", md.guid.encode(), f"{d}/resources/".encode(), False, False, None,
                                            callback) is None
    lib.fmi3InstantiateScheduledExecution.restype = ctypes.c_void_p
    assert lib.fmi3InstantiateScheduledExecution(b"x", md.guid.encode(), f"{d}/resources/".encode(), False, False,
                                                 None, callback, None, None, None) is None
    assert logged == ["fmi3InstantiateModelExchange: this FMU is for co-simulation only",
                      "fmi3InstantiateScheduledExecution: this FMU is for co-simulation only"]


# ---- FMU state -------------------------------------------------------------------------------------------
# ---- another engine --------------------------------------------------------------------------------------
def test_ecos_runs_the_fmi3_ssp_as_the_master(fmus3):
    """The issue asks for 1e-3 m; Ecos steps the FMUs on the previous outputs, as the master in Jacobi order,
    and gives the same numbers to rounding (measured: 2.6e-14 m)."""
    from ecospy.EcosSimulation import EcosSimulation

    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import simulate
    folder = Path(fmus3[MODELS[0]]).parent
    ssp, osp = write_system_files(folder, FAULTS, "ftc", fmi_version=3)
    assert osp is None   # libcosim reads FMI 2.0 only
    stop, h = 20.0, 1e-3
    reference = simulate(load_scenario(FAULTS), "ftc", "cosim", coupling="jacobi", fmu_dir=folder, fmi_version=3)
    sim = EcosSimulation(step_size=h, ssp_path=str(ssp))
    sim.init(0.0, "scenario")
    z = []
    for _ in range(round(stop / h)):
        sim.step(1)
        z.append(sim.get_real("plant::z"))
    sim.terminate()
    assert np.max(np.abs(np.asarray(z) - reference["plant.z"][1:])) <= 1e-9


def test_a_checkpoint_of_the_fmi3_loop_resumes_to_the_uninterrupted_bytes(fmus, fmus3, tmp_path):
    """run --checkpoint / --resume with the FMI 3.0 FMUs (their serialized states through fmi3SerializeFMUState):
    the resumed run writes the whole run's CSV bytes; the checkpoint is refused by the FMI 2.0 loop, whose FMUs
    are other builds (other GUIDs)."""
    from supercav_cosim.cosim.checkpoint import CheckpointError
    folder2, folder3 = (Path(f[MODELS[0]]).parent for f in (fmus, fmus3))
    over = ["simulation.stop=8"]
    ck = tmp_path / "ck.zip"
    whole = write_run(tmp_path / "whole", run_scenario(FAULTS, overrides=over, fmu_dir=folder3, fmi_version=3,
                                                       checkpoint=(ck, 6.5)), checkpoint=ck)
    resumed = write_run(tmp_path / "resumed", run_scenario(FAULTS, overrides=over, fmu_dir=folder3, fmi_version=3,
                                                           resume=ck))
    for law in ("ftc", "backstepping"):
        assert (resumed / f"{law}.csv").read_bytes() == (whole / f"{law}.csv").read_bytes(), law
    with pytest.raises(CheckpointError, match="another build"):
        write_run(tmp_path / "fmi2", run_scenario(FAULTS, overrides=over, fmu_dir=folder2, fmi_version=2, resume=ck))
    assert not (tmp_path / "fmi2").exists()
