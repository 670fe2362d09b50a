"""A controller FMU the project's pipeline did not build (tests/foreign: hand-written C, FMI 2.0 and 3.0 from one
source): its description and exports, its law against values worked out by hand, its misbehaviour on purpose
(an error, NaN outputs, a segfault, a hang), and the project's master running it."""
import ctypes
import functools
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu
from foreign.build_controller import SOURCE, TIME_VR, VARIABLES, build_controller_fmu, fmpy_headers

from supercav_cosim.cosim.execution import run_system
from supercav_cosim.cosim.system import Component, Connection, StepFailed, System

VERSIONS = (2, 3)
OK, ERROR = 0, 3   # fmi2OK/fmi3OK, fmi2Error/fmi3Error

# the example of the law (module docstring of linear_controller.c), every number exact enough in binary for the
# arithmetic below to hold to a few ulps
PARAMETERS = {"k_fin_z": 2.0, "k_fin_q": 0.5, "u_fin0": 0.01, "k_cav_theta": 3.0, "k_cav_w": -0.5, "u_cav0": -0.02}
INPUTS = {"depth": 1.25, "depth_ref": 1.0, "pitch": 0.05, "pitch_ref": 0.0, "heave": 0.2, "heave_ref": 0.0,
          "pitch_rate": 0.1, "pitch_rate_ref": 0.0, "fin_pos": 0.3, "cav_pos": -0.1}
# u_fin = u_fin0 - (k_fin_z (depth - depth_ref) + k_fin_q (pitch_rate - pitch_rate_ref))   (the other fin gains 0)
#       = 0.01 - (2 * 0.25 + 0.5 * 0.1) = 0.01 - 0.55 = -0.54
# u_cav = u_cav0 - (k_cav_theta (pitch - pitch_ref) + k_cav_w (heave - heave_ref))
#       = -0.02 - (3 * 0.05 + (-0.5) * 0.2) = -0.02 - (0.15 - 0.1) = -0.07
# depth_error = 1.25 - 1.0 = 0.25; fin_pos_seen = 0.3, cav_pos_seen = -0.1 (passed through)
EXPECTED = {"u_fin": -0.54, "u_cav": -0.07, "depth_error": 0.25, "fin_pos_seen": 0.3, "cav_pos_seen": -0.1}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """FMI version -> the controller FMU of that version, built once for this module."""
    return {v: build_controller_fmu(tmp_path_factory.mktemp(f"foreign{v}"), v) for v in VERSIONS}


class Controller:
    """One instance of the controller FMU through fmpy's FMU2Slave/FMU3Slave; ``log`` collects (status, message)
    of every logger call; :meth:`raw` calls the FMU's own function and returns its status (fmpy's wrappers raise)."""

    def __init__(self, path, version, folder, guid=None, name="controller", log=None):
        self.version = version
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), str(folder))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = [] if log is None else log
        cls = FMU2Slave if version == 2 else FMU3Slave
        self.fmu = cls(guid=guid or self.md.guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if version == 2:
            self._logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self._record(status, msg))
            cb = fmi2CallbackFunctions()
            cb.logger, cb.allocateMemory, cb.freeMemory = (self._logger, defaultCallbacks.allocateMemory,
                                                           defaultCallbacks.freeMemory)
            self._callbacks = cb
            self.fmu.instantiate(callbacks=cb)
        else:
            self.fmu.instantiate(logMessage=lambda env, status, cat, msg: self._record(status, msg))

    def _record(self, status, message):
        self.log.append((status, message.decode()))

    def errors(self):
        return [m for s, m in self.log if s >= ERROR]

    def raw(self, function, *args):
        # the instance as a pointer: fmpy declares the argument types of the functions it wraps only
        return getattr(self.fmu.dll, function)(ctypes.c_void_p(self.fmu.component), *args)

    def set(self, **values):
        for name, value in values.items():
            if isinstance(value, int):
                (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)([self.vr[name]], [value])
            else:
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)([self.vr[name]], [value])

    def get(self, *names):
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)([self.vr[n] for n in names])

    def outputs(self):
        return dict(zip(EXPECTED, self.get(*EXPECTED)))

    def enter_initialization(self, start=0.0):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start)

    def initialize(self, start=0.0, **values):
        self.enter_initialization(start)
        self.set(**values)
        self.fmu.exitInitializationMode()

    def step(self, t, h):
        """fmi2DoStep / fmi3DoStep from t by h: its status."""
        if self.version == 2:
            return self.raw("fmi2DoStep", t, h, True)
        flags, last = [ctypes.c_bool() for _ in range(3)], ctypes.c_double()
        return self.raw("fmi3DoStep", t, h, True, *map(ctypes.byref, flags), ctypes.byref(last))

    def free(self):
        self.fmu.freeInstance()


