/*
 * A linear depth/pitch controller as a co-simulation FMU written by hand in C, for the tests: an FMU that the
 * project's pipeline (supercav_cosim.fmi, pythonfmu) did not build, to hold the master to what any FMU may do.
 * One source for FMI 2.0 and FMI 3.0 (tests/foreign/build_controller.py writes the modelDescription.xml and
 * compiles this file):
 *
 *     gcc -shared -fPIC -O1 -Wall -DFMI_MAJOR=2|3 -DINSTANTIATION_TOKEN='"{...}"' -I<fmpy>/c-code \
 *         linear_controller.c -o <model>.so -lm
 *
 * The law (direct feedthrough, no memory), recomputed on every get from the inputs currently set:
 *
 *     u_fin = u_fin0 - (k_fin_z (depth - depth_ref) + k_fin_theta (pitch - pitch_ref)
 *                       + k_fin_w (heave - heave_ref) + k_fin_q (pitch_rate - pitch_rate_ref))
 *     u_cav = the same with the k_cav_* gains and u_cav0
 *     depth_error = depth - depth_ref;  fin_pos_seen = fin_pos;  cav_pos_seen = cav_pos
 *
 * Misbehaviour on purpose, by the parameter `mode`, in the first step that starts at or after `fault_time`:
 * 1 the step logs and returns an error; 2 u_fin and u_cav are NaN from then on (the step returns OK); 3 the step
 * segfaults; 4 the step never returns.
 *
 * Every function the FMI headers declare is exported; the unsupported ones (FMU state, derivatives, event mode,
 * clocks, model exchange, ...) log an error and return fmi2Error/fmi3Error (the instantiations: NULL).  Errors are
 * logged through the logger callback whatever loggingOn says (as the Modelica Reference-FMUs do).
 */
#if !defined(FMI_MAJOR) || (FMI_MAJOR != 2 && FMI_MAJOR != 3)
#error "compile with -DFMI_MAJOR=2 or -DFMI_MAJOR=3"
#endif
#ifndef INSTANTIATION_TOKEN
#error "compile with -DINSTANTIATION_TOKEN='\"{...}\"' (the GUID / instantiationToken of modelDescription.xml)"
#endif

#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if FMI_MAJOR == 2
#include "fmi2Functions.h"
typedef fmi2Status Status;
typedef fmi2ValueReference ValueReference;
#define STATUS_OK fmi2OK
#define STATUS_ERROR fmi2Error
#define ERROR_NAME "fmi2Error"
#else
#include "fmi3Functions.h"
typedef fmi3Status Status;
typedef fmi3ValueReference ValueReference;
#define STATUS_OK fmi3OK
#define STATUS_ERROR fmi3Error
#define ERROR_NAME "fmi3Error"
#endif

/* The value references (build_controller.py's VARIABLES: a test holds the two to each other).  The Reals are
 * stored in an array indexed by their value reference; `time` (FMI 3.0's independent variable) is 0. */
enum {
    VR_TIME = 0,
    VR_DEPTH = 1, VR_PITCH = 2, VR_HEAVE = 3, VR_PITCH_RATE = 4, VR_FIN_POS = 5, VR_CAV_POS = 6,
    VR_DEPTH_REF = 7, VR_PITCH_REF = 8, VR_HEAVE_REF = 9, VR_PITCH_RATE_REF = 10,
    VR_U_FIN = 11, VR_U_CAV = 12, VR_DEPTH_ERROR = 13, VR_FIN_POS_SEEN = 14, VR_CAV_POS_SEEN = 15,
    VR_K_FIN_Z = 16, VR_K_FIN_THETA = 17, VR_K_FIN_W = 18, VR_K_FIN_Q = 19,
    VR_K_CAV_Z = 20, VR_K_CAV_THETA = 21, VR_K_CAV_W = 22, VR_K_CAV_Q = 23,
    VR_U_FIN0 = 24, VR_U_CAV0 = 25, VR_FAULT_TIME = 26,
    VR_MODE = 27,
    N_REALS = VR_MODE   /* the Reals: value references 0 .. 26 */
};

