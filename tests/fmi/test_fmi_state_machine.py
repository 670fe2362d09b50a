"""The FMI state machines of both versions, tested once over FMI 2.0 and FMI 3.0 and over every FMU: illegal calls,
calls of what the FMU does not have, the model's failure, the step that leaves the model's envelope, and the C
tables held to the one declared in fmi/slave.py.  (What the FMI 3.0 table alone has, event mode and early
return, is in test_fmi3.py.)"""
import ctypes
import re

import pytest
from fmi_helpers import BLOCKS, FMI_VERSIONS, MODELS, Instance, Instance3
from paths import ROOT

from supercav_cosim.cosim.status import FMI2_DISCARD, FMI2_ERROR, FMI2_OK
from supercav_cosim.model.plant import Envelope, rk4_step_in_envelope
from supercav_cosim.model.specs import EnvelopeError
from supercav_cosim.model.vehicle import VehicleParams

# fmi3Status has fmi2Status's codes
OK, DISCARD, ERROR = FMI2_OK, FMI2_DISCARD, FMI2_ERROR
NATIVE = ROOT / "supercav_cosim" / "fmi" / "native"


def _call(name, *args):
    """The FMU's own function ``name`` with ``args`` on an instance of either version, its status returned
    (:meth:`~fmi_helpers.Instance.raw`)."""
    def call(inst):
        return inst.raw(name, *args)
    call.__name__ = name
    return staticmethod(call)


class Life2:
    """FMI 2.0's life-cycle calls on an :class:`~fmi_helpers.Instance`, each returning its status."""

    version = 2
    open = staticmethod(Instance)
    setup = _call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
    enter = _call("fmi2EnterInitializationMode")
    exit = _call("fmi2ExitInitializationMode")
    terminate = _call("fmi2Terminate")
    reset = _call("fmi2Reset")

    @classmethod
    def in_step(cls, inst):
        assert (cls.setup(inst), cls.enter(inst), cls.exit(inst)) == (OK,) * 3

    @classmethod
    def terminated(cls, inst):
        cls.in_step(inst)
        assert cls.terminate(inst) == OK

    @staticmethod
    def get(inst):
        name = next(v.name for v in inst.md.modelVariables if v.causality == "output" and v.type == "Real")
        return inst.raw("fmi2GetReal", (ctypes.c_uint * 1)(inst.vr[name]), 1, (ctypes.c_double * 1)())

    @staticmethod
    def set_input(inst):
        name = next(v.name for v in inst.md.modelVariables if v.causality == "input")
        return inst.raw("fmi2SetReal", (ctypes.c_uint * 1)(inst.vr[name]), 1, (ctypes.c_double * 1)(0.1))

    @staticmethod
    def step(inst, t=0.0, h=1e-3):
        return inst.raw("fmi2DoStep", ctypes.c_double(t), ctypes.c_double(h), 1)


def _vr_args(i, name="time"):
    return (ctypes.c_uint * 1)(i.vr[name]), ctypes.c_size_t(1), (ctypes.c_double * 1)(), ctypes.c_size_t(1)


class Life3:
    """FMI 3.0's life-cycle calls on an :class:`~fmi_helpers.Instance3`, each returning its status."""

    version = 3
    open = staticmethod(Instance3)
    enter = _call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
    exit = _call("fmi3ExitInitializationMode")
    terminate = _call("fmi3Terminate")
    reset = _call("fmi3Reset")

    @staticmethod
    def in_step(inst):
        inst.initialize()

    @staticmethod
    def terminated(inst):
        inst.initialize()
        assert inst.raw("fmi3Terminate") == OK

    @staticmethod
    def get(inst):
        return inst.raw("fmi3GetFloat64", *_vr_args(inst))

    @staticmethod
    def set_input(inst):
        name = next(v.name for v in inst.md.modelVariables if v.causality == "input")
        return inst.raw("fmi3SetFloat64", (ctypes.c_uint * 1)(inst.vr[name]), ctypes.c_size_t(1),
                        (ctypes.c_double * 1)(0.1), ctypes.c_size_t(1))

    @staticmethod
    def step(inst, t=0.0, h=1e-3):
        return inst.step(t, h)[0]