@pytest.fixture
def controller(fmus, tmp_path):
    """make(version, **kwargs): a new instance (extracted into this test's folder), freed after the test."""
    made = []

    def make(version, **kwargs):
        made.append(Controller(fmus[version], version, tmp_path / f"instance{len(made)}", **kwargs))
        return made[-1]
    yield make
    for c in made:
        c.free()


# ------------------------------------------------------------------------------------------------ description


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validates_the_fmu(fmus, version):
    assert validate_fmu(str(fmus[version])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_the_description_lists_the_variables_with_causality_unit_and_start(fmus, version):
    md = read_model_description(str(fmus[version]))
    assert md.fmiVersion == f"{version}.0"
    assert md.coSimulation.modelIdentifier == "LinearDepthController" and md.modelExchange is None
    real, integer = ("Real", "Integer") if version == 2 else ("Float64", "Int32")
    got = {v.name: (v.causality, v.variability, v.type, v.unit) for v in md.modelVariables}
    inputs = {"depth": "m", "pitch": "rad", "heave": "m/s", "pitch_rate": "rad/s", "fin_pos": "rad",
              "cav_pos": "rad", "depth_ref": "m", "pitch_ref": "rad", "heave_ref": "m/s", "pitch_rate_ref": "rad/s"}
    outputs = {"u_fin": "rad", "u_cav": "rad", "depth_error": "m", "fin_pos_seen": "rad", "cav_pos_seen": "rad"}
    parameters = {**{f"k_{a}_{s}": None for a in ("fin", "cav") for s in ("z", "theta", "w", "q")},
                  "u_fin0": "rad", "u_cav0": "rad", "fault_time": "s"}
    expected = {**{n: ("input", "continuous", real, u) for n, u in inputs.items()},
                **{n: ("output", "continuous", real, u) for n, u in outputs.items()},
                **{n: ("parameter", "fixed", real, u) for n, u in parameters.items()},
                "mode": ("parameter", "fixed", integer, None)}
    if version == 3:
        expected["time"] = ("independent", "continuous", "Float64", "s")
    assert got == expected
    starts = {v.name: v.start for v in md.modelVariables if v.start is not None}
    assert {n: float(s) for n, s in starts.items()} == {**dict.fromkeys(inputs, 0.0), **dict.fromkeys(parameters, 0.0),
                                                         "fault_time": 1e300, "mode": 0.0}
    assert {u.name for u in md.unitDefinitions} == {"m", "rad", "m/s", "rad/s", "s"}
    law = {"depth", "pitch", "heave", "pitch_rate", "depth_ref", "pitch_ref", "heave_ref", "pitch_rate_ref"}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps == {"u_fin": law, "u_cav": law, "depth_error": {"depth", "depth_ref"},
                    "fin_pos_seen": {"fin_pos"}, "cav_pos_seen": {"cav_pos"}}
    if version == 3:
        assert next(v for v in md.modelVariables if v.causality == "independent").valueReference == TIME_VR


def test_a_failed_compilation_raises_with_gccs_message(tmp_path, monkeypatch):
    import foreign.build_controller as builder
    broken = tmp_path / "broken.c"
    broken.write_text("int fmi2DoStep(void) { return undeclared_thing; }\n")
    monkeypatch.setattr(builder, "SOURCE", broken)
    with pytest.raises(RuntimeError, match="(?s)compiling broken.c for FMI 2 failed.*undeclared_thing"):
        build_controller_fmu(tmp_path / "out", 2)
    assert not (tmp_path / "out" / "LinearDepthController.fmu").exists()


def test_the_value_references_are_those_of_the_c_source():
    enum = {m[1].lower(): int(m[2]) for m in re.finditer(r"\bVR_(\w+) = (\d+)", SOURCE.read_text())}
    assert enum == {"time": TIME_VR, **{v.name: v.vr for v in VARIABLES}}


@pytest.mark.parametrize("version", VERSIONS)
def test_every_function_the_headers_declare_is_exported(fmus, version, tmp_path):
    header = (fmpy_headers() / f"fmi{version}Functions.h").read_text()
    declared = re.findall(rf"FMI{version}_Export\s+\w+TYPE\s+(\w+);", header)
    assert len(declared) >= (44 if version == 2 else 75)   # FMI 2.0.x and FMI 3.0.x as FMPy 0.3 has them
    (so,) = _binaries(extract(str(fmus[version]), str(tmp_path)))
    library = ctypes.CDLL(str(so))
    assert [f for f in declared if not hasattr(library, f)] == []


def _binaries(folder):
    return sorted(Path(folder, "binaries").rglob("*.so"))


# ------------------------------------------------------------------------------------------------ the law


@pytest.mark.parametrize("version", VERSIONS)
def test_the_outputs_are_the_law_of_the_inputs_set_with_no_memory(controller, version):
    c = controller(version)
    c.enter_initialization()
    c.set(**PARAMETERS, **INPUTS)
    assert c.outputs() == pytest.approx(EXPECTED, rel=1e-12)   # feedthrough already in initialization mode
    c.fmu.exitInitializationMode()
    h = 0.125
    for k in range(4):
        assert c.step(k * h, h) == OK
        assert c.outputs() == pytest.approx(EXPECTED, rel=1e-12)
    # new inputs act at once, whatever came before: depth 0.5 -> u_fin = 0.01 - (2 (0.5 - 1) + 0.5 * 0.1) = 0.96,
    # depth_error = -0.5; a changed reference likewise: pitch_ref 0.05 -> u_cav = -0.02 - (0 - 0.1) = 0.08
    c.set(depth=0.5, pitch_ref=0.05)
    assert c.outputs() == pytest.approx({**EXPECTED, "u_fin": 0.96, "u_cav": 0.08, "depth_error": -0.5}, rel=1e-12)
    assert c.step(4 * h, h) == OK
    c.set(**INPUTS)
    assert c.outputs() == pytest.approx(EXPECTED, rel=1e-12)
    assert c.errors() == []
    assert c.raw(f"fmi{version}Terminate") == OK


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpys_own_simulation_gives_the_law(fmus, version):
    names = list(INPUTS)
    signals = np.array([(0.0, *INPUTS.values()), (1.0, *INPUTS.values())],
                       dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    result = simulate_fmu(str(fmus[version]), start_time=0.0, stop_time=0.5, output_interval=0.125,
                          start_values=PARAMETERS, input=signals, output=list(EXPECTED))
    assert len(result) >= 5
    for name, value in EXPECTED.items():
        assert result[name] == pytest.approx(np.full(len(result), value), rel=1e-12), name


@pytest.mark.parametrize("version", VERSIONS)
def test_the_defaults_give_zero_commands(controller, version):
    c = controller(version)
    c.initialize(depth=3.0, depth_ref=1.0)
    assert c.outputs() == {"u_fin": 0.0, "u_cav": 0.0, "depth_error": 2.0, "fin_pos_seen": 0.0, "cav_pos_seen": 0.0}


# ------------------------------------------------------------------------------------------------ FMI checks


@pytest.mark.parametrize("version", VERSIONS)
def test_a_wrong_guid_or_token_is_refused_and_logged(fmus, version, tmp_path):
    log = []
    with pytest.raises(Exception, match="instantiate"):
        Controller(fmus[version], version, tmp_path, guid="{not-100%-this-one}", log=log)
    # FMI 2.0's logger message is a printf format (the '%' of the text doubled), FMI 3.0's plain text
    expected = {2: "fmi2Instantiate: wrong GUID {not-100%%-this-one} (expected {",
                3: "fmi3InstantiateCoSimulation: wrong instantiationToken {not-100%-this-one} (expected {"}
    assert [status for status, _ in log] == [ERROR] and log[0][1].startswith(expected[version])


@pytest.mark.parametrize("version", VERSIONS)
def test_the_communication_point_must_be_the_fmus_time(controller, version):
    c = controller(version)
    c.initialize(start=1.0)
    assert c.step(0.0, 0.25) == ERROR   # the FMU starts at 1
    assert "does not match the FMU's time 1" in c.errors()[-1]
    c = controller(version, name="second")
    c.initialize(start=1.0)
    assert c.step(1.0, 0.25) == OK and c.step(1.25, 0.25) == OK
    assert c.step(1.25, 0.25) == ERROR   # a step again from the same point
    assert c.step(0.0, 0.0) == ERROR     # and nothing after an error


@pytest.mark.parametrize("version", VERSIONS)
def test_illegal_sets_are_errors(controller, version):
    c = controller(version)
    c.enter_initialization()
    set_real, set_int = (("fmi2SetReal", "fmi2SetInteger") if version == 2 else ("fmi3SetFloat64", "fmi3SetInt32"))
    extra = () if version == 2 else (1,)
    vr = (ctypes.c_uint * 1)
    assert c.raw(set_real, vr(c.vr["u_fin"]), 1, (ctypes.c_double * 1)(1.0), *extra) == ERROR
    assert c.raw(set_int, vr(c.vr["mode"]), 1, (ctypes.c_int * 1)(5), *extra) == ERROR     # modes 0 .. 4
    assert c.raw(set_real, vr(c.vr["mode"]), 1, (ctypes.c_double * 1)(1.0), *extra) == ERROR
    assert c.raw(set_real, vr(99), 1, (ctypes.c_double * 1)(1.0), *extra) == ERROR
    c.fmu.exitInitializationMode()
    assert c.raw(set_real, vr(c.vr["k_fin_z"]), 1, (ctypes.c_double * 1)(1.0), *extra) == ERROR   # fixed
    assert c.raw(set_real, vr(c.vr["depth"]), 1, (ctypes.c_double * 1)(1.0), *extra) == OK
    assert len(c.errors()) == 5


@pytest.mark.parametrize("version", VERSIONS)
def test_unsupported_functions_log_and_return_an_error(controller, version):
    c = controller(version)
    c.initialize()
    state = ctypes.c_void_p()
    if version == 2:
        calls = [("fmi2GetFMUstate", ctypes.byref(state)), ("fmi2EnterEventMode",), ("fmi2CancelStep",),
                 ("fmi2GetDerivatives", (ctypes.c_double * 1)(), 1)]
    else:
        calls = [("fmi3GetFMUState", ctypes.byref(state)), ("fmi3EnterEventMode",), ("fmi3EnterStepMode",),
                 ("fmi3GetClock", (ctypes.c_uint * 1)(0), 1, (ctypes.c_bool * 1)()),
                 ("fmi3UpdateDiscreteStates", *[ctypes.byref(ctypes.c_bool()) for _ in range(5)],
                  ctypes.byref(ctypes.c_double()))]
    for function, *args in calls:
        assert c.raw(function, *args) == ERROR, function
    assert len(c.errors()) == len(calls) and all("not supported" in m for m in c.errors())
    assert c.step(0.0, 0.5) == OK   # the instance is still fine


@pytest.mark.parametrize("version", VERSIONS)
def test_only_co_simulation_is_instantiated(fmus, version, tmp_path):
    md = read_model_description(str(fmus[version]))
    folder = extract(str(fmus[version]), str(tmp_path))
    model = (FMU2Model if version == 2 else FMU3Model)(guid=md.guid, unzipDirectory=folder,
                                                       modelIdentifier="LinearDepthController", instanceName="me")
    messages = []
    if version == 2:
        logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg.decode()))
        cb = fmi2CallbackFunctions()
        cb.logger, cb.allocateMemory, cb.freeMemory = logger, defaultCallbacks.allocateMemory, \
            defaultCallbacks.freeMemory
        instantiate = functools.partial(model.instantiate, callbacks=cb)
    else:
        instantiate = functools.partial(model.instantiate, logMessage=lambda env, st, cat, msg: messages.append(
            msg.decode()))
    with pytest.raises(Exception, match="nstantiate"):
        instantiate()
    assert len(messages) == 1 and "co-simulation only" in messages[0]


