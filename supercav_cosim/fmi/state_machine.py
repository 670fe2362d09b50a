"""The slave's states and FMI 2.0's table of the calls legal in each, declared once (as the Modelica Reference-FMUs'
fmi2Functions.c does): the native shim's FMI 2.0 function table (native/fmi2_functions.c, its LEGAL_* masks) is
held to it by tests/fmi/test_fmi_state_machine.py, and the property tests' oracle reads it
(tests/fmi/test_fmi_call_sequences.py).  This module runs inside the FMUs: it imports nothing."""
from __future__ import annotations

#: the instance's modes, by the code stored in the buffer's mode slot: the FMI states of the shim's state machine
#: (fmi/native/shim.h SHIM_*, in this order; tests/fmi/test_fmi_state_machine.py checks it).  "error": the model
#: failed; only gets, FMU state, reset and free are then legal.  "step_failed" (FMI 2.0's stepFailed): fmi2DoStep
#: returned fmi2Discard because the model cannot go on (a vehicle outside its envelope),
#: fmi2GetBooleanStatus(fmi2Terminated) is true and fmi2GetRealStatus(fmi2LastSuccessfulTime) the time it stopped
#: at; fmi2Terminate is legal too
MODES = ("instantiated", "initialization", "step", "error", "terminated", "step_failed")
_GET_STATES = ("initialization", "step", "error", "terminated", "step_failed")
_SET_STATES = ("instantiated", "initialization", "step")
#: FMI 2.0's state table (as the Modelica Reference-FMUs' fmi2Functions.c): the modes in which each call is
#: legal; fmi2Instantiate, fmi2FreeInstance and fmi2Reset are legal in every mode.  Declared here once:
#: fmi/native/fmi2_functions.c's LEGAL_* masks are held to it by tests/fmi/test_fmi_state_machine.py, and the
#: property tests' oracle reads it (tests/fmi/test_fmi_call_sequences.py)
FMI2_LEGAL = {
    "fmi2SetupExperiment": ("instantiated",),
    "fmi2EnterInitializationMode": ("instantiated",),
    "fmi2ExitInitializationMode": ("initialization",),
    "fmi2DoStep": ("step",),
    "fmi2Terminate": ("step", "step_failed"),
    **dict.fromkeys(("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"), _GET_STATES),
    **dict.fromkeys(("fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"), _SET_STATES),
    **dict.fromkeys(("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                     "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"), MODES),
    **dict.fromkeys(("fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
                     "fmi2GetStringStatus"), ("step", "error", "terminated", "step_failed")),
}
#: a parameter (variability fixed) takes a new value only in these modes
FIXED_PARAMETER_MODES = ("instantiated", "initialization")
