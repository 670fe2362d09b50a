/*
 * supercav-cosim FMI 2.0 co-simulation interface: the FMI 2.0 function table and its state machine (as the
 * Modelica Reference-FMUs' fmi2Functions.c: the states in which each call is legal), over the native shim of
 * the shim_*.c files (shim.h), with which it is linked into an FMI 2.0 FMU's binary.  Each function checks the call
 * against the table and hands it to the shim.
 */
#include "fmi2Functions.h"
#include "shim.h"

/* which call is legal in which states ("error": the model failed; only gets, the FMU-state calls, fmi2Reset and
   fmi2FreeInstance are then allowed; "step failed": fmi2DoStep returned fmi2Discard, the slave wants the simulation
   to terminate, and fmi2Terminate is allowed too) */
#define LEGAL_fmi2SetupExperiment SHIM_IN(SHIM_INSTANTIATED)
#define LEGAL_fmi2EnterInitializationMode SHIM_IN(SHIM_INSTANTIATED)
#define LEGAL_fmi2ExitInitializationMode SHIM_IN(SHIM_INITIALIZATION)
#define LEGAL_fmi2Terminate (SHIM_IN(SHIM_STEP_COMPLETE) | SHIM_IN(SHIM_STEP_FAILED))
#define LEGAL_fmi2DoStep SHIM_IN(SHIM_STEP_COMPLETE)
#define LEGAL_GET (SHIM_IN(SHIM_INITIALIZATION) | SHIM_IN(SHIM_STEP_COMPLETE) | SHIM_IN(SHIM_ERROR) | \
                   SHIM_IN(SHIM_TERMINATED) | SHIM_IN(SHIM_STEP_FAILED))
#define LEGAL_SET (SHIM_IN(SHIM_INSTANTIATED) | SHIM_IN(SHIM_INITIALIZATION) | SHIM_IN(SHIM_STEP_COMPLETE))
#define LEGAL_FMU_STATE SHIM_IN_ANY
#define LEGAL_STATUS (SHIM_IN(SHIM_STEP_COMPLETE) | SHIM_IN(SHIM_ERROR) | SHIM_IN(SHIM_TERMINATED) | \
                      SHIM_IN(SHIM_STEP_FAILED))

#define REQUIRE(c, function, states)                                   \
    do {                                                               \
        if (!(c)) return fmi2Error;                                    \
        if (!shim_legal(c, function, states)) return fmi2Error;        \
    } while (0)

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!functions || !functions->logger) return NULL;
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                          "logStatusError", "fmi2Instantiate: this FMU is for co-simulation only");
        return NULL;
    }
    return shim_instantiate(instanceName, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { shim_free_instance(c); }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    return shim_set_debug_logging(c, loggingOn, nCategories, categories);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    REQUIRE(c, "fmi2SetupExperiment", LEGAL_fmi2SetupExperiment);
    return shim_setup_experiment(c, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                                 stopTime);
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    REQUIRE(c, "fmi2EnterInitializationMode", LEGAL_fmi2EnterInitializationMode);
    return shim_enter_initialization_mode(c);
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    REQUIRE(c, "fmi2ExitInitializationMode", LEGAL_fmi2ExitInitializationMode);
    return shim_exit_initialization_mode(c);
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    REQUIRE(c, "fmi2Terminate", LEGAL_fmi2Terminate);
    return shim_terminate(c);
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { return shim_reset(c); }

/* ---- values ---- */
#define SETTER(name, shim, ctype)                                                                          \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[]) \
    {                                                                                                      \
        REQUIRE(c, #name, LEGAL_SET);                                                                      \
        return shim(c, #name, vr, nvr, value);                                                             \
    }
#define GETTER(name, shim, ctype)                                                                          \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[])  \
    {                                                                                                      \
        REQUIRE(c, #name, LEGAL_GET);                                                                      \
        return shim(c, #name, vr, nvr, value);                                                             \
    }
SETTER(fmi2SetReal, shim_set_real, fmi2Real)
SETTER(fmi2SetInteger, shim_set_integer, fmi2Integer)
SETTER(fmi2SetBoolean, shim_set_boolean, fmi2Boolean)
GETTER(fmi2GetReal, shim_get_real, fmi2Real)
GETTER(fmi2GetInteger, shim_get_integer, fmi2Integer)
GETTER(fmi2GetBoolean, shim_get_boolean, fmi2Boolean)

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    REQUIRE(c, "fmi2GetString", LEGAL_GET);
    (void)value;
    return shim_no_strings(c, "fmi2GetString", vr, nvr);
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    REQUIRE(c, "fmi2SetString", LEGAL_SET);
    (void)value;
    return shim_no_strings(c, "fmi2SetString", vr, nvr);
}

/* ---- FMU state ---- */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    REQUIRE(c, "fmi2GetFMUstate", LEGAL_FMU_STATE);
    return shim_get_fmu_state(c, "fmi2GetFMUstate", state);
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    REQUIRE(c, "fmi2SetFMUstate", LEGAL_FMU_STATE);
    return shim_set_fmu_state(c, "fmi2SetFMUstate", state);
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    REQUIRE(c, "fmi2FreeFMUstate", LEGAL_FMU_STATE);
    return shim_free_fmu_state(c, "fmi2FreeFMUstate", state);
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    REQUIRE(c, "fmi2SerializedFMUstateSize", LEGAL_FMU_STATE);
    return shim_serialized_fmu_state_size(c, "fmi2SerializedFMUstateSize", state, size);
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    REQUIRE(c, "fmi2SerializeFMUstate", LEGAL_FMU_STATE);
    return shim_serialize_fmu_state(c, "fmi2SerializeFMUstate", state, bytes, size);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *state)
{
    REQUIRE(c, "fmi2DeSerializeFMUstate", LEGAL_FMU_STATE);
    return shim_deserialize_fmu_state(c, "fmi2DeSerializeFMUstate", bytes, size, state);
}

/* ---- what the FMUs do not have ---- */
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return shim_unsupported(c, "fmi2GetDirectionalDerivative");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return shim_unsupported(c, "fmi2SetRealInputDerivatives");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return shim_unsupported(c, "fmi2GetRealOutputDerivatives");
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { return shim_unsupported(c, "fmi2CancelStep"); }

/* ---- the step and the status queries ---- */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    REQUIRE(c, "fmi2DoStep", LEGAL_fmi2DoStep);
    return shim_do_step(c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}

#define STATUS_QUERY(name, shim, type)                                                                  \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2StatusKind s, type *value)                  \
    {                                                                                                  \
        REQUIRE(c, #name, LEGAL_STATUS);                                                               \
        return shim(c, s, value);                                                                      \
    }
STATUS_QUERY(fmi2GetStatus, shim_get_status, fmi2Status)
STATUS_QUERY(fmi2GetRealStatus, shim_get_real_status, fmi2Real)
STATUS_QUERY(fmi2GetIntegerStatus, shim_get_integer_status, fmi2Integer)
STATUS_QUERY(fmi2GetBooleanStatus, shim_get_boolean_status, fmi2Boolean)
STATUS_QUERY(fmi2GetStringStatus, shim_get_string_status, fmi2String)