# ------------------------------------------------------------------------------------------------ misbehaviour

H = 0.25
FAULT_TIME = 0.5   # the third step, from 0.5 (exact in binary)


@pytest.mark.parametrize("version", VERSIONS)
def test_mode_1_fails_the_step_from_fault_time(controller, version):
    c = controller(version)
    c.initialize(**PARAMETERS, **INPUTS, mode=1, fault_time=FAULT_TIME)
    assert c.step(0.0, H) == OK and c.step(0.25, H) == OK
    assert c.errors() == []
    assert c.step(0.5, H) == ERROR
    assert c.errors() == [f"mode 1: fmi{version}Error on purpose"]
    assert c.step(0.5, H) == ERROR and c.step(0.75, H) == ERROR   # in the error state now


@pytest.mark.parametrize("version", VERSIONS)
def test_mode_2_gives_nan_commands_from_fault_time(controller, version):
    c = controller(version)
    c.initialize(**PARAMETERS, **INPUTS, mode=2, fault_time=FAULT_TIME)
    for t in (0.0, 0.25):
        assert c.outputs() == pytest.approx(EXPECTED, rel=1e-12)
        assert c.step(t, H) == OK
    assert c.outputs() == pytest.approx(EXPECTED, rel=1e-12)   # at 0.5, before its step
    for t in (0.5, 0.75):
        assert c.step(t, H) == OK
        out = c.outputs()
        assert math.isnan(out["u_fin"]) and math.isnan(out["u_cav"])
        assert {k: out[k] for k in ("depth_error", "fin_pos_seen", "cav_pos_seen")} == pytest.approx(
            {k: EXPECTED[k] for k in ("depth_error", "fin_pos_seen", "cav_pos_seen")}, rel=1e-12)
    assert c.errors() == []


