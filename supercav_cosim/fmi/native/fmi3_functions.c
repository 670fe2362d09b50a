/*
 * supercav-cosim FMI 3.0 co-simulation interface: the FMI 3.0 function table and its state machine.
 *
 * Linked into an FMI 3.0 FMU's binary with the native shim (the shim_*.c files: the interpreter loader, the Python
 * bridge, the C-side value cache and the serialized-state header: shim.h), as fmi2_functions.c is into an FMI 2.0
 * one.  Each function checks the call against the FMI 3.0 states and hands it to the shim.  What this file
 * adds to the shim:
 *   - the FMI 3.0 states (as the Modelica Reference-FMUs' fmi3Functions.c: a mask of legal states per call),
 *     with event mode for an importer that instantiates with eventModeUsed;
 *   - the variable types: Float64, Int32 and Boolean are the FMUs' (FMI 2.0 Real, Integer, Boolean), plus the
 *     independent variable "time" (value reference = the number of variables); a call of any other type, and
 *     every function of a capability the modelDescription.xml does not claim, returns fmi3Error with a message;
 *   - fault events: a step that reaches the onset or end of an enabled fault window (shim_next_event) asks
 *     for event handling (eventHandlingNeeded, when eventModeUsed), and with earlyReturnAllowed a step that
 *     crosses one returns at it (earlyReturn, lastSuccessfulTime);
 *   - the host's log callback, which gets the shim's messages with the FMI 2.0 function names in them
 *     replaced by the FMI 3.0 ones the host called.
 *
 * The table's files (what they share: fmi3_internal.h): this one, the states, the log callback, instantiation,
 * the life cycle, the FMU state and the step; fmi3_values.c, the values (Float64 with "time", Int32, Boolean);
 * fmi3_unsupported.c, the calls of the types and capabilities this FMU does not have.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3_internal.h"

/* ---- the states (fmi3_internal.h) ------------------------------------------------------------------------ */
static const char *F3_STATE_NAMES[F3_N_STATES] = {"Instantiated", "Initialization Mode", "Event Mode",
                                                  "Step Mode", "Terminated", "error"};

static int state_of(const Instance *i)
{
    return shim_state(i->inner) == SHIM_ERROR ? F3_ERROR : i->state;
}