LIFE = {2: Life2, 3: Life3}

# (how to get there, the illegal call, the state named in the message), per version
_2, _3 = Life2, Life3
ILLEGAL = {
    2: [
        (lambda i: None, _2.step, "instantiated"),
        (lambda i: None, _2.get, "instantiated"),
        (lambda i: None, _2.exit, "instantiated"),
        (lambda i: None, _2.terminate, "instantiated"),
        (_2.enter, _2.enter, "initialization mode"),
        (_2.enter, _2.setup, "initialization mode"),
        (_2.enter, _2.step, "initialization mode"),
        (_2.enter, _2.terminate, "initialization mode"),
        (_2.in_step, _2.setup, "step complete"),
        (_2.in_step, _2.enter, "step complete"),
        (_2.in_step, _2.exit, "step complete"),
        (_2.terminated, _2.step, "terminated"),
        (_2.terminated, _2.set_input, "terminated"),
        (_2.terminated, _2.terminate, "terminated"),
        (_2.terminated, _2.enter, "terminated"),
    ],
    3: [
        (lambda i: None, _3.step, "Instantiated"),
        (lambda i: None, _3.get, "Instantiated"),
        (lambda i: None, _3.exit, "Instantiated"),
        (lambda i: None, _3.terminate, "Instantiated"),
        (lambda i: None, lambda i: i.raw("fmi3EnterStepMode"), "Instantiated"),
        (lambda i: i.fmu.enterInitializationMode(), _3.step, "Initialization Mode"),
        (lambda i: i.fmu.enterInitializationMode(), _3.terminate, "Initialization Mode"),
        (_3.in_step, _3.enter, "Step Mode"),
        (_3.in_step, lambda i: i.raw("fmi3EnterStepMode"), "Step Mode"),
        (_3.in_step, lambda i: i.raw("fmi3UpdateDiscreteStates", *[ctypes.byref(ctypes.c_bool()) for _ in range(5)],
                                     ctypes.byref(ctypes.c_double())), "Step Mode"),
        (_3.terminated, _3.step, "Terminated"),
        (_3.terminated, _3.terminate, "Terminated"),
    ],
}
CASES = [(v, k) for v in FMI_VERSIONS for k in range(len(ILLEGAL[v]))]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("version,case", CASES)
def test_illegal_calls_are_errors_that_name_the_function_and_the_state(fmus_of, version, case, model):
    """An illegal call returns an error and logs the state it was made in; the instance can still be reset and
    used again."""
    life = LIFE[version]
    reach, call, state = ILLEGAL[version][case]
    if call is life.set_input and not BLOCKS[model].INPUTS:
        pytest.skip(f"{model} has no inputs to set")
    inst = life.open(fmus_of[version][model])
    reach(inst)
    before = len(inst.errors())
    assert call(inst) == ERROR, (call, state)
    assert any(f"not allowed in state {state}" in m for m in inst.errors()[before:]), inst.log
    assert life.reset(inst) == OK
    life.in_step(inst)
    assert life.step(inst) == OK
    inst.free()