#define FIRST_INPUT VR_DEPTH
#define LAST_INPUT VR_PITCH_RATE_REF
#define FIRST_OUTPUT VR_U_FIN
#define LAST_OUTPUT VR_CAV_POS_SEEN
#define FIRST_PARAMETER VR_K_FIN_Z
#define LAST_PARAMETER VR_FAULT_TIME
#define MAX_MODE 4

/* the states of the instance (FMI 2.0 and 3.0 co-simulation without event mode) */
typedef enum { INSTANTIATED, INITIALIZATION_MODE, STEP_MODE, TERMINATED, FAILED } State;

static const char *const STATE_NAMES[] = {"Instantiated", "Initialization Mode", "Step Mode", "Terminated",
                                          "Error"};

typedef struct {
    char *name;
    State state;
    double time;
    double r[N_REALS];   /* the Reals by value reference (r[VR_TIME] unused: `time` is the field above) */
    int mode;
    bool nan_outputs;    /* mode 2 struck */
    bool logging_on;
#if FMI_MAJOR == 2
    fmi2CallbackFunctions cb;
#else
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
#endif
} Controller;

/* ---------------------------------------------------------------------------------------------- logging */

static void vlog_status(const Controller *c, Status status, const char *category, const char *format,
                        va_list args) {
    char message[512];
    if (c == NULL)
        return;
    vsnprintf(message, sizeof message, format, args);
#if FMI_MAJOR == 2
    /* FMI 2.0's message is a printf format for the environment: a '%' of the text (a GUID the caller passed, say)
     * is written as "%%", so that no environment reads arguments that are not there */
    char escaped[2 * sizeof message];
    size_t n = 0;
    for (const char *p = message; *p != '\0'; p++) {
        if (*p == '%')
            escaped[n++] = '%';
        escaped[n++] = *p;
    }
    escaped[n] = '\0';
    if (c->cb.logger != NULL)
        c->cb.logger(c->cb.componentEnvironment, c->name, status, category, escaped);
#else
    if (c->log_message != NULL)
        c->log_message(c->environment, status, category, message);
#endif
}

static Status log_error(const Controller *c, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog_status(c, STATUS_ERROR, "logStatusError", format, args);
    va_end(args);
    return STATUS_ERROR;
}

static Status unsupported(void *instance, const char *function) {
    return log_error((const Controller *)instance, "%s is not supported by this FMU", function);
}

/* OK if the instance exists and is in one of the states of `allowed` (a bit mask of 1 << State), else logged */
static bool allowed(const Controller *c, const char *function, unsigned allowed_states) {
    if (c == NULL)
        return false;
    if (!(allowed_states & (1u << c->state))) {
        log_error(c, "%s is not allowed in state %s", function, STATE_NAMES[c->state]);
        return false;
    }
    return true;
}

#define IN(s) (1u << (s))
#define ANY_STATE (IN(INSTANTIATED) | IN(INITIALIZATION_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(FAILED))
#define READABLE (IN(INITIALIZATION_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(FAILED))

/* ---------------------------------------------------------------------------------------------- the model */

static void set_start_values(Controller *c) {
    for (int i = 0; i < N_REALS; i++)
        c->r[i] = 0.0;
    c->r[VR_FAULT_TIME] = 1e300;
    c->mode = 0;
    c->nan_outputs = false;
    c->time = 0.0;
}

/* u0 - (k_z (z - z_ref) + k_theta (theta - theta_ref) + k_w (w - w_ref) + k_q (q - q_ref)), the gains from
 * first_gain on */
static double law(const Controller *c, int first_gain, int u0) {
    const double *r = c->r;
    return r[u0] - (r[first_gain] * (r[VR_DEPTH] - r[VR_DEPTH_REF])
                    + r[first_gain + 1] * (r[VR_PITCH] - r[VR_PITCH_REF])
                    + r[first_gain + 2] * (r[VR_HEAVE] - r[VR_HEAVE_REF])
                    + r[first_gain + 3] * (r[VR_PITCH_RATE] - r[VR_PITCH_RATE_REF]));
}