/* ---- logging ----------------------------------------------------------------------------------------- */
/* FMI 2.0 names in the slave's messages (fmi/slave.py writes them), and what a host of this FMI 3.0 FMU called */
static const char *RENAMED[][2] = {
    {"fmi2SetReal", "fmi3SetFloat64"}, {"fmi2GetReal", "fmi3GetFloat64"}, {"fmi2SetInteger", "fmi3SetInt32"},
    {"fmi2GetInteger", "fmi3GetInt32"}, {"fmi2SetBoolean", "fmi3SetBoolean"}, {"fmi2GetBoolean", "fmi3GetBoolean"},
    {"fmi2DoStep", "fmi3DoStep"}, {"fmi2GetFMUstate", "fmi3GetFMUState"}, {"fmi2SetFMUstate", "fmi3SetFMUState"},
    {"fmi2FreeFMUstate", "fmi3FreeFMUState"}, {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
    {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"}, {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
    {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2EnterInitializationMode", "fmi3EnterInitializationMode"},
    {"fmi2ExitInitializationMode", "fmi3ExitInitializationMode"}, {"fmi2Terminate", "fmi3Terminate"},
    {"fmi2Reset", "fmi3Reset"}, {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
};

static void renamed(const char *text, char *out, size_t n)
{
    size_t j = 0;
    while (*text && j + 1 < n) {
        int done = 0;
        if (text[0] == 'f' && strncmp(text, "fmi2", 4) == 0) {
            for (size_t k = 0; k < sizeof RENAMED / sizeof RENAMED[0] && !done; ++k) {
                const size_t len = strlen(RENAMED[k][0]);
                const char next = text[len];
                if (strncmp(text, RENAMED[k][0], len) == 0 && !(next >= 'A' && next <= 'Z') &&
                    !(next >= 'a' && next <= 'z')) {
                    j += (size_t)snprintf(out + j, n - j, "%s", RENAMED[k][1]);
                    if (j >= n) j = n - 1;
                    text += len;
                    done = 1;
                }
            }
        }
        if (!done) out[j++] = *text++;
    }
    out[j] = '\0';
}

/* the shim's logger for this instance: formats, renames, passes on to the host's log callback */
static void bridge_logger(fmi2ComponentEnvironment environment, fmi2String instanceName, fmi2Status status,
                          fmi2String category, fmi2String message, ...)
{
    Instance *i = I(environment);
    (void)instanceName;
    if (!i || !i->log_message) return;
    char text[4096], out[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "", ap);
    va_end(ap);
    renamed(text, out, sizeof out);
    i->log_message(i->environment, (fmi3Status)status, category ? category : "", out);
}

void log_error(Instance *i, const char *fmt, ...)
{
    if (!i->log_message) return;
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    i->log_message(i->environment, fmi3Error, "logStatusError", text);
}

/* 1 when `function` is legal in the instance's state; otherwise 0, and the refusal logged */
int legal(Instance *i, const char *function, int mask)
{
    const int st = state_of(i);
    if ((1 << st) & mask) return 1;
    log_error(i, "%s is not allowed in state %s", function, F3_STATE_NAMES[st]);
    return 0;
}

/* ---- instantiation --------------------------------------------------------------------------------------- */
FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                     fmi3String resourcePath, fmi3Boolean visible,
                                                     fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                                     fmi3Boolean earlyReturnAllowed,
                                                     const fmi3ValueReference requiredIntermediateVariables[],
                                                     size_t nRequiredIntermediateVariables,
                                                     fmi3InstanceEnvironment instanceEnvironment,
                                                     fmi3LogMessageCallback logMessage,
                                                     fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)requiredIntermediateVariables;
    Instance *i = (Instance *)calloc(1, sizeof *i);
    if (!i) return NULL;
    i->environment = instanceEnvironment;
    i->log_message = logMessage;
    i->name = strdup(instanceName ? instanceName : "");
    i->event_mode_used = eventModeUsed;
    i->early_return_allowed = earlyReturnAllowed;
    if (intermediateUpdate || nRequiredIntermediateVariables) {
        log_error(i, "fmi3InstantiateCoSimulation: this FMU provides no intermediate update "
                     "(providesIntermediateUpdate=\"false\")");
        free(i->name);
        free(i);
        return NULL;
    }
    /* the shim takes FMI 3.0's resourcePath as the path it is (FMI 2.0's location is a URI) */
    i->callbacks.logger = bridge_logger;
    i->callbacks.allocateMemory = allocate;
    i->callbacks.freeMemory = free;
    i->callbacks.componentEnvironment = i;
    i->inner = shim_instantiate(instanceName, instantiationToken, resourcePath, &i->callbacks, visible ? fmi2True : fmi2False,
                                loggingOn ? fmi2True : fmi2False);
    if (!i->inner) {
        free(i->name);
        free(i);
        return NULL;
    }
    i->state = F3_INSTANTIATED;
    return i;
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn,
                                                      fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU is for co-simulation only");
    (void)instanceName;
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                           fmi3String resourcePath, fmi3Boolean visible,
                                                           fmi3Boolean loggingOn,
                                                           fmi3InstanceEnvironment instanceEnvironment,
                                                           fmi3LogMessageCallback logMessage,
                                                           fmi3ClockUpdateCallback clockUpdate,
                                                           fmi3LockPreemptionCallback lockPreemption,
                                                           fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU is for co-simulation only");
    return NULL;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance)
{
    if (!instance) return;
    Instance *i = I(instance);
    shim_free_instance(i->inner); /* the shim logs nothing more to this instance */
    free(i->name);
    free(i);
}

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[])
{
    REQUIRE(instance, "fmi3SetDebugLogging", MASK_fmi3SetDebugLogging);
    return (fmi3Status)shim_set_debug_logging(I(instance)->inner, loggingOn ? fmi2True : fmi2False, nCategories,
                                              categories);
}

/* ---- life cycle ------------------------------------------------------------------------------------------ */
/* a forwarded call's status; the state becomes `next` when it succeeded */
static fmi3Status moved(Instance *i, fmi2Status st, int next)
{
    if (st <= fmi2Warning) i->state = next;
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    REQUIRE(instance, "fmi3EnterInitializationMode", MASK_fmi3EnterInitializationMode);
    Instance *i = I(instance);
    fmi2Status st = shim_setup_experiment(i->inner, "fmi3EnterInitializationMode", toleranceDefined ? fmi2True : fmi2False,
                                          tolerance, startTime, stopTimeDefined ? fmi2True : fmi2False, stopTime);
    if (st > fmi2Warning) return (fmi3Status)st;
    return moved(i, shim_enter_initialization_mode(i->inner), F3_INITIALIZATION);
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    REQUIRE(instance, "fmi3ExitInitializationMode", MASK_fmi3ExitInitializationMode);
    Instance *i = I(instance);
    return moved(i, shim_exit_initialization_mode(i->inner), i->event_mode_used ? F3_EVENT : F3_STEP);
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    REQUIRE(instance, "fmi3EnterEventMode", MASK_fmi3EnterEventMode);
    Instance *i = I(instance);
    if (!i->event_mode_used) {
        log_error(i, "fmi3EnterEventMode: the instance was created without eventModeUsed");
        return fmi3Error;
    }
    i->state = F3_EVENT;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    REQUIRE(instance, "fmi3EnterStepMode", MASK_fmi3EnterStepMode);
    I(instance)->state = F3_STEP;
    return fmi3OK;
}

/* The blocks have no discrete states of their own to update at an event: a fault window's onset and end take
 * effect in the step that follows (model/actuators.py), so the event iteration ends at once. */
FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    REQUIRE(instance, "fmi3UpdateDiscreteStates", MASK_fmi3UpdateDiscreteStates);
    Instance *i = I(instance);
    const double t = shim_time(i->inner), next = shim_next_event(i->inner, t, INFINITY);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = next < INFINITY;
    if (nextEventTime) *nextEventTime = next < INFINITY ? next : 0.0;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance)
{
    REQUIRE(instance, "fmi3Terminate", MASK_fmi3Terminate);
    Instance *i = I(instance);
    return moved(i, shim_terminate(i->inner), F3_TERMINATED);
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance)
{
    REQUIRE(instance, "fmi3Reset", MASK_fmi3Reset);
    Instance *i = I(instance);
    return moved(i, shim_reset(i->inner), F3_INSTANTIATED);
}

