"""Serialized FMU states as untrusted input (fmi/native/shim_states.c, fmi/slave_states.py _checked_state):
every bad state is refused by fmi2DeSerializeFMUstate (fmi3DeserializeFMUState) with fmi2Error (fmi3Error) and
a message naming what is wrong, never fatal, and the instance is exactly as it was; a state of the other version's
twin is refused; a good state restored in another process continues bit for bit."""
import ctypes
import json
import struct
import subprocess
import sys

import pytest
from fmi_helpers import BLOCKS, FMI_VERSIONS, MODELS, Instance, Instance3
from fmpy import read_model_description
from paths import ROOT

from supercav_cosim.cosim.status import FMI2_ERROR, FMI2_OK

HEADER = 104   # shim_states.c STATE_HEADER_BYTES
INPUTS = {"SupercavitatingVehicle": {"delta_f": 0.02, "delta_c": -0.01},
          "AdaptiveFTCController": {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02},
          "ActuatorFaultInjector": {"delta_f_cmd": 0.05, "delta_c_cmd": -0.03},
          "SensorFaultInjector": {"z": -0.2, "theta": 0.01, "w": 0.5, "q": 0.02},
          "ReferenceGenerator": {}}   # no inputs
assert set(INPUTS) == set(MODELS), "every FMU of the loop needs its inputs here"