static Status get_real(const Controller *c, ValueReference vr, double *value) {
    switch (vr) {
    case VR_U_FIN: *value = c->nan_outputs ? NAN : law(c, VR_K_FIN_Z, VR_U_FIN0); return STATUS_OK;
    case VR_U_CAV: *value = c->nan_outputs ? NAN : law(c, VR_K_CAV_Z, VR_U_CAV0); return STATUS_OK;
    case VR_DEPTH_ERROR: *value = c->r[VR_DEPTH] - c->r[VR_DEPTH_REF]; return STATUS_OK;
    case VR_FIN_POS_SEEN: *value = c->r[VR_FIN_POS]; return STATUS_OK;
    case VR_CAV_POS_SEEN: *value = c->r[VR_CAV_POS]; return STATUS_OK;
#if FMI_MAJOR == 3
    case VR_TIME: *value = c->time; return STATUS_OK;
#endif
    default:
        if ((vr >= FIRST_INPUT && vr <= LAST_INPUT) || (vr >= FIRST_PARAMETER && vr <= LAST_PARAMETER)) {
            *value = c->r[vr];
            return STATUS_OK;
        }
        return log_error(c, "get: %u is not the value reference of a Real variable", (unsigned)vr);
    }
}

static Status set_real(Controller *c, ValueReference vr, double value) {
    if (vr >= FIRST_INPUT && vr <= LAST_INPUT) {
        c->r[vr] = value;
        return STATUS_OK;
    }
    if (vr >= FIRST_PARAMETER && vr <= LAST_PARAMETER) {
        if (c->state != INSTANTIATED && c->state != INITIALIZATION_MODE)
            return log_error(c, "set: the fixed parameter %u cannot be set in state %s", (unsigned)vr,
                             STATE_NAMES[c->state]);
        c->r[vr] = value;
        return STATUS_OK;
    }
    if (vr >= FIRST_OUTPUT && vr <= LAST_OUTPUT)
        return log_error(c, "set: %u is an output and cannot be set", (unsigned)vr);
    return log_error(c, "set: %u is not the value reference of a Real variable that can be set", (unsigned)vr);
}

static Status get_integer(const Controller *c, ValueReference vr, int *value) {
    if (vr != VR_MODE)
        return log_error(c, "get: %u is not the value reference of an integer variable", (unsigned)vr);
    *value = c->mode;
    return STATUS_OK;
}

static Status set_integer(Controller *c, ValueReference vr, long long value) {
    if (vr != VR_MODE)
        return log_error(c, "set: %u is not the value reference of an integer variable", (unsigned)vr);
    if (c->state != INSTANTIATED && c->state != INITIALIZATION_MODE)
        return log_error(c, "set: the fixed parameter mode cannot be set in state %s", STATE_NAMES[c->state]);
    if (value < 0 || value > MAX_MODE)
        return log_error(c, "set: mode = %lld is not one of 0 .. %d", value, MAX_MODE);
    c->mode = (int)value;
    return STATUS_OK;
}

/* mode 4's loop: a volatile flag that nothing clears, so the loop is neither optimised away nor undefined */
static volatile sig_atomic_t keep_hanging = 1;

/* One step from t (the instance's time, checked) by h; the misbehaviour of `mode` when t >= fault_time. */
static Status do_step(Controller *c, const char *function, double t, double h) {
    if (!allowed(c, function, IN(STEP_MODE)))
        return STATUS_ERROR;
    if (fabs(t - c->time) > 1e-9 * fmax(1.0, fabs(c->time))) {
        c->state = FAILED;
        return log_error(c, "%s: currentCommunicationPoint = %.17g does not match the FMU's time %.17g",
                         function, t, c->time);
    }
    if (!(h > 0.0)) {
        c->state = FAILED;
        return log_error(c, "%s: communicationStepSize = %.17g must be > 0", function, h);
    }
    c->time = t;
    if (t >= c->r[VR_FAULT_TIME]) {
        switch (c->mode) {
        case 1:
            c->state = FAILED;
            return log_error(c, "mode 1: " ERROR_NAME " on purpose");
        case 2:
            c->nan_outputs = true;
            break;
        case 3: {
            int *volatile nowhere = NULL;
            *nowhere = 1;
            raise(SIGSEGV);   /* should the write not have faulted */
            break;
        }
        case 4:
            while (keep_hanging) {
            }
            break;
        default:
            break;
        }
    }
    c->time = t + h;
    return STATUS_OK;
}

