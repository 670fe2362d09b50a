"""A controller FMU built without the project's pipeline: the hand-written C of ``linear_controller.c`` compiled with
gcc against FMPy's FMI headers, with a modelDescription.xml written here, for FMI 2.0 or FMI 3.0 co-simulation.

:func:`build_controller_fmu` builds ``<dest_dir>/<model_name>.fmu``; nothing is cached (a build takes well under a
second).  The variables (:data:`VARIABLES`) and their value references are those of the C source's ``VR_*`` enum
(the tests hold the two to each other).
"""
from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

SOURCE = Path(__file__).with_name("linear_controller.c")
CFLAGS = ("-shared", "-fPIC", "-O1", "-Wall")
#: the log category the C source logs its errors in
LOG_CATEGORIES = ("logStatusError",)
#: name -> the exponents of its SI base units (FMI's BaseUnit attributes)
UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
         "s": {"s": 1}}


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str           # input, output or parameter
    unit: str | None = None
    start: float | int | None = None
    integer: bool = False    # FMI 2.0 Integer / FMI 3.0 Int32 (else Real / Float64)
    depends_on: tuple[str, ...] = ()   # the inputs an output depends on
    description: str = ""


_STATE = ("depth", "pitch", "heave", "pitch_rate")
_REFS = tuple(f"{n}_ref" for n in _STATE)
_INPUT_UNITS = {"depth": "m", "pitch": "rad", "heave": "m/s", "pitch_rate": "rad/s", "fin_pos": "rad",
                "cav_pos": "rad"}
_INPUTS = ("depth", "pitch", "heave", "pitch_rate", "fin_pos", "cav_pos") + _REFS
_INPUT_TEXT = {"depth": "depth", "pitch": "pitch angle", "heave": "heave velocity", "pitch_rate": "pitch rate",
               "fin_pos": "fin position (only passed through, to fin_pos_seen)",
               "cav_pos": "cavitator position (only passed through, to cav_pos_seen)",
               **{f"{n}_ref": f"reference {n}" for n in _STATE}}
_GAINS = tuple(f"k_{a}_{s}" for a in ("fin", "cav") for s in ("z", "theta", "w", "q"))

#: the FMU's variables, in the order of the modelDescription (value references as in linear_controller.c)
VARIABLES: tuple[Variable, ...] = (
    *(Variable(n, 1 + i, "input", _INPUT_UNITS[n.removesuffix("_ref")], 0.0, description=_INPUT_TEXT[n])
      for i, n in enumerate(_INPUTS)),
    Variable("u_fin", 11, "output", "rad", depends_on=_STATE + _REFS, description="fin command"),
    Variable("u_cav", 12, "output", "rad", depends_on=_STATE + _REFS, description="cavitator command"),
    Variable("depth_error", 13, "output", "m", depends_on=("depth", "depth_ref"), description="depth - depth_ref"),
    Variable("fin_pos_seen", 14, "output", "rad", depends_on=("fin_pos",), description="fin_pos as received"),
    Variable("cav_pos_seen", 15, "output", "rad", depends_on=("cav_pos",), description="cav_pos as received"),
    *(Variable(n, 16 + i, "parameter", None, 0.0) for i, n in enumerate(_GAINS)),
    Variable("u_fin0", 24, "parameter", "rad", 0.0, description="fin command at zero error"),
    Variable("u_cav0", 25, "parameter", "rad", 0.0, description="cavitator command at zero error"),
    Variable("fault_time", 26, "parameter", "s", 1e300, description="when mode's misbehaviour starts"),
    Variable("mode", 27, "parameter", start=0, integer=True,
             description="0 normal; from fault_time on: 1 doStep error, 2 NaN commands, 3 segfault, 4 hang"),
)
#: FMI 3.0's independent variable
TIME_VR = 0


