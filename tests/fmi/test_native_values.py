"""The values the native shim keeps in C memory (fmi/native/shim_values.c): what fmi2Get*/fmi2Set* answer without
entering Python is what the slave computes, bit for bit; a rejected value is not stored; FMU state includes
them; instances do not share them."""
import math

import pytest
from fmi_helpers import BLOCKS, Instance
from fmpy.fmi1 import FMICallException

from supercav_cosim.cosim.status import FMI2_ERROR

PARAMS = {"SupercavitatingVehicle": {"theta0": -0.0174533, "w0": 3.0, "q0": 0.0174533, "substeps": 2},
          "AdaptiveFTCController": {"reference.z": -1.0, "boundary_layer": 0.01},
          "ActuatorFaultInjector": {"fin.u_max": 0.5, "fin.rate_limit.rate": 3.0, "cavitator.stuck.enabled": True,
                                    "cavitator.stuck.onset": 0.02, "fin.bias.enabled": True,
                                    "fin.bias.offset": 0.001},
          "SensorFaultInjector": {"z.bias.enabled": True, "z.bias.offset": 0.1, "w.drift.enabled": True,
                                  "w.drift.rate": 0.01, "theta.noise.enabled": True, "theta.noise.std": 0.001,
                                  "q.freeze.enabled": True, "q.freeze.onset": 0.02},
          "ReferenceGenerator": {"reference.kind": 2, "reference.z": -1.0, "reference.z_final": -2.0,
                                 "reference.time": 0.1, "reference.theta": 0.01}}   # a step: no arithmetic on t
assert set(PARAMS) == set(BLOCKS), "every FMU of the loop needs its parameters here"


def _inputs(block, k):
    """Inputs that change every step (the controller's external-reference inputs stay 0)."""
    # small deflections for the plant (the first two inputs): it stays in the model's envelope
    base = (0.03 * math.sin(0.7 * k), -0.01 * math.cos(0.3 * k), 2.0 - 0.01 * k, 0.02 * math.sin(k))
    return tuple(base[i] if i < len(base) else 0.0 for i in range(len(block.INPUTS)))


@pytest.mark.parametrize("model", list(BLOCKS))
def test_values_got_through_the_c_path_equal_the_slaves_outputs_after_every_step(fmus, model):
    """The block run in this process on the same inputs is the slave's computation; the FMU's values, read
    from C memory after every step (and after every change of inputs, for feedthrough outputs), equal it."""
    block_cls = BLOCKS[model]
    inst = Instance(fmus[model])
    inst.initialize(**{k.replace(".", "__"): v for k, v in PARAMS[model].items()})
    block = block_cls.from_values(PARAMS[model], 0.0)
    reals = [s.name for s in block_cls.OUTPUTS if s.kind is float]
    bools = [s.name for s in block_cls.OUTPUTS if s.kind is bool]
    in_names = [s.name for s in block_cls.INPUTS]
    h = 0.005
    for k in range(60):
        t = k * h
        u = _inputs(block_cls, k)
        inst.fmu.setReal([inst.vr[n] for n in in_names], list(u))
        expected = block.outputs(u, t)
        if not block_cls.SAMPLED:  # outputs follow the inputs at once
            assert inst.fmu.getReal([inst.vr[n] for n in reals]) == [expected[i] for i, s in
                                                                    enumerate(block_cls.OUTPUTS) if s.kind is float]
        inst.fmu.doStep(t, h)
        held = expected if block_cls.SAMPLED else None
        block.advance(u, t, h)
        expected = held if held is not None else block.outputs(u, t + h)
        got = dict(zip(reals, inst.fmu.getReal([inst.vr[n] for n in reals])))
        got.update(zip(bools, inst.fmu.getBoolean([inst.vr[n] for n in bools])))
        for i, s in enumerate(block_cls.OUTPUTS):
            assert got[s.name] == expected[i], (k, s.name, got[s.name], expected[i])
    inst.free()


def test_a_rejected_value_leaves_the_previous_one_in_place(fmus):
    p = Instance(fmus["SupercavitatingVehicle"])
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()
    p.set(sigma=0.031)
    for bad in (-0.03, math.nan, math.inf):
        with pytest.raises(FMICallException) as e:
            p.set(sigma=bad)
        assert e.value.status == FMI2_ERROR
    assert p.get("sigma") == [0.031]
    p.fmu.exitInitializationMode()
    p.set(delta_f=0.1)
    for bad in (math.nan, -math.inf):
        with pytest.raises(FMICallException):
            p.set(delta_f=bad)
    assert p.get("delta_f") == [0.1]
    with pytest.raises(FMICallException):  # fixed after initialisation
        p.set(sigma=0.02)
    assert p.get("sigma") == [0.031]
    assert sum("sigma" in m for m in p.errors()) == 4 and sum("delta_f" in m for m in p.errors()) == 2
    p.free()


def test_unknown_value_reference_and_wrong_type_are_errors(fmus):
    p = Instance(fmus["SupercavitatingVehicle"])
    p.initialize()
    with pytest.raises(FMICallException) as e:
        p.fmu.getReal([100000])
    assert e.value.status == FMI2_ERROR
    with pytest.raises(FMICallException):
        p.fmu.setReal([100000], [1.0])
    with pytest.raises(FMICallException):
        p.fmu.getReal([p.vr["planing_contact"]])  # a Boolean
    with pytest.raises(FMICallException):
        p.fmu.setReal([p.vr["z"]], [1.0])  # an output
    assert any("unknown value reference 100000" in m for m in p.errors())
    assert any("planing_contact" in m and "not a Real" in m for m in p.errors())
    p.free()


def test_reset_writes_the_start_values_back(fmus):
    p = Instance(fmus["SupercavitatingVehicle"])
    p.initialize(w0=3.0)
    p.set(delta_f=0.2)
    p.fmu.doStep(0.0, 0.01)
    p.fmu.reset()
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()  # values can be read from initialisation mode on
    assert p.get("w0", "delta_f", "V") == [0.0, 0.0, 75.0]
    p.fmu.exitInitializationMode()
    p.fmu.doStep(0.0, 0.01)  # the instance runs again from its start
    p.free()
