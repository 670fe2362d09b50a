"""Property-based tests (Hypothesis) of the FMUs: random FMI call sequences in the C host get the answers of the
declared state table and value rule.  Example counts: conftest.py's profiles."""
import math
import os
import subprocess

import pytest
from fmi_helpers import BLOCKS
from fmpy import extract, read_model_description
from hypothesis import given, settings
from hypothesis import strategies as st

from supercav_cosim.cosim.status import FMI2_DISCARD, FMI2_ERROR, FMI2_OK
from supercav_cosim.fmi.state_machine import FIXED_PARAMETER_MODES, FMI2_LEGAL
from supercav_cosim.model.specs import real_value_error

VALUES = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 1.0, -1.0]),
                   st.floats(-10.0, 10.0, allow_nan=False))


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    out = {}
    for model, path in fmus.items():
        d = tmp_path_factory.mktemp(model)
        extract(str(path), str(d))
        md = read_model_description(str(path))
        out[model] = (d, md)
    return out


@st.composite
def call_sequences(draw, n_vars):
    cmds = []
    for _ in range(draw(st.integers(1, 12))):
        kind = draw(st.sampled_from(["init", "set", "set", "set", "get", "step", "step", "reset"]))
        if kind == "init":
            cmds.append(("init", "0"))
        elif kind == "set":
            cmds.append(("set", str(draw(st.integers(0, n_vars + 2))), repr(draw(VALUES))))
        elif kind == "get":
            cmds.append(("get", str(draw(st.integers(0, n_vars + 2)))))
        elif kind == "step":
            cmds.append(("step", str(draw(st.integers(1, 5))), repr(draw(st.sampled_from(
                [1e-3, 1e-2, 0.0, -1e-3, math.nan, math.inf, 5e-324])))))
        else:
            cmds.append(("reset",))
    return cmds


def _host(c_host, d, md, cmds):
    args = [str(c_host), str(d), md.coSimulation.modelIdentifier, md.guid, "instantiate", "x"]
    args += [a for c in cmds for a in c] + ["free"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120, env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 0 and r.stdout.rstrip().endswith("free"), (r.returncode, r.stdout[-3000:], r.stderr[-2000:])
    return [line.split() for line in r.stdout.splitlines() if not line.startswith(("log ", "dlopen"))][1:-1]


def _epilogue(md, block):
    """A legal sequence: reset, initialise, set inputs, step, read every Real output."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cmds = [("reset",), ("init", "0")]
    cmds += [("set", str(vr[s.name]), repr(0.01 * (i + 1))) for i, s in enumerate(block.INPUTS[:4])]
    cmds += [("step", "20", "0.001")]
    cmds += [("get", str(vr[s.name])) for s in block.OUTPUTS if s.kind is float]
    return cmds


@pytest.mark.parametrize("model", list(BLOCKS))
def test_random_fmi_call_sequences_get_the_state_machines_answers(c_host, unzipped, model):
    d, md = unzipped[model]
    block = BLOCKS[model]
    specs = {s.name: s for s in block.PARAMETERS + block.INPUTS}
    variables = {v.valueReference: v for v in md.modelVariables}
    fresh = _host(c_host, d, md, _epilogue(md, block)[1:])  # a fresh instance, no reset

    @given(cmds=call_sequences(len(variables)))
    @settings(parent=settings.get_profile(os.environ.get("SUPERCAV_HYPOTHESIS_PROFILE", "suite")))
    def check(cmds):
        tail = _epilogue(md, block)
        lines = _host(c_host, d, md, cmds + tail)
        state = "instantiated"
        for cmd, line in zip(cmds, lines):
            status = int(line[1] if cmd[0] in ("init", "step", "reset") else line[2])
            if cmd[0] == "init":
                if state not in FMI2_LEGAL["fmi2EnterInitializationMode"]:
                    assert status == FMI2_ERROR, (cmd, state)
                else:
                    state = "step" if status == FMI2_OK else "error"
            elif cmd[0] == "reset":
                assert status == FMI2_OK
                state = "instantiated"
            elif cmd[0] == "set":
                v = variables.get(int(cmd[1]))
                value = float(cmd[2])
                legal = state in FMI2_LEGAL["fmi2SetReal"] and v is not None and v.type == "Real" \
                    and v.causality in ("parameter", "input") \
                    and (v.causality != "parameter" or state in FIXED_PARAMETER_MODES)
                expected = FMI2_OK if legal and real_value_error(specs[v.name], value) is None else FMI2_ERROR
                assert status == expected, (cmd, state, v.name if v else None)
            elif cmd[0] == "get":
                v = variables.get(int(cmd[1]))
                if state not in FMI2_LEGAL["fmi2GetReal"] or v is None or v.type != "Real":
                    assert status == FMI2_ERROR, (cmd, state)
                elif status != FMI2_OK:  # computing outputs may find the parameters inconsistent
                    assert v.causality == "output" and state != "step"
                    state = "error"
            else:  # step
                h = float(cmd[2])
                if state not in FMI2_LEGAL["fmi2DoStep"] or not (0.0 < h < math.inf):
                    assert status == FMI2_ERROR, (cmd, state)
                elif status == FMI2_DISCARD:  # the vehicle left the model's envelope: the FMU asks to terminate
                    state = "step_failed"
                elif status != FMI2_OK:  # the model failed: only reset helps
                    state = "error"
        # after fmi2Reset a legal sequence gives what a fresh instance gives
        assert lines[len(cmds) + 1:] == fresh, (cmds, lines[len(cmds):], fresh)

    check()