def build_controller_fmu(dest_dir, fmi_version: int = 2, model_name: str = "LinearDepthController") -> Path:
    """Compile ``linear_controller.c`` for FMI ``fmi_version`` (2 or 3) and package it with its modelDescription.xml
    as ``dest_dir/<model_name>.fmu`` (replaced if there); returns its path.  Raises RuntimeError when gcc fails
    (with its stderr) or is missing."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    token = instantiation_token(fmi_version, model_name)
    description = (_description2 if fmi_version == 2 else _description3)(model_name, token)
    binary = f"binaries/{_platform(fmi_version)}/{model_name}.so"
    fmu = dest / f"{model_name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f".{model_name}-fmi{fmi_version}-", dir=dest) as build:
        library = Path(build) / f"{model_name}.so"
        _compile(fmi_version, token, library)
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", description)
            zf.write(library, binary)
    return fmu


def instantiation_token(fmi_version: int, model_name: str) -> str:
    """The GUID (FMI 2.0) or instantiationToken (FMI 3.0): of the model, the version and this exact source, so that
    a binary is never taken for another's."""
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"supercav-cosim/tests/foreign/{model_name}/fmi{fmi_version}/"
                                                    f"{digest}")) + "}"


def fmpy_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def gcc_command(fmi_version: int, token: str, output) -> list[str]:
    return ["gcc", *CFLAGS, f"-DFMI_MAJOR={fmi_version}", f"-DINSTANTIATION_TOKEN=\"{token}\"",
            f"-I{fmpy_headers()}", str(SOURCE), "-o", str(output), "-lm"]


def _compile(fmi_version: int, token: str, output: Path) -> None:
    command = gcc_command(fmi_version, token, output)
    try:
        done = subprocess.run(command, capture_output=True, text=True)
    except FileNotFoundError:
        raise RuntimeError("gcc not found: it compiles tests/foreign/linear_controller.c") from None
    if done.returncode != 0:
        raise RuntimeError(f"compiling {SOURCE.name} for FMI {fmi_version} failed ({' '.join(command)}):\n"
                           f"{done.stderr}")


def _platform(fmi_version: int) -> str:
    """The binaries folder of this machine: FMI 2.0's linux64, FMI 3.0's x86_64-linux."""
    machine = platform.machine().lower()
    if platform.system() != "Linux" or machine not in ("x86_64", "amd64", "aarch64"):
        raise RuntimeError(f"the foreign controller FMU is built on Linux x86_64 (or aarch64 for FMI 3.0) only, "
                           f"not {platform.system()} {machine}")
    if fmi_version == 2:
        if machine == "aarch64":
            raise RuntimeError("FMI 2.0 names no binaries folder for aarch64 Linux")
        return "linux64"
    return f"{'x86_64' if machine in ('x86_64', 'amd64') else machine}-linux"


def _attrs(**attributes) -> str:
    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in attributes.items() if v is not None and v != "")


def _start(v: Variable) -> str | None:
    return None if v.start is None else (repr(float(v.start)) if not v.integer else str(int(v.start)))


def _unit_definitions() -> str:
    units = "".join(f'    <Unit name="{name}"><BaseUnit {_attrs(**exponents)}/></Unit>\n'
                    for name, exponents in UNITS.items())
    return f"  <UnitDefinitions>\n{units}  </UnitDefinitions>\n"


def _log_categories() -> str:
    categories = "".join(f'    <Category name="{c}" description="errors"/>\n' for c in LOG_CATEGORIES)
    return f"  <LogCategories>\n{categories}  </LogCategories>\n"


_DESCRIPTION = "A linear depth/pitch controller written in C by hand (tests/foreign), not built by the pipeline"
_GENERATION_TOOL = "supercav-cosim tests/foreign/build_controller.py"


def _variable_attributes(v: Variable) -> dict:
    """The attributes of a variable that FMI 2.0's ScalarVariable and FMI 3.0's Float64/Int32 share."""
    return dict(name=v.name, valueReference=v.vr, description=v.description, causality=v.causality,
                variability="fixed" if v.causality == "parameter" else ("discrete" if v.integer else "continuous"),
                initial={"output": "calculated", "parameter": "exact"}.get(v.causality))


