/*
 * The life cycle: the instance's state (the states: shim_internal.h), kept in the value buffer's mode slot once the
 * slave holds the buffer, and the calls that change it: fmi2SetupExperiment, fmi2EnterInitializationMode,
 * fmi2ExitInitializationMode, fmi2Terminate, fmi2Reset and fmi2DoStep (a call of the slave's step, when it holds
 * the buffer); FMI 2.0's status queries (fmi2Terminated, fmi2LastSuccessfulTime); the state and time the FMI 3.0
 * table asks for.  shim_legal and shim_unsupported are the function tables' helpers: which call is legal in
 * which state is each table's.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <math.h>
#include <stdio.h>

#include "shim_internal.h"

/* ---- the model's life-cycle states (shim_internal.h STATE_*) ---------------------------------------------- */
static const char *STATE_NAMES[N_STATES] = {"instantiated", "initialization mode", "step complete", "error",
                                            "terminated", "step failed"};

static int state_of(const ShimComponent *s)
{
    const int st = s->values && s->attached ? MODE_SLOT(s) : s->state;
    return st >= 0 && st < N_STATES ? st : STATE_ERROR;
}

void set_state(ShimComponent *s, int st)
{
    s->state = st;
    if (s->values && s->attached) s->values[n_variables] = st;
}

/* 1 when function is legal in the instance's state (a mask of SHIM_IN_*); otherwise 0, and the refusal logged */
int shim_legal(void *c, const char *function, int states)
{
    ShimComponent *s = (ShimComponent *)c;
    s->error_logged = 0;
    if ((1 << state_of(s)) & states) return 1;
    shim_error(s, "%s is not allowed in state %s", function, STATE_NAMES[state_of(s)]);
    return 0;
}

/* a call of a capability modelDescription.xml says the FMU does not have */
fmi2Status shim_unsupported(void *c, const char *function)
{
    if (!c) return fmi2Error;
    shim_error(S(c), "%s is not supported by this FMU (see its modelDescription.xml capabilities)", function);
    return fmi2Error;
}

/* ---- the life-cycle calls ---------------------------------------------------------------------------------- */
/* a forwarded life-cycle call: legal in `states`; on success the state becomes `next`; when the slave reports a
   failure of the model (its mode slot says error, or the call failed where there is no buffer) it is error */
static fmi2Status transition(ShimComponent *s, fmi2Status st, int next)
{
    st = checked(s, st);
    if (st <= fmi2Warning) set_state(s, next);
    else if (!(s->values && s->attached)) set_state(s, STATE_ERROR);
    return st;
}

fmi2Status shim_setup_experiment(void *c, const char *function, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                 fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN(c);
    if (startTime != startTime || startTime == INFINITY || startTime == -INFINITY ||
        (stopTimeDefined && (stopTime != stopTime || stopTime < startTime))) {
        shim_error(S(c), "%s: startTime = %g, stopTime = %g: need a finite start and stop >= start", function,
                   startTime, stopTimeDefined ? stopTime : INFINITY);
        return fmi2Error;
    }
    keep_thread_state();
    return checked(S(c), real_fmi2SetupExperiment(S(c)->inner, toleranceDefined, tolerance, startTime,
                                                  stopTimeDefined, stopTime));
}

fmi2Status shim_enter_initialization_mode(void *c)
{
    BEGIN(c);
    keep_thread_state();
    return transition(S(c), real_fmi2EnterInitializationMode(S(c)->inner), STATE_INITIALIZATION);
}

fmi2Status shim_exit_initialization_mode(void *c)
{
    BEGIN(c);
    keep_thread_state();
    fmi2Status st = real_fmi2ExitInitializationMode(S(c)->inner);
    st = checked(S(c), st);
    /* parameters inconsistent with each other fail here: the model cannot run, the state is error */
    set_state(S(c), st <= fmi2Warning ? STATE_STEP_COMPLETE : STATE_ERROR);
    return st;
}

fmi2Status shim_terminate(void *c)
{
    BEGIN(c);
    keep_thread_state();
    return transition(S(c), real_fmi2Terminate(S(c)->inner), STATE_TERMINATED);
}

fmi2Status shim_reset(void *c)
{
    if (!c) return fmi2Error;
    /* pythonfmu constructs the slave again: it takes the buffer again and writes the start values into it */
    ShimComponent *s = S(c);
    keep_thread_state();
    release_slave_methods(s);
    s->attached = 0;
    attaching = s;
    s->error_logged = 0;
    fmi2Status st = real_fmi2Reset(s->inner);
    attaching = NULL;
    return transition(s, st, STATE_INSTANTIATED);
}

/* ---- the step, and FMI 2.0's status queries -------------------------------------------------------------- */
fmi2Status shim_do_step(void *c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                        fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    BEGIN(c);
    if (FAST(c) && S(c)->py_step) {
        /* the slave refuses a step at the wrong time or of a bad size (state unchanged) and reports a failure of
           the model by setting its mode to error */
        ShimComponent *s = S(c);
        int ok = call_slave(s, s->py_step, 1, currentCommunicationPoint, communicationStepSize);
        if (!ok && !s->error_logged && state_of(s) == STATE_STEP_FAILED) return fmi2Discard;
        return ok && !s->error_logged ? fmi2OK : fmi2Error;
    }
    FORWARD(c, real_fmi2DoStep(S(c)->inner, currentCommunicationPoint, communicationStepSize,
                               noSetFMUStatePriorToCurrentPoint));
}

/* FMI 2.0's status queries: with the values in C, fmi2Terminated and fmi2LastSuccessfulTime are answered here (the
   slave keeps its state in the mode slot and its time in the time slot: after a step failed, the time it stopped
   at); the rest by pythonfmu */
#define STATUS_QUERY(shim_name, real, type)                                                             \
    fmi2Status shim_name(void *c, const fmi2StatusKind s, type *value)                                 \
    {                                                                                                  \
        FORWARD(c, real(S(c)->inner, s, value));                                                       \
    }
STATUS_QUERY(shim_get_status, real_fmi2GetStatus, fmi2Status)
STATUS_QUERY(shim_get_integer_status, real_fmi2GetIntegerStatus, fmi2Integer)
STATUS_QUERY(shim_get_string_status, real_fmi2GetStringStatus, fmi2String)
static fmi2Status answered_status(ShimComponent *s, const char *function, const void *value)
{
    if (value) return fmi2OK;
    shim_error(s, "%s: value is NULL", function);
    return fmi2Error;
}
fmi2Status shim_get_real_status(void *c, const fmi2StatusKind kind, fmi2Real *value)
{
    if (FAST(c) && kind == fmi2LastSuccessfulTime) {
        if (value) *value = TIME_SLOT(S(c));
        return answered_status(S(c), "fmi2GetRealStatus", value);
    }
    FORWARD(c, real_fmi2GetRealStatus(S(c)->inner, kind, value));
}
fmi2Status shim_get_boolean_status(void *c, const fmi2StatusKind kind, fmi2Boolean *value)
{
    if (FAST(c) && kind == fmi2Terminated) {
        if (value) *value = state_of(S(c)) == STATE_STEP_FAILED ? fmi2True : fmi2False;
        return answered_status(S(c), "fmi2GetBooleanStatus", value);
    }
    FORWARD(c, real_fmi2GetBooleanStatus(S(c)->inner, kind, value));
}

/* ---- for the FMI 3.0 function table (shim.h) -------------------------------------------------------------- */
int shim_state(void *c) { return c ? state_of(S(c)) : STATE_ERROR; }
double shim_time(void *c) { return FAST(c) ? TIME_SLOT(S(c)) : 0.0; }