UNSUPPORTED = {
    2: {"fmi2CancelStep": ()},   # no asynchronous steps
    3: {
        "fmi3GetFloat32": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_float * 1)(), ctypes.c_size_t(1)),
        "fmi3SetUInt64": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_uint64 * 1)(), ctypes.c_size_t(1)),
        "fmi3GetString": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_char_p * 1)(), ctypes.c_size_t(1)),
        "fmi3GetBinary": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_size_t * 1)(),
                          (ctypes.POINTER(ctypes.c_ubyte) * 1)(), ctypes.c_size_t(1)),
        "fmi3GetClock": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_bool * 1)()),
        "fmi3GetIntervalDecimal": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_double * 1)(),
                                   (ctypes.c_int * 1)()),
        "fmi3GetDirectionalDerivative": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_uint * 1)(0),
                                         ctypes.c_size_t(1), (ctypes.c_double * 1)(), ctypes.c_size_t(1),
                                         (ctypes.c_double * 1)(), ctypes.c_size_t(1)),
        "fmi3EnterConfigurationMode": (),
        "fmi3EnterContinuousTimeMode": (),
        "fmi3SetTime": (ctypes.c_double(1.0),),
        "fmi3GetNumberOfContinuousStates": (ctypes.byref(ctypes.c_size_t()),),
        "fmi3GetNumberOfVariableDependencies": (ctypes.c_uint(0), ctypes.byref(ctypes.c_size_t())),
        "fmi3GetOutputDerivatives": ((ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_int32 * 1)(1),
                                     (ctypes.c_double * 1)(), ctypes.c_size_t(1)),
        "fmi3ActivateModelPartition": (ctypes.c_uint(0), ctypes.c_double(0.0)),
    },
}


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("version,function", [(v, f) for v in FMI_VERSIONS for f in sorted(UNSUPPORTED[v])])
def test_a_call_of_what_the_fmu_does_not_have_is_an_error_with_a_message(fmus_of, version, function, model):
    """Refused and logged, naming the call; the instance goes on as it was (the bad step arguments:
    tests/fmi/test_fmus.py)."""
    life = LIFE[version]
    inst = life.open(fmus_of[version][model])
    life.in_step(inst)
    assert getattr(inst.fmu.dll, function)(inst.fmu.component, *UNSUPPORTED[version][function]) == ERROR
    assert any(function in m and ("not supported" in m or "this FMU has no" in m) for m in inst.errors()), inst.log
    assert life.step(inst) == OK
    inst.free()


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_after_a_model_failure_only_gets_state_reset_and_free_are_allowed(fmus_of, version):
    """Parameters inconsistent with each other fail the initialisation: the state is error, where a step and a
    set are refused, a get answers, and a reset makes the instance usable again."""
    life = LIFE[version]
    p = life.open(fmus_of[version]["SupercavitatingVehicle"])
    if version == 2:
        life.setup(p)
    life.enter(p)
    p.set(R=0.2)  # wider than the cavity: initialisation fails
    assert life.exit(p) == ERROR
    assert life.step(p) == ERROR and "not allowed in state error" in p.errors()[-1]
    assert life.set_input(p) == ERROR
    assert life.get(p) == OK
    assert life.reset(p) == OK
    life.in_step(p)
    assert life.step(p) == OK
    p.free()