static Controller *new_controller(const char *name, void *(*allocate)(size_t, size_t)) {
    Controller *c = allocate(1, sizeof(Controller));
    if (c == NULL)
        return NULL;
    memset(c, 0, sizeof *c);
    c->name = allocate(strlen(name) + 1, 1);
    if (c->name != NULL)
        strcpy(c->name, name);
    set_start_values(c);
    c->state = INSTANTIATED;
    return c;
}

static bool known_category(const char *category) {
    return category != NULL && strcmp(category, "logStatusError") == 0;
}

#if FMI_MAJOR == 2
/* ============================================================================================== FMI 2.0 */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetDebugLogging", ANY_STATE))
        return fmi2Error;
    for (size_t i = 0; i < nCategories; i++)
        if (!known_category(categories[i]))
            return log_error(s, "fmi2SetDebugLogging: unknown log category %s",
                             categories[i] ? categories[i] : "(null)");
    s->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    const char *name = instanceName ? instanceName : "";
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
        return NULL;   /* nothing to log with, nothing to allocate with */
    Controller stub = {.name = (char *)name, .cb = *functions};
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_error(&stub, "fmi2Instantiate: no instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_error(&stub, "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        log_error(&stub, "fmi2Instantiate: wrong GUID %s (expected %s)", fmuGUID ? fmuGUID : "(null)",
                  INSTANTIATION_TOKEN);
        return NULL;
    }
    Controller *c = new_controller(name, functions->allocateMemory);
    if (c == NULL || c->name == NULL) {
        log_error(&stub, "fmi2Instantiate: out of memory");
        if (c != NULL)
            functions->freeMemory(c);
        return NULL;
    }
    c->cb = *functions;
    c->logging_on = loggingOn != fmi2False;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    Controller *s = c;
    if (s == NULL)
        return;
    fmi2CallbackFreeMemory release = s->cb.freeMemory;
    release(s->name);
    release(s);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetupExperiment", IN(INSTANTIATED)))
        return fmi2Error;
    s->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Controller *s = c;
    if (!allowed(s, "fmi2EnterInitializationMode", IN(INSTANTIATED)))
        return fmi2Error;
    s->state = INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Controller *s = c;
    if (!allowed(s, "fmi2ExitInitializationMode", IN(INITIALIZATION_MODE)))
        return fmi2Error;
    s->state = STEP_MODE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Controller *s = c;
    if (!allowed(s, "fmi2Terminate", IN(STEP_MODE)))
        return fmi2Error;
    s->state = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Controller *s = c;
    if (!allowed(s, "fmi2Reset", ANY_STATE))
        return fmi2Error;
    set_start_values(s);
    s->state = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2GetReal", READABLE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (get_real(s, vr[i], &value[i]) != fmi2OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2GetInteger", READABLE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (get_integer(s, vr[i], &value[i]) != fmi2OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2GetBoolean", READABLE))
        return fmi2Error;
    return nvr ? log_error(s, "fmi2GetBoolean: this FMU has no Boolean variables (value reference %u)",
                           (unsigned)vr[0]) : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2GetString", READABLE))
        return fmi2Error;
    return nvr ? log_error(s, "fmi2GetString: this FMU has no String variables (value reference %u)",
                           (unsigned)vr[0]) : fmi2OK;
}