# the script of a subprocess: two good steps, then the step from fault_time; "stepping" says it got that far
_CHILD = textwrap.dedent("""
    import ctypes, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave
    path, version, mode, folder = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    md = read_model_description(path)
    fmu = (FMU2Slave if version == 2 else FMU3Slave)(guid=md.guid, unzipDirectory=extract(path, folder),
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="child")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setInteger([vr["mode"]], [mode])
        fmu.setReal([vr["fault_time"]], [0.5])
    else:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setInt32([vr["mode"]], [mode])
        fmu.setFloat64([vr["fault_time"]], [0.5])
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.25)
    fmu.doStep(0.25, 0.25)
    print("stepping", flush=True)
    fmu.doStep(0.5, 0.25)
    print("returned", flush=True)
""")


def _child(fmu, version, mode, folder, timeout):
    """Run :data:`_CHILD` on ``fmu`` (extracted into ``folder``) in a new Python; a timeout kills it."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONFAULTHANDLER"}   # the signal's own exit code
    return subprocess.run([sys.executable, "-c", _CHILD, str(fmu), str(version), str(mode), str(folder)],
                          capture_output=True, timeout=timeout, env=env)


@pytest.mark.parametrize("version", VERSIONS)
def test_mode_3_segfaults_in_the_step_from_fault_time(fmus, version, tmp_path):
    done = _child(fmus[version], version, 3, tmp_path, timeout=60)
    assert done.returncode == -signal.SIGSEGV, done.stderr.decode()
    assert done.stdout.decode().split() == ["stepping"]


@pytest.mark.parametrize("version", VERSIONS)
def test_mode_4_hangs_in_the_step_from_fault_time(fmus, version, tmp_path):
    with pytest.raises(subprocess.TimeoutExpired) as hung:
        _child(fmus[version], version, 4, tmp_path, timeout=3)
    assert (hung.value.stdout or b"").decode().split() == ["stepping"]


@pytest.mark.parametrize("version", VERSIONS)
def test_mode_0_steps_on_past_fault_time(fmus, version, tmp_path):
    done = _child(fmus[version], version, 0, tmp_path, timeout=60)
    assert done.returncode == 0, done.stderr.decode()
    assert done.stdout.decode().split() == ["stepping", "returned"]


# ------------------------------------------------------------------------------------------------ the master


def _wired(fmu, **controller_parameters):
    """A source instance whose inputs are set as parameters, its pass-through outputs wired into the controller:
    source.depth_error = 1.25 - 0 -> controller.depth, source.fin_pos_seen = 0.3 -> controller.fin_pos."""
    source = Component("source", fmu, {"depth": 1.25, "fin_pos": 0.3})
    controller = Component("controller", fmu, {"depth_ref": 1.0, "k_fin_z": 2.0, "u_fin0": 0.01,
                                                **controller_parameters})
    return System([source, controller], [Connection.parse("source.depth_error -> controller.depth"),
                                         Connection.parse("source.fin_pos_seen -> controller.fin_pos")])


RECORD = ["controller.u_fin", "controller.u_cav", "controller.depth_error", "controller.fin_pos_seen"]


@pytest.mark.parametrize("master", ["c", "python"])
@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("version", VERSIONS)
def test_the_master_runs_the_fmu(fmus, version, coupling, master):
    traj = run_system(_wired(fmus[version]), 0.0, 0.01, 0.001, coupling=coupling, record=RECORD, master=master)
    assert traj.columns == ["time", *RECORD]
    assert traj.time == pytest.approx(np.linspace(0.0, 0.01, 11), abs=1e-15)
    # controller: depth 1.25, depth_ref 1 -> depth_error 0.25, u_fin = 0.01 - 2 * 0.25 = -0.49; u_cav = 0 (no
    # cavitator gains); fin_pos 0.3 arrived.  The sources' outputs are constant, so every row, either coupling.
    for name, value in {"u_fin": -0.49, "u_cav": 0.0, "depth_error": 0.25, "fin_pos_seen": 0.3}.items():
        assert traj[f"controller.{name}"] == pytest.approx(np.full(11, value), rel=1e-12), name


@pytest.mark.parametrize("master", ["c", "python"])
@pytest.mark.parametrize("version", VERSIONS)
def test_the_master_reports_mode_1s_failed_step(fmus, version, master):
    with pytest.raises(StepFailed) as failed:
        run_system(_wired(fmus[version], mode=1, fault_time=FAULT_TIME), 0.0, 1.0, H, record=RECORD, master=master)
    e = failed.value
    assert (e.time, e.component, e.terminated_at) == (FAULT_TIME, "controller", None)
    assert f"fmi{version}DoStep" in str(e)
    assert f"controller: mode 1: fmi{version}Error on purpose" in e.messages
    assert e.partial.time.tolist() == [0.0, 0.25, 0.5]


@pytest.mark.parametrize("version", VERSIONS)
def test_the_master_records_mode_2s_nan(fmus, version):
    traj = run_system(_wired(fmus[version], mode=2, fault_time=FAULT_TIME), 0.0, 1.0, H, record=RECORD)
    u_fin = traj["controller.u_fin"]
    # a row holds the values at the start of its step: finite up to 0.5, NaN after the step from 0.5
    assert u_fin[:3] == pytest.approx([-0.49] * 3, rel=1e-12)
    assert np.isnan(u_fin[3:]).all() and np.isnan(traj["controller.u_cav"][3:]).all()
    assert traj["controller.depth_error"] == pytest.approx(np.full(5, 0.25), rel=1e-12)