def fnv1a64(data: bytes) -> int:
    h = 14695981039346656037
    for byte in data:
        h = ((h ^ byte) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def with_header(payload: bytes, guid: str, fmt: int = 1) -> bytes:
    """A state's bytes as shim_states.c writes them (its layout comment), around any payload."""
    return (b"supercav-state\n\0" + struct.pack("<IIQQ", fmt, 0, len(payload), fnv1a64(payload))
            + guid.encode().ljust(64, b"\0") + payload)


def _stepped(fmus, model, steps=20, name="a", version=2):
    inst = (Instance if version == 2 else Instance3)(fmus[model], name=name)
    inst.initialize()
    inst.set(**INPUTS[model])
    for k in range(steps):
        inst.do_step(k * 1e-3, 1e-3)   # fmpy raises on a status worse than a warning
    return inst


def _serialized(inst) -> bytes:
    state = inst.get_state()
    data = inst.serialize(state)
    inst.free_state(state)
    return data


#: each version's function that decodes a serialized state
DESERIALIZE = {Instance: "fmi2DeSerializeFMUstate", Instance3: "fmi3DeserializeFMUState"}


def _deserialize(inst, data: bytes):
    """(status of fmi2DeSerializeFMUstate / fmi3DeserializeFMUState, the state or None), called raw: fmpy would
    raise on the status."""
    state = ctypes.c_void_p()
    byte = ctypes.c_char if isinstance(inst, Instance) else ctypes.c_uint8   # fmi2Byte, fmi3Byte
    buf = (byte * max(1, len(data))).from_buffer_copy(data or b"\0")
    status = inst.raw(DESERIALIZE[type(inst)], buf, len(data), ctypes.byref(state))
    return status, state


def _payload(data: bytes) -> dict:
    return json.loads(data[HEADER:])


def _rewritten(data: bytes, guid: str, change) -> bytes:
    """The state with its decoded payload changed by ``change(state)``, under a correct header."""
    state = _payload(data)
    change(state)
    return with_header(json.dumps(state).encode(), guid)


def _bad_states(data: bytes, guid: str, other_guid: str, inst) -> dict:
    """name -> (bytes, what the message must say)."""
    payload = data[HEADER:]
    flipped = bytearray(data)
    flipped[HEADER + len(payload) // 2] ^= 0x04
    header_flipped = bytearray(data)
    header_flipped[3] ^= 0x01
    n_buf = len(_payload(data)["buffer"])
    first_param = 0
    out_lo = min(v.valueReference for v in inst.md.modelVariables if v.causality == "output")
    in_vrs = [v.valueReference for v in inst.md.modelVariables
              if v.causality == "input" and v.type in ("Real", "Float64")]

    def set_key(key, value):
        return lambda s: s.__setitem__(key, value)

    def set_buffer(i, value):
        return lambda s: s["buffer"].__setitem__(i, value)
    return {
        "empty": (b"", "shorter than the 104-byte header"),
        "one byte": (b"x", "shorter than the 104-byte header"),
        "not a state": (b"x" * 200, "header is missing"),
        "truncated": (data[:-1], "truncated or padded"),
        "padded": (data + b" ", "truncated or padded"),
        "a flipped bit in the payload": (bytes(flipped), "checksum"),
        "a flipped bit in the header": (bytes(header_flipped), "header is missing"),
        "another FMU's state": (with_header(payload, other_guid), "another FMU or build"),
        "another format version": (with_header(payload, guid, fmt=2), "format 2"),
        "huge": (with_header(b" " * (2 << 20), guid), "more than the"),
        "deeply nested": (with_header(b"[" * 100_000 + b"]" * 100_000, guid), "nested deeper than"),
        "unmatched brackets": (with_header(b"[[]", guid), "brackets do not match"),
        "not UTF-8": (with_header(b'{"buffer": "\xff\xfe"}', guid), "not JSON text"),
        "not JSON": (with_header(b"{buffer: 1}", guid), "not JSON text"),
        "not an object": (with_header(b"[1, 2, 3]", guid), "expected an object"),
        "a missing key": (_rewritten(data, guid, lambda s: s.pop("memory")), "expected an object"),
        "an extra key": (_rewritten(data, guid, set_key("extra", 1)), "expected an object"),
        "NaN time": (_rewritten(data, guid, set_key("time", float("nan"))), "time = nan"),
        "infinite start time": (_rewritten(data, guid, set_key("start_time", float("inf"))), "start_time = inf"),
        "time before the start": (_rewritten(data, guid, set_key("time", -1.0)), "before start_time"),
        "a short buffer": (_rewritten(data, guid, lambda s: s["buffer"].pop()), f"a buffer of {n_buf} numbers"),
        "a string in the buffer": (_rewritten(data, guid, set_buffer(0, "x")), f"a buffer of {n_buf} numbers"),
        # the buffer ends with the mode, the stale flag and the time (fmi/slave.py)
        "an unknown mode": (_rewritten(data, guid, set_buffer(n_buf - 3, 7.0)), "mode 7.0"),
        "a stale flag of 2": (_rewritten(data, guid, set_buffer(n_buf - 2, 2.0)), "stale flag"),
        "a buffer time that is not the time": (_rewritten(data, guid, set_buffer(n_buf - 1, 123.0)),
                                               "the buffer's time 123.0"),
        "a NaN parameter": (_rewritten(data, guid, set_buffer(first_param, float("nan"))), "parameter"),
        "a NaN output": (_rewritten(data, guid, set_buffer(out_lo, float("nan"))), "not a finite number within"),
        **({"an infinite input": (_rewritten(data, guid, set_buffer(in_vrs[0], float("inf"))),
                                  "not a finite number within")} if in_vrs else {}),   # the reference has none
        "no block memory in step mode": (_rewritten(data, guid, set_key("memory", None)), "needs its block memory"),
        "block memory of the wrong shape": (_rewritten(data, guid, set_key("memory", {"x": [1.0]})),
                                            "does not fit the block"),
        **({"a NaN in the block memory": (_rewritten(data, guid, lambda s: _nan_in(s["memory"])), "holds a NaN")}
           if _has_number(_payload(data)["memory"]) else {}),   # the reference block has no memory
    }


def _has_number(tree) -> bool:
    if type(tree) in (int, float):
        return True
    items = tree.values() if isinstance(tree, dict) else tree if isinstance(tree, list) else ()
    return any(_has_number(v) for v in items)


def _nan_in(tree):
    """Put a NaN in place of the first number found in the block memory (a float or a count)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for k, v in items:
            if type(v) in (int, float):
                node[k] = float("nan")
                return
            stack.append(v)
    raise AssertionError("no number in the block memory")


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_every_bad_state_is_refused_with_an_error_and_the_instance_is_unchanged(fmus_of, version, model):
    """fmi2Error / fmi3Error (the same code), never fatal, a message saying what is wrong, and the instance
    exactly as it was (its own serialized state and every Real)."""
    fmus = fmus_of[version]
    inst = _stepped(fmus, model, version=version)
    other = MODELS[(MODELS.index(model) + 1) % len(MODELS)]
    other_guid = read_model_description(str(fmus[other])).guid
    data = _serialized(inst)
    assert _deserialize(inst, data)[0] == FMI2_OK   # the good state is taken
    before = _serialized(inst)
    outputs = [v.name for v in inst.md.modelVariables if v.type == ("Real" if version == 2 else "Float64")]
    values = inst.get(*outputs)
    refused = {}
    bad_states = _bad_states(data, inst.md.guid, other_guid, inst)
    assert len(bad_states) == (31 if BLOCKS[model].INPUTS else 29)   # the reference block: no input, no memory
    for name, (bad, says) in bad_states.items():
        del inst.log[:]
        status, _ = _deserialize(inst, bad)
        refused[name] = status
        assert status == FMI2_ERROR, (name, status, inst.log)
        assert any(says in m for m in inst.errors()), (name, says, inst.errors())
        assert version == 2 or not any("fmi2" in m for m in inst.errors()), inst.errors()   # FMI 3.0's names
        assert any(m.startswith(f"{DESERIALIZE[type(inst)]}: ") for m in inst.errors()), inst.errors()
        assert _serialized(inst) == before and inst.get(*outputs) == values, name
    assert len(refused) == len(bad_states)
    # and the instance still steps as it did
    inst.do_step(20e-3, 1e-3)


def _slave_classes():
    """The slave classes of fmu_src/, in this process (no shim: the slave's own path)."""
    import importlib.util
    classes = {}
    for path in sorted((ROOT / "fmu_src").glob("*.py")):
        spec = importlib.util.spec_from_file_location(f"_state_test_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        classes.update({name: v for name, v in vars(module).items() if isinstance(v, type) and name in MODELS})
    return classes


@pytest.mark.parametrize("model", MODELS)
def test_a_refused_set_changes_nothing(model):
    """fmi2SetFMUstate checks the whole state before it writes anything.  It used to write the buffer and
    then fail on the block memory, leaving the new buffer under the old memory (and the instance in error).
    Here on the slave itself, without the shim's check in front of it: a state whose buffer is another
    instance's (new values everywhere) but whose memory does not fit is refused, and nothing changed."""
    cls = _slave_classes()[model]
    a, b = cls(instance_name="a"), cls(instance_name="b")
    for slave, steps in ((a, 5), (b, 9)):
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        for k in range(steps):
            assert slave.do_step(k * 1e-3, 1e-3)
    bad = b._get_fmu_state()
    bad["memory"] = {"does not": "fit"}
    before = a._get_fmu_state()
    a._set_fmu_state(bad)
    assert a._get_fmu_state() == before and a.mode == "step"
    a._set_fmu_state(b._get_fmu_state())   # and a good one is taken whole
    assert a._get_fmu_state() == b._get_fmu_state()


_CONTINUE = """
import sys, json
sys.path.insert(0, {tests!r})
from fmi_helpers import Instance
inst = Instance({fmu!r}, name="b")
inst.initialize()
state = inst.fmu.deSerializeFMUstate(open({state!r}, "rb").read())
inst.fmu.setFMUstate(state)
outs = [v.valueReference for v in inst.md.modelVariables if v.causality == "output" and v.type == "Real"]
rows = []
for k in range({first}, {last}):
    inst.fmu.doStep(k * 1e-3, 1e-3)
    rows.append([v.hex() for v in inst.fmu.getReal(outs)])
print(json.dumps(rows))
"""


@pytest.mark.parametrize("model", MODELS)
def test_a_state_restored_in_another_process_continues_bit_for_bit(fmus, model, tmp_path):
    inst = _stepped(fmus, model, steps=300)
    (tmp_path / "state").write_bytes(_serialized(inst))
    outs = [v.valueReference for v in inst.md.modelVariables if v.causality == "output" and v.type == "Real"]
    here = []
    for k in range(300, 400):
        inst.fmu.doStep(k * 1e-3, 1e-3)   # fmpy raises on a status worse than a warning
        here.append([v.hex() for v in inst.fmu.getReal(outs)])
    code = _CONTINUE.format(tests=str(ROOT / "tests"), fmu=str(fmus[model]), state=str(tmp_path / "state"),
                            first=300, last=400)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == here


# ---- found by the fuzzer (tests/fuzz/fmi_fuzz.c), each once a fmi2Fatal or worse ------------------------
_HANDLES = """
import ctypes, json, sys
sys.path.insert(0, {tests!r})
from fmi_helpers import Instance
a, b = Instance({fmu!r}, name="a"), Instance({fmu!r}, name="b")
for inst in (a, b):
    inst.initialize()
f, dll = a.fmu, a.fmu.dll
out = {{}}
vr = (ctypes.c_uint * 1)(0)
text = (ctypes.c_char_p * 1)(b"x")
out["fmi2SetString"] = dll.fmi2SetString(f.component, vr, 1, text)
out["fmi2GetString"] = dll.fmi2GetString(f.component, vr, 1, text)
size = ctypes.c_size_t()
out["fmi2SetFMUstate of NULL"] = dll.fmi2SetFMUstate(f.component, None)
out["fmi2SerializedFMUstateSize of NULL"] = dll.fmi2SerializedFMUstateSize(f.component, None, ctypes.byref(size))
freed = ctypes.c_void_p()
dll.fmi2GetFMUstate(f.component, ctypes.byref(freed))
handle = freed.value
dll.fmi2FreeFMUstate(f.component, ctypes.byref(freed))
out["fmi2SetFMUstate of a freed state"] = dll.fmi2SetFMUstate(f.component, ctypes.c_void_p(handle))
theirs = ctypes.c_void_p()
b.fmu.dll.fmi2GetFMUstate(b.fmu.component, ctypes.byref(theirs))
out["fmi2SetFMUstate of another instance's"] = dll.fmi2SetFMUstate(f.component, theirs)
out["fmi2SerializeFMUstate of another instance's"] = dll.fmi2SerializeFMUstate(
    f.component, theirs, (ctypes.c_char * 4096)(), 4096)
a.fmu.doStep(0.0, 1e-3)
out["messages"] = a.errors()
print(json.dumps(out))
"""


@pytest.mark.parametrize("model", MODELS)
def test_string_calls_and_bad_state_handles_are_refused_not_fatal(fmus, model):
    """The FMUs have no String variable: pythonfmu raised on fmi2SetString (fmi2Fatal).  A NULL, freed or
    other instance's FMU state reached pythonfmu, which raised or read freed memory.  Now each is fmi2Error
    with its reason, and the instance still steps.  In a subprocess: the old code could crash its host."""
    code = _HANDLES.format(tests=str(ROOT / "tests"), fmu=str(fmus[model]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    messages = out.pop("messages")
    assert out == {k: FMI2_ERROR for k in out}, out
    for says in ("not a String", "the FMU state is NULL", "not an FMU state of this instance"):
        assert any(says in m for m in messages), (says, messages)


def test_a_state_of_the_fmi2_twin_is_refused_by_the_fmi3_fmu(fmus_of):
    """The same block's FMI 2.0 FMU is another FMU (its GUID is not the FMI 3.0 FMU's instantiation token): its
    state is refused; so is a handle that is no state of the instance; the instance steps on."""
    inst = _stepped(fmus_of[3], "ActuatorFaultInjector", steps=0, version=3)
    twin = _stepped(fmus_of[2], "ActuatorFaultInjector", steps=0)
    assert _deserialize(inst, _serialized(twin))[0] == FMI2_ERROR
    assert any("the state is of another FMU or build" in m for m in inst.errors()), inst.log
    assert inst.raw("fmi3SetFMUState", ctypes.c_void_p(12345)) == FMI2_ERROR
    assert inst.step(0.0, 1e-3)[0] == FMI2_OK
    twin.free()
    inst.free()
