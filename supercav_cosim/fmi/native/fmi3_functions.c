/*
 * supercav-cosim FMI 3.0 co-simulation interface: the FMI 3.0 function table and its state machine.
 *
 * Linked into an FMI 3.0 FMU's binary with fmu_shim.c, the FMU runtime (the interpreter loader, the Python
 * bridge, the C-side value cache and the serialized-state header: shim.h), as fmi2_functions.c is into an FMI 2.0
 * one.  Each function checks the call against the FMI 3.0 states and hands it to the runtime.  What this file
 * adds to the runtime:
 *   - the FMI 3.0 states (as the Modelica Reference-FMUs' fmi3Functions.c: a mask of legal states per call),
 *     with event mode for an importer that instantiates with eventModeUsed;
 *   - the variable types: Float64, Int32 and Boolean are the FMUs' (FMI 2.0 Real, Integer, Boolean), plus the
 *     independent variable "time" (value reference = the number of variables); a call of any other type, and
 *     every function of a capability the modelDescription.xml does not claim, returns fmi3Error with a message;
 *   - fault events: a step that reaches the onset or end of an enabled fault window (shim_next_event) asks
 *     for event handling (eventHandlingNeeded, when eventModeUsed), and with earlyReturnAllowed a step that
 *     crosses one returns at it (earlyReturn, lastSuccessfulTime);
 *   - the host's log callback, which gets the runtime's messages with the FMI 2.0 function names in them
 *     replaced by the FMI 3.0 ones the host called.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "shim.h"

/* ---- the states -------------------------------------------------------------------------------------- */
enum { F3_INSTANTIATED, F3_INITIALIZATION, F3_EVENT, F3_STEP, F3_TERMINATED, F3_ERROR, F3_N_STATES };
static const char *F3_STATE_NAMES[F3_N_STATES] = {"Instantiated", "Initialization Mode", "Event Mode",
                                                  "Step Mode", "Terminated", "error"};
#define Instantiated (1 << F3_INSTANTIATED)
#define InitializationMode (1 << F3_INITIALIZATION)
#define EventMode (1 << F3_EVENT)
#define StepMode (1 << F3_STEP)
#define Terminated (1 << F3_TERMINATED)
#define Error (1 << F3_ERROR)
#define AnyState (~0)

/* which call is legal in which states (a call not listed is unsupported, and refused in every state) */
#define MASK_fmi3SetDebugLogging AnyState
#define MASK_fmi3EnterInitializationMode Instantiated
#define MASK_fmi3ExitInitializationMode InitializationMode
#define MASK_fmi3EnterEventMode StepMode
#define MASK_fmi3EnterStepMode EventMode
#define MASK_fmi3UpdateDiscreteStates EventMode
#define MASK_fmi3DoStep StepMode
#define MASK_fmi3Terminate (EventMode | StepMode)
#define MASK_fmi3Reset AnyState
#define MASK_GET (InitializationMode | EventMode | StepMode | Terminated | Error)
#define MASK_SET (Instantiated | InitializationMode | EventMode | StepMode)
#define MASK_FMU_STATE AnyState

typedef struct {
    void *inner;                       /* the runtime's instance */
    fmi2CallbackFunctions callbacks;   /* given to the runtime: its logger is bridge_logger */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    char *name;
    int state;                         /* F3_*; error is the runtime's (the model failed) */
    int event_mode_used, early_return_allowed;
} Instance;

#define I(instance) ((Instance *)(instance))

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

/* the runtime's logger for this instance: formats, renames, passes on to the host's log callback */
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

static void log_error(Instance *i, const char *fmt, ...)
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
static int legal(Instance *i, const char *function, int mask)
{
    const int st = state_of(i);
    if ((1 << st) & mask) return 1;
    log_error(i, "%s is not allowed in state %s", function, F3_STATE_NAMES[st]);
    return 0;
}

#define REQUIRE(instance, function, mask)                                    \
    do {                                                                     \
        if (!(instance)) return fmi3Error;                                   \
        if (!legal(I(instance), function, mask)) return fmi3Error;           \
    } while (0)

static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *why)
{
    if (!instance) return fmi3Error;
    log_error(I(instance), "%s is not supported by this FMU: %s", function, why);
    return fmi3Error;
}

#define NO_CAPABILITY "its modelDescription.xml does not claim that capability"
#define CO_SIMULATION_ONLY "it is a co-simulation FMU"
#define NO_CLOCKS "it has no clocks"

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
    /* the runtime takes FMI 3.0's resourcePath as the path it is (FMI 2.0's location is a URI) */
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
    shim_free_instance(i->inner); /* the runtime logs nothing more to this instance */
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
 * effect in the step that follows (model/faults.py), so the event iteration ends at once. */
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

/* ---- values ---------------------------------------------------------------------------------------------- */
#define SMALL 64

static void free_split(const fmi3ValueReference vr[], fmi3ValueReference *rest, size_t *at,
                       const fmi3ValueReference *small_vr, const size_t *small_at)
{
    if (rest != vr && rest != small_vr) free(rest);
    if (at && at != small_at) free(at);
}

