"""Property-based tests (Hypothesis): generated and mutated scenario files, and random FMI call sequences in the
C host.  Example counts fit the suite's time; SUPERCAV_HYPOTHESIS_PROFILE=nightly tries 20 times as many."""
import contextlib
import io
import math
import os
import subprocess
from pathlib import Path

import pytest
from fmi_helpers import BLOCKS
from fmpy import extract, read_model_description
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from paths import ROOT

from supercav_cosim import run
from supercav_cosim.cosim.fmi2 import FMI2_ERROR, FMI2_OK
from supercav_cosim.fmi.slave import FIXED_PARAMETER_MODES, FMI2_LEGAL
from supercav_cosim.loop_description import LOOP
from supercav_cosim.model.blocks import ControllerBlock
from supercav_cosim.model.specs import real_value_error

settings.register_profile("suite", max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
settings.register_profile("nightly", max_examples=800, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
settings.load_profile(os.environ.get("SUPERCAV_HYPOTHESIS_PROFILE", "suite"))

# ---------------------------------------------------------------------------------------------
# (a) scenario files
# ---------------------------------------------------------------------------------------------
SECTIONS = {**{c.section: c.block.PARAMETERS for c in LOOP.components if c.block is not ControllerBlock},
            "controller": [s for s in ControllerBlock.PARAMETERS if not s.name.startswith(("reference.", "law"))],
            "reference": [s for s in ControllerBlock.PARAMETERS if s.name.startswith("reference.")]}
#: keys whose value sets the cost of a run: only invalid values are generated for them
COSTLY = {"simulation.stop", "simulation.step", "plant.substeps"}
ODD_VALUES = st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(1e308), st.just(-1e308),
                       st.just(5e-324), st.just(0), st.just(-1), st.booleans(), st.text(max_size=5),
                       st.lists(st.integers(), max_size=2), st.floats(allow_nan=False, width=64))
INVALID_COST = st.one_of(st.just(math.nan), st.just(-1.0), st.just(0), st.just("fast"), st.just(True),
                         st.just(math.inf))


def _key(section, spec):
    name = spec.name[len("reference."):] if section == "reference" else spec.name
    return f"{section}.{name}"


ALL_KEYS = ["simulation.stop", "simulation.step", "simulation.laws", "simulation.coupling"] + [
    _key(sec, s) for sec, specs in SECTIONS.items() for s in specs]


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _toml(flat: dict) -> str:
    tables: dict[str, dict] = {}
    for key, v in flat.items():
        table, _, name = key.rpartition(".")
        tables.setdefault(table, {})[name] = v
    out = []
    for table, entries in tables.items():
        out.append(f"[{table}]" if table else "")
        out += [f'"{k}" = {_toml_value(v)}' if "." in k else f"{k} = {_toml_value(v)}" for k, v in entries.items()]
    return "\n".join(out) + "\n"


@st.composite
def scenarios(draw):
    flat = {"simulation.stop": 0.03, "simulation.step": 0.001, "simulation.laws": ["ftc", "backstepping"],
            "reference.kind": "setpoint", "reference.z": -1.0}
    for _ in range(draw(st.integers(0, 4))):
        what = draw(st.sampled_from(["set", "set", "set", "delete", "unknown"]))
        key = draw(st.sampled_from(ALL_KEYS))
        if what == "delete":
            flat.pop(key, None)
        elif what == "unknown":
            flat[f"{key.rsplit('.', 1)[0]}.no_such_{draw(st.integers(0, 9))}"] = 1.0
        else:
            flat[key] = draw(INVALID_COST if key in COSTLY else ODD_VALUES)
    return flat


@given(flat=scenarios())
def test_a_generated_scenario_runs_or_gives_one_line_and_exit_2(tmp_path_factory, flat):
    d = tmp_path_factory.mktemp("scn")
    path = d / "fuzz.toml"
    path.write_text(_toml(flat), encoding="utf-8")
    out = d / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = run.main([str(path), "--out", str(out), "--engine", "monolithic", "--quiet"])
    lines = err.getvalue().strip().splitlines()
    assert code in (0, 2, 3), (code, err.getvalue())
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}"), err.getvalue()
        assert not out.exists() or not any(out.iterdir())
    else:
        assert (out / "fuzz" / "metrics.json").is_file()
        assert all(line.startswith("diverged:") for line in lines), err.getvalue()


# ---------------------------------------------------------------------------------------------
# (b) FMI call sequences in the C host
# ---------------------------------------------------------------------------------------------
VALUES = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 1.0, -1.0]),
                   st.floats(-10.0, 10.0, allow_nan=False))


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    import fmpy
    exe = tmp_path_factory.mktemp("host") / "fmu_host"
    subprocess.run(["gcc", "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(ROOT / "tests/c_host/fmu_host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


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
                elif status != FMI2_OK:  # the model failed (left its envelope): only reset helps
                    state = "error"
        # after fmi2Reset a legal sequence gives what a fresh instance gives
        assert lines[len(cmds) + 1:] == fresh, (cmds, lines[len(cmds):], fresh)

    check()