def _dependencies(v: Variable, key) -> str:
    return " ".join(str(key[d]) for d in v.depends_on)


def _head(fmi_version: str, model_name: str, token: dict, implementation: dict, **more) -> str:
    """The XML declaration, the root element's start tag (``token``: the GUID or instantiationToken attribute;
    ``more``, attributes after the others) and the CoSimulation element."""
    root = _attrs(fmiVersion=fmi_version, modelName=model_name, **token, description=_DESCRIPTION,
                  generationTool=_GENERATION_TOOL, variableNamingConvention="flat", **more)
    cosim = _attrs(modelIdentifier=model_name, canHandleVariableCommunicationStepSize="true", **implementation)
    return f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription {root}>\n  <CoSimulation {cosim}/>\n'


_DEFAULT_EXPERIMENT = '  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>\n'


def _description2(model_name: str, guid: str) -> str:
    index = {v.name: i for i, v in enumerate(VARIABLES, start=1)}   # ScalarVariable indices, from 1
    variables = "".join(
        f"    <ScalarVariable {_attrs(**_variable_attributes(v))}>"
        f"<{'Integer' if v.integer else 'Real'} {_attrs(unit=v.unit, start=_start(v))}/></ScalarVariable>\n"
        for v in VARIABLES)
    outputs = [v for v in VARIABLES if v.causality == "output"]
    unknowns = "".join(f'      <Unknown index="{index[v.name]}" dependencies="{_dependencies(v, index)}"/>\n'
                       for v in outputs)
    initial = "".join(f'      <Unknown index="{index[v.name]}"/>\n' for v in outputs)
    implementation = dict(canGetAndSetFMUstate="false", canSerializeFMUstate="false",
                          providesDirectionalDerivative="false")
    return (_head("2.0", model_name, {"guid": guid}, implementation, numberOfEventIndicators=0)
            + _unit_definitions() + _log_categories() + _DEFAULT_EXPERIMENT
            + f"  <ModelVariables>\n{variables}  </ModelVariables>\n"
            + "  <ModelStructure>\n"
            + f"    <Outputs>\n{unknowns}    </Outputs>\n"
            + f"    <InitialUnknowns>\n{initial}    </InitialUnknowns>\n"
            + "  </ModelStructure>\n</fmiModelDescription>\n")


def _description3(model_name: str, token: str) -> str:
    vr = {v.name: v.vr for v in VARIABLES}
    time = _attrs(name="time", valueReference=TIME_VR, description="simulation time", causality="independent",
                  variability="continuous", unit="s")
    variables = f"    <Float64 {time}/>\n" + "".join(
        f"    <{'Int32' if v.integer else 'Float64'} "
        f"{_attrs(**_variable_attributes(v), unit=v.unit, start=_start(v))}/>\n"
        for v in VARIABLES)
    outputs = [v for v in VARIABLES if v.causality == "output"]
    structure = "".join(f'    <Output valueReference="{v.vr}" dependencies="{_dependencies(v, vr)}"/>\n'
                        for v in outputs)
    structure += "".join(f'    <InitialUnknown valueReference="{v.vr}"/>\n' for v in outputs)
    implementation = dict(canGetAndSetFMUState="false", canSerializeFMUState="false",
                          providesDirectionalDerivatives="false", providesAdjointDerivatives="false",
                          hasEventMode="false")
    return (_head("3.0", model_name, {"instantiationToken": token}, implementation)
            + _unit_definitions() + _log_categories() + _DEFAULT_EXPERIMENT
            + f"  <ModelVariables>\n{variables}  </ModelVariables>\n"
            + f"  <ModelStructure>\n{structure}  </ModelStructure>\n</fmiModelDescription>\n")


if __name__ == "__main__":   # python tests/foreign/build_controller.py DEST [2|3]
    import sys
    print(build_controller_fmu(sys.argv[1] if len(sys.argv) > 1 else os.getcwd(),
                               int(sys.argv[2]) if len(sys.argv) > 2 else 2))
