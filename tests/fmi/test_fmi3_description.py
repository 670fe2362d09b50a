"""The FMI 3.0 modelDescription.xml of each block (supercav_cosim/fmi/fmi3_description.py, from the block's
variables table): valid against the FMI 3.0 schema (fmpy's validation), value references unique with one independent
variable, and the same declarations as the FMI 2.0 FMU built from the same block."""
import pytest
from fmi_helpers import BLOCKS, MODELS
from fmpy import read_model_description

from supercav_cosim import __version__
from supercav_cosim.fmi.fmi3_description import model_description3
from supercav_cosim.fmi.slave import AUTHOR, LICENSE, LOG_CATEGORIES
from supercav_cosim.fmi.variables import variables

TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _fmi3(model, tmp_path, **kw):
    xml = model_description3(variables(BLOCKS[model]), model, "{6e3b4f4c-0000-4000-8000-000000000000}", "a test",
                             "supercav-cosim", __version__, AUTHOR, LICENSE, LOG_CATEGORIES, (0.0, 20.0, 1e-3), **kw)
    path = tmp_path / "modelDescription.xml"
    path.write_bytes(xml)
    return path


@pytest.mark.parametrize("model", MODELS)
def test_the_fmi3_description_is_valid_and_declares_what_the_fmi2_fmu_does(fmus, model, tmp_path):
    md3 = read_model_description(str(_fmi3(model, tmp_path, has_event_mode=True)), validate=True)
    md2 = read_model_description(str(fmus[model]))
    assert md3.fmiVersion == "3.0" and md3.coSimulation.modelIdentifier == model
    vrs = [v.valueReference for v in md3.modelVariables]
    assert len(set(vrs)) == len(vrs)
    [time] = [v for v in md3.modelVariables if v.causality == "independent"]
    assert time.name == "time" and time.type == "Float64"
    v3 = {v.name: v for v in md3.modelVariables if v.causality != "independent"}
    assert set(v3) == {v.name for v in md2.modelVariables}
    for v2 in md2.modelVariables:
        v = v3[v2.name]
        assert (v.type, v.valueReference, v.causality, v.variability, v.description, v.unit, v.min, v.max) == (
            TYPES[v2.type], v2.valueReference, v2.causality, v2.variability, v2.description, v2.unit, v2.min,
            v2.max), v2.name
        if v2.causality != "output":
            assert v.start == v2.start, v2.name
    deps2 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md2.outputs}
    deps3 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md3.outputs}
    assert deps3 == deps2


def test_the_validation_path_rejects_a_broken_description(tmp_path):
    """So that the test above can fail: a duplicated value reference is refused by the same reader."""
    path = _fmi3("SupercavitatingVehicle", tmp_path)
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace('valueReference="1"', 'valueReference="0"', 1), encoding="utf-8")
    with pytest.raises(Exception, match="(?i)value ?reference"):
        read_model_description(str(path), validate=True)