/* ---- FMU state: the shim's (its live-handle registry and serialized-state header) --------------------- */
FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE(instance, "fmi3GetFMUState", MASK_FMU_STATE);
    return (fmi3Status)shim_get_fmu_state(I(instance)->inner, "fmi3GetFMUState", (fmi2FMUstate *)FMUState);
}

/* a state restored: the FMI 3.0 state follows the shim's (in step mode an importer that uses events is
   taken to be in step mode, where a state is normally taken) */
FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    REQUIRE(instance, "fmi3SetFMUState", MASK_FMU_STATE);
    Instance *i = I(instance);
    fmi2Status st = shim_set_fmu_state(i->inner, "fmi3SetFMUState", (fmi2FMUstate)FMUState);
    if (st <= fmi2Warning) {
        switch (shim_state(i->inner)) {
        case SHIM_INSTANTIATED: i->state = F3_INSTANTIATED; break;
        case SHIM_INITIALIZATION: i->state = F3_INITIALIZATION; break;
        case SHIM_TERMINATED: i->state = F3_TERMINATED; break;
        default: i->state = F3_STEP; break;
        }
    }
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE(instance, "fmi3FreeFMUState", MASK_FMU_STATE);
    return (fmi3Status)shim_free_fmu_state(I(instance)->inner, "fmi3FreeFMUState", (fmi2FMUstate *)FMUState);
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    REQUIRE(instance, "fmi3SerializedFMUStateSize", MASK_FMU_STATE);
    return (fmi3Status)shim_serialized_fmu_state_size(I(instance)->inner, "fmi3SerializedFMUStateSize",
                                                      (fmi2FMUstate)FMUState, size);
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size)
{
    REQUIRE(instance, "fmi3SerializeFMUState", MASK_FMU_STATE);
    return (fmi3Status)shim_serialize_fmu_state(I(instance)->inner, "fmi3SerializeFMUState", (fmi2FMUstate)FMUState,
                                                (fmi2Byte *)serializedState, size);
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState)
{
    REQUIRE(instance, "fmi3DeserializeFMUState", MASK_FMU_STATE);
    return (fmi3Status)shim_deserialize_fmu_state(I(instance)->inner, "fmi3DeserializeFMUState",
                                                  (const fmi2Byte *)serializedState, size, (fmi2FMUstate *)FMUState);
}

/* ---- the step ---------------------------------------------------------------------------------------------
 * A step from t of size h that crosses the onset or end te of an enabled fault window (t < te < t + h) ends
 * at te when the importer allows early return: the block steps to te, the step reports earlyReturn and
 * lastSuccessfulTime = te, and (with eventModeUsed) eventHandlingNeeded.  A step that ends on an event time
 * asks for event handling too.  Without early return the whole step is taken, as an FMI 2.0 step is. */
FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    REQUIRE(instance, "fmi3DoStep", MASK_fmi3DoStep);
    Instance *i = I(instance);
    if (shim_state(i->inner) == SHIM_STEP_FAILED) { /* it asked to terminate: fmi3Terminate is what is left */
        log_error(i, "fmi3DoStep: the FMU asked to terminate the simulation at t = %.17g (terminateSimulation)",
                  shim_time(i->inner));
        return fmi3Error;
    }
    const double t = currentCommunicationPoint, h = communicationStepSize;
    double end = t + h;
    int early = 0;
    const double te = h > 0.0 && h < INFINITY ? shim_next_event(i->inner, t, end) : INFINITY;
    if (i->early_return_allowed && te < end) {
        end = te;
        early = 1;
    }
    fmi2Status st = shim_do_step(i->inner, t, early ? te - t : h, noSetFMUStatePriorToCurrentPoint);
    const int ok = st <= fmi2Warning;
    /* fmi3Discard with terminateSimulation: the model cannot go on (a vehicle outside the model's envelope), and
       lastSuccessfulTime is when it stopped */
    const int terminate = st == fmi2Discard && shim_state(i->inner) == SHIM_STEP_FAILED;
    if (eventHandlingNeeded) *eventHandlingNeeded = ok && i->event_mode_used && te <= end;
    if (terminateSimulation) *terminateSimulation = terminate ? fmi3True : fmi3False;
    if (earlyReturn) *earlyReturn = ok && early;
    if (lastSuccessfulTime) *lastSuccessfulTime = ok || terminate ? shim_time(i->inner) : t;
    return (fmi3Status)st;
}