#define SETTABLE (IN(INSTANTIATED) | IN(INITIALIZATION_MODE) | IN(STEP_MODE))

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetReal", SETTABLE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (set_real(s, vr[i], value[i]) != fmi2OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetInteger", SETTABLE))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (set_integer(s, vr[i], value[i]) != fmi2OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetBoolean", SETTABLE))
        return fmi2Error;
    return nvr ? log_error(s, "fmi2SetBoolean: this FMU has no Boolean variables (value reference %u)",
                           (unsigned)vr[0]) : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Controller *s = c;
    if (!allowed(s, "fmi2SetString", SETTABLE))
        return fmi2Error;
    return nvr ? log_error(s, "fmi2SetString: this FMU has no String variables (value reference %u)",
                           (unsigned)vr[0]) : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return unsupported(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return unsupported(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return unsupported(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* model exchange: not this FMU's */
fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    return unsupported(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return unsupported(c, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    return unsupported(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return unsupported(c, "fmi2SetTime"); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return unsupported(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return unsupported(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    return unsupported(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return unsupported(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

/* co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    return do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (no asynchronous steps)"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    return unsupported(c, "fmi2GetStatus (no asynchronous steps)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Controller *inst = c;
    if (!allowed(inst, "fmi2GetRealStatus", ANY_STATE))
        return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return log_error(inst, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is supported");
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Controller *inst = c;
    if (!allowed(inst, "fmi2GetBooleanStatus", ANY_STATE))
        return fmi2Error;
    if (s != fmi2Terminated || value == NULL)
        return log_error(inst, "fmi2GetBooleanStatus: only fmi2Terminated is supported");
    *value = fmi2False;   /* this FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    return unsupported(c, "fmi2GetStringStatus");
}

#else
/* ============================================================================================== FMI 3.0 */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Controller *s = instance;
    if (!allowed(s, "fmi3SetDebugLogging", ANY_STATE))
        return fmi3Error;
    for (size_t i = 0; i < nCategories; i++)
        if (!known_category(categories[i]))
            return log_error(s, "fmi3SetDebugLogging: unknown log category %s",
                             categories[i] ? categories[i] : "(null)");
    s->logging_on = loggingOn;
    return fmi3OK;
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

/* an instantiation this FMU refuses, logged when it can be */
static fmi3Instance refuse(fmi3String instanceName, fmi3InstanceEnvironment environment,
                           fmi3LogMessageCallback logMessage, const char *format, ...) {
    Controller stub = {.name = (char *)(instanceName ? instanceName : ""), .environment = environment,
                       .log_message = logMessage};
    va_list args;
    va_start(args, format);
    vlog_status(&stub, fmi3Error, "logStatusError", format, args);
    va_end(args);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    return refuse(instanceName, instanceEnvironment, logMessage,
                  "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    /* eventModeUsed and earlyReturnAllowed are ignored: no event mode, no early return */
    if (instanceName == NULL || instanceName[0] == '\0')
        return refuse(instanceName, instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: no instance name");
    if (instantiationToken == NULL || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0)
        return refuse(instanceName, instanceEnvironment, logMessage,
                      "fmi3InstantiateCoSimulation: wrong instantiationToken %s (expected %s)",
                      instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
    Controller *c = new_controller(instanceName, allocate);
    if (c == NULL || c->name == NULL) {
        free(c);
        return refuse(instanceName, instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: out of memory");
    }
    c->environment = instanceEnvironment;
    c->log_message = logMessage;
    c->logging_on = loggingOn;
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    return refuse(instanceName, instanceEnvironment, logMessage,
                  "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
}

void fmi3FreeInstance(fmi3Instance instance) {
    Controller *s = instance;
    if (s == NULL)
        return;
    free(s->name);
    free(s);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Controller *s = instance;
    if (!allowed(s, "fmi3EnterInitializationMode", IN(INSTANTIATED)))
        return fmi3Error;
    s->time = startTime;
    s->state = INITIALIZATION_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Controller *s = instance;
    if (!allowed(s, "fmi3ExitInitializationMode", IN(INITIALIZATION_MODE)))
        return fmi3Error;
    s->state = STEP_MODE;   /* no event mode, whatever eventModeUsed said */
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode"); }

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Controller *s = instance;
    if (!allowed(s, "fmi3Terminate", IN(STEP_MODE)))
        return fmi3Error;
    s->state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Controller *s = instance;
    if (!allowed(s, "fmi3Reset", ANY_STATE))
        return fmi3Error;
    set_start_values(s);
    s->state = INSTANTIATED;
    return fmi3OK;
}

#define SETTABLE (IN(INSTANTIATED) | IN(INITIALIZATION_MODE) | IN(STEP_MODE))

/* the arguments of a get or set: the state, and as many values as value references (all are scalars) */
static bool access_allowed(Controller *s, const char *function, unsigned states, size_t nvr, size_t nValues) {
    if (!allowed(s, function, states))
        return false;
    if (nValues != nvr) {
        log_error(s, "%s: nValues = %zu, expected %zu (all variables are scalars)", function, nValues, nvr);
        return false;
    }
    return true;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Controller *s = instance;
    if (!access_allowed(s, "fmi3GetFloat64", READABLE, nValueReferences, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++)
        if (get_real(s, valueReferences[i], &values[i]) != fmi3OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    Controller *s = instance;
    if (!access_allowed(s, "fmi3SetFloat64", SETTABLE, nValueReferences, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++)
        if (set_real(s, valueReferences[i], values[i]) != fmi3OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    Controller *s = instance;
    if (!access_allowed(s, "fmi3GetInt32", READABLE, nValueReferences, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++) {
        int value = 0;
        if (get_integer(s, valueReferences[i], &value) != fmi3OK)
            return fmi3Error;
        values[i] = value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
    Controller *s = instance;
    if (!access_allowed(s, "fmi3SetInt32", SETTABLE, nValueReferences, nValues))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++)
        if (set_integer(s, valueReferences[i], values[i]) != fmi3OK)
            return fmi3Error;
    return fmi3OK;
}

/* the getters and setters of the types this FMU has no variable of: fine with no value references */
static fmi3Status no_variables(fmi3Instance instance, const char *function, unsigned states,
                               const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t nValues) {
    Controller *s = instance;
    if (!access_allowed(s, function, states, nValueReferences, nValues))
        return fmi3Error;
    return nValueReferences ? log_error(s, "%s: this FMU has no variable of this type (value reference %u)", function,
                                        (unsigned)valueReferences[0]) : fmi3OK;
}

#define NO_VARIABLES(Type, CType)                                                                                  \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],                     \
                             size_t nValueReferences, CType values[], size_t nValues) {                            \
        return no_variables(instance, "fmi3Get" #Type, READABLE, valueReferences, nValueReferences, nValues);       \
    }                                                                                                              \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],                     \
                             size_t nValueReferences, const CType values[], size_t nValues) {                      \
        return no_variables(instance, "fmi3Set" #Type, SETTABLE, valueReferences, nValueReferences, nValues);       \
    }

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    return no_variables(instance, "fmi3GetBinary", READABLE, valueReferences, nValueReferences, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    return no_variables(instance, "fmi3SetBinary", SETTABLE, valueReferences, nValueReferences, nValues);
}

/* clocks: none */
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    return unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    return unsupported(instance, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return unsupported(instance, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return unsupported(instance, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return unsupported(instance, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return unsupported(instance, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return unsupported(instance, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return unsupported(instance, "fmi3DeserializeFMUState");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    return unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    return unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    return unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    return unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    return unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}

/* model exchange: not this FMU's */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return unsupported(instance, "fmi3SetTime"); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return unsupported(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    return unsupported(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}

/* co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode (no event mode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Controller *s = instance;
    fmi3Status status = do_step(s, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded != NULL)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL)
        *terminateSimulation = fmi3False;
    if (earlyReturn != NULL)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL && s != NULL)
        *lastSuccessfulTime = s->time;
    return status;
}

/* scheduled execution: not this FMU's */
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    return unsupported(instance, "fmi3ActivateModelPartition");
}

#endif
