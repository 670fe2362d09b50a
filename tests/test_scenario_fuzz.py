"""Property-based tests (Hypothesis) of the scenario files: generated and mutated scenarios run, or give one line
and exit 2.  Example counts fit the suite's time (conftest.py's profiles; SUPERCAV_HYPOTHESIS_PROFILE=nightly
tries 20 times as many)."""
import contextlib
import io
import math

from hypothesis import given
from hypothesis import strategies as st

from supercav_cosim import run
from supercav_cosim.loop.description import LOOP
from supercav_cosim.model.blocks.controller_block import ControllerBlock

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