/* the value references of a call without "time" (n of them, in `rest`, which may be the caller's own array),
   and where "time" was asked for (positions in `at`, count in *n_time) */
static int split_time(Instance *i, const char *function, const fmi3ValueReference vr[], size_t nvr,
                      size_t nValues, fmi3ValueReference **rest, size_t *n_rest, size_t **at, size_t *n_time,
                      fmi3ValueReference *small_vr, size_t *small_at)
{
    if (nvr && !vr) {
        log_error(i, "%s: valueReferences is NULL", function);
        return 0;
    }
    if (nValues != nvr) {
        log_error(i, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)", function, nValues,
                  nvr);
        return 0;
    }
    const fmi3ValueReference time_vr = (fmi3ValueReference)shim_variable_count();
    size_t t = 0;
    for (size_t k = 0; k < nvr; ++k) t += vr[k] == time_vr;
    *n_time = t;
    if (t == 0) {
        *rest = (fmi3ValueReference *)vr;
        *n_rest = nvr;
        *at = NULL;
        return 1;
    }
    *rest = nvr <= SMALL ? small_vr : (fmi3ValueReference *)malloc(nvr * sizeof **rest);
    *at = nvr <= SMALL ? small_at : (size_t *)malloc(nvr * sizeof **at);
    if (!*rest || !*at) {
        free_split(vr, *rest, *at, small_vr, small_at);
        log_error(i, "%s: out of memory", function);
        return 0;
    }
    size_t r = 0, a = 0;
    for (size_t k = 0; k < nvr; ++k) {
        if (vr[k] == time_vr) (*at)[a++] = k;
        else (*rest)[r++] = vr[k];
    }
    *n_rest = r;
    return 1;
}

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetFloat64", MASK_GET);
    Instance *i = I(instance);
    fmi3ValueReference small_vr[SMALL], *rest;
    size_t small_at[SMALL], *at, n_rest, n_time;
    if (!split_time(i, "fmi3GetFloat64", valueReferences, nValueReferences, nValues, &rest, &n_rest, &at, &n_time,
                    small_vr, small_at))
        return fmi3Error;
    if (nValueReferences && !values) {
        free_split(valueReferences, rest, at, small_vr, small_at);
        log_error(i, "fmi3GetFloat64: values is NULL");
        return fmi3Error;
    }
    fmi2Status st = fmi2OK;
    if (n_time == 0) {
        st = shim_get_real(i->inner, "fmi3GetFloat64", valueReferences, nValueReferences, values);
    } else {
        double small_values[SMALL];
        double *got = n_rest <= SMALL ? small_values : (double *)malloc(n_rest * sizeof *got);
        if (!got) st = fmi2Error;
        else if (n_rest) st = shim_get_real(i->inner, "fmi3GetFloat64", rest, n_rest, got);
        if (st <= fmi2Warning) {
            const double t = shim_time(i->inner);
            for (size_t k = 0, r = 0, a = 0; k < nValueReferences; ++k)
                values[k] = a < n_time && at[a] == k ? (++a, t) : got[r++];
        }
        if (got && got != small_values) free(got);
    }
    free_split(valueReferences, rest, at, small_vr, small_at);
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetFloat64", MASK_SET);
    Instance *i = I(instance);
    fmi3ValueReference small_vr[SMALL], *rest;
    size_t small_at[SMALL], *at, n_rest, n_time;
    if (!split_time(i, "fmi3SetFloat64", valueReferences, nValueReferences, nValues, &rest, &n_rest, &at, &n_time,
                    small_vr, small_at))
        return fmi3Error;
    free_split(valueReferences, rest, at, small_vr, small_at);
    if (n_time) {
        log_error(i, "fmi3SetFloat64: time (value reference %zu) is the independent variable; it cannot be set",
                  shim_variable_count());
        return fmi3Error;
    }
    if (nValueReferences && !values) {
        log_error(i, "fmi3SetFloat64: values is NULL");
        return fmi3Error;
    }
    return (fmi3Status)shim_set_real(i->inner, "fmi3SetFloat64", valueReferences, nValueReferences, values);
}

/* the count check of a call of Int32 or Boolean values: "time" is a Float64, the runtime refuses it there */
static int scalars(Instance *i, const char *function, const void *vr, size_t nvr, const void *values,
                   size_t nValues)
{
    if (nValues != nvr) {
        log_error(i, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)", function, nValues,
                  nvr);
        return 0;
    }
    if (nvr && (!vr || !values)) {
        log_error(i, "%s: %s is NULL", function, vr ? "values" : "valueReferences");
        return 0;
    }
    return 1;
}

FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetInt32", MASK_GET);
    if (!scalars(I(instance), "fmi3GetInt32", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    return (fmi3Status)shim_get_integer(I(instance)->inner, "fmi3GetInt32", valueReferences, nValueReferences,
                                        values);
}

FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetInt32", MASK_SET);
    if (!scalars(I(instance), "fmi3SetInt32", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    return (fmi3Status)shim_set_integer(I(instance)->inner, "fmi3SetInt32", valueReferences, nValueReferences,
                                        values);
}

/* fmi3Boolean is a C bool, fmi2Boolean an int: converted through a buffer */
FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetBoolean", MASK_GET);
    Instance *i = I(instance);
    if (!scalars(i, "fmi3GetBoolean", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    fmi2Boolean small[SMALL];
    fmi2Boolean *got = nValueReferences <= SMALL ? small : (fmi2Boolean *)malloc(nValueReferences * sizeof *got);
    if (!got) return fmi3Error;
    fmi2Status st = shim_get_boolean(i->inner, "fmi3GetBoolean", valueReferences, nValueReferences, got);
    if (st <= fmi2Warning)
        for (size_t k = 0; k < nValueReferences; ++k) values[k] = got[k] != fmi2False;
    if (got != small) free(got);
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetBoolean", MASK_SET);
    Instance *i = I(instance);
    if (!scalars(i, "fmi3SetBoolean", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    fmi2Boolean small[SMALL];
    fmi2Boolean *given = nValueReferences <= SMALL ? small : (fmi2Boolean *)malloc(nValueReferences * sizeof *given);
    if (!given) return fmi3Error;
    for (size_t k = 0; k < nValueReferences; ++k) given[k] = values[k] ? fmi2True : fmi2False;
    fmi2Status st = shim_set_boolean(i->inner, "fmi3SetBoolean", valueReferences, nValueReferences, given);
    if (given != small) free(given);
    return (fmi3Status)st;
}

/* a call of a type the FMUs have no variable of: any value reference is refused */
static fmi3Status no_such_type(fmi3Instance instance, const char *function, const char *type,
                               const fmi3ValueReference vr[], size_t nvr, int mask)
{
    REQUIRE(instance, function, mask);
    if (nvr == 0) return fmi3OK;
    if (!vr) {
        log_error(I(instance), "%s: valueReferences is NULL", function);
        return fmi3Error;
    }
    log_error(I(instance), "%s: value reference %u is not a %s (this FMU has no %s variable)", function, vr[0], type,
              type);
    return fmi3Error;
}

#define NO_GET(T, ctype)                                                                                  \
    FMI3_Export fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],  \
                                      size_t nValueReferences, ctype values[], size_t nValues)            \
    {                                                                                                      \
        (void)values, (void)nValues;                                                                       \
        return no_such_type(instance, "fmi3Get" #T, #T, valueReferences, nValueReferences, MASK_GET);      \
    }
#define NO_SET(T, ctype)                                                                                  \
    FMI3_Export fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],  \
                                      size_t nValueReferences, const ctype values[], size_t nValues)      \
    {                                                                                                      \
        (void)values, (void)nValues;                                                                       \
        return no_such_type(instance, "fmi3Set" #T, #T, valueReferences, nValueReferences, MASK_SET);      \
    }
#define NO_TYPE(T, ctype) NO_GET(T, ctype) NO_SET(T, ctype)
NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(String, fmi3String)

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                                     size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, "fmi3GetBinary", "Binary", valueReferences, nValueReferences, MASK_GET);
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                                     size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, "fmi3SetBinary", "Binary", valueReferences, nValueReferences, MASK_SET);
}

FMI3_Export fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, "fmi3GetClock", "Clock", valueReferences, nValueReferences, AnyState);
}

FMI3_Export fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, "fmi3SetClock", "Clock", valueReferences, nValueReferences, AnyState);
}

/* ---- dependencies: given in the modelDescription.xml, not at run time ------------------------------------ */
FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                                           size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies",
                       "the dependencies are those of its modelDescription.xml");
}

FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies",
                       "the dependencies are those of its modelDescription.xml");
}

/* ---- FMU state: the runtime's (its live-handle registry and serialized-state header) --------------------- */
FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    REQUIRE(instance, "fmi3GetFMUState", MASK_FMU_STATE);
    return (fmi3Status)shim_get_fmu_state(I(instance)->inner, "fmi3GetFMUState", (fmi2FMUstate *)FMUState);
}

/* a state restored: the FMI 3.0 state follows the runtime's (in step mode an importer that uses events is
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

/* ---- derivatives, configuration, clocks, model exchange: not this FMU's -------------------------------- */
FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative", NO_CAPABILITY);
}

FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", NO_CAPABILITY);
}

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterConfigurationMode", "it has no structural parameters");
}

FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3ExitConfigurationMode", "it has no structural parameters");
}

FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                              size_t nValueReferences, fmi3Float64 intervals[],
                                              fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                               size_t nValueReferences, fmi3UInt64 counters[],
                                               fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                           size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                            size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                              size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                               size_t nValueReferences, const fmi3UInt64 counters[],
                                               const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                           size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                            size_t nValueReferences, const fmi3UInt64 counters[],
                                            const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EvaluateDiscreteStates", NO_CLOCKS);
}

FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterContinuousTimeMode", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return unsupported(instance, "fmi3SetTime", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                               size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                                         size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                              size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                               size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                                         size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates", CO_SIMULATION_ONLY);
}

FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                                size_t nValueReferences, const fmi3Int32 orders[],
                                                fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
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