def _step_on_flat_out(life, path, fin: float, h: float):
    """The plant FMU from rest with the fin at ``fin`` rad, stepped by h until a step does not return OK: (the
    steps that returned OK, that step's status, whether the FMU asks to terminate, the time it says it stopped
    at, the discard messages it logged, the status of one more step, of fmi2/3Terminate, the state it shows)."""
    inst = life.open(path)
    inst.fmu.setDebugLogging(True, ["logStatusDiscard"])
    if life.version == 2:
        terminated, last = ctypes.c_int(), ctypes.c_double()

        def step(t):
            status = life.step(inst, t, h)
            inst.raw("fmi2GetBooleanStatus", 3, ctypes.byref(terminated))   # fmi2Terminated
            inst.raw("fmi2GetRealStatus", 2, ctypes.byref(last))           # fmi2LastSuccessfulTime
            return status, bool(terminated.value), last.value
    else:
        def step(t):
            status, _, asks, _, when = inst.step(t, h)
            return status, asks, when
    inst.initialize(substeps=2)
    inst.set(delta_f=fin)
    k, (status, asks, when) = 0, step(0.0)
    while status == OK and k < 10_000:
        assert not asks   # a step that completes does not ask to terminate
        k += 1
        status, asks, when = step(k * h)
    held = inst.get("z", "theta", "w", "q")   # gets are still legal: the state before the discarded step
    again = step((k + 1) * h)[0]
    discards = [m for s, c, m in inst.log if s == DISCARD and c == "logStatusDiscard"]
    result = k, status, asks, when, discards, again, life.terminate(inst), held
    inst.free()
    return result


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_a_vehicle_leaving_the_envelope_discards_the_step_and_asks_to_terminate(fmus_of, version):
    """Divergence is FMI's own status, not a message to read: the step that leaves the model's envelope returns
    fmi2Discard / fmi3Discard, the FMU asks to terminate (fmi2GetBooleanStatus(fmi2Terminated); FMI 3.0's
    terminateSimulation) and says when it stopped (fmi2LastSuccessfulTime; lastSuccessfulTime): in the same
    step, at the same time and for the same reason as the library's plant (rk4_step_in_envelope, an independent
    path), the reason logged with status discard in the category logStatusDiscard.  Then only fmi2Terminate /
    fmi3Terminate (and the gets, which show the state before that step, reset, free) is left: another step is
    refused."""
    fin, h, x, t, steps = 0.8, 0.01, (0.0, 0.0, 0.0, 0.0), 0.0, 0   # the tail through the wall at 0.18 s
    with pytest.raises(EnvelopeError) as left:
        while steps < 10_000:
            x = rk4_step_in_envelope(x, fin, 0.0, t, h, 2, VehicleParams(), "paper", Envelope())
            steps += 1
            t = steps * h
    k, status, asks, when, discards, again, terminated, held = _step_on_flat_out(
        LIFE[version], fmus_of[version]["SupercavitatingVehicle"], fin, h)
    assert 0 < k == steps and status == DISCARD and asks
    assert when == left.value.time and discards == [left.value.reason]
    assert held == list(x)   # the outputs stay those of the last step that completed
    assert again == ERROR and terminated == OK


def _c_state_table() -> tuple[list[str], dict[str, tuple[int, ...]]]:
    """fmi2_functions.c's state table as the C compiler sees it: each LEGAL_* mask's SHIM_* states, and the
    mask each FMI function passes to REQUIRE (directly or through its SETTER/GETTER/STATUS_QUERY macro), the
    SHIM_* states named in shim.h's enum order."""
    header = (NATIVE / "shim.h").read_text(encoding="utf-8")
    enum = re.search(r"enum \{ (SHIM_INSTANTIATED[^}]*) \}", header).group(1)
    names = [n.strip() for n in enum.split(",")]
    source = (NATIVE / "fmi2_functions.c").read_text(encoding="utf-8").replace("\\\n", " ")
    masks = {m: re.findall(r"SHIM_IN\((SHIM_\w+)\)", body) or (names if "SHIM_IN_ANY" in body else [])
             for m, body in re.findall(r"#define (LEGAL_\w+) (.*)", source)}
    calls = dict(re.findall(r'REQUIRE\(c, "(\w+)", (LEGAL_\w+)\)', source))
    for macro, mask in re.findall(r"#define (SETTER|GETTER|STATUS_QUERY)\(name.*?REQUIRE\(c, #name, (LEGAL_\w+)\)",
                                  source):
        calls.update({name: mask for name in re.findall(rf"^{macro}\((\w+),", source, re.MULTILINE)})
    return names, {name: tuple(sorted(names.index(s) for s in masks[mask])) for name, mask in calls.items()}


def test_the_c_state_table_is_the_declared_one():
    """The FMI 2.0 state table is declared once (fmi/slave.py FMI2_LEGAL); the C side's masks are held to it:
    a mask widened or narrowed in fmi2_functions.c, or a function left out of either, fails here."""
    from supercav_cosim.fmi.state_machine import FMI2_LEGAL, MODES
    names, table = _c_state_table()
    assert [n.removeprefix("SHIM_") for n in names] == ["INSTANTIATED", "INITIALIZATION", "STEP_COMPLETE", "ERROR",
                                                         "TERMINATED", "STEP_FAILED"]
    assert len(names) == len(MODES)    # the mode codes the slave and the shim share, in one order
    declared = {name: tuple(sorted(MODES.index(m) for m in modes)) for name, modes in FMI2_LEGAL.items()}
    assert table == declared
