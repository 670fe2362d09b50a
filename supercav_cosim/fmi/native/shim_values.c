/*
 * The values (point 5 of shim.h): fmi2Get* and fmi2Set* answered from the instance's value buffer, with the slave's
 * checks (fmi/slave.py) and the variables table (shim_variables.c), without entering Python; only an fmi2Get* of
 * an output that the inputs or parameters set since the last computation may have changed calls the slave's
 * refresh, once (shim_python.c).  Until the slave holds the buffer every call goes to pythonfmu.  String calls are
 * refused: the FMUs have no String variable.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

/* ---- fmi2Get* and fmi2Set* from the value buffer ---------------------------------------------------------- */
static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean"};

/* the variable vr of the given type, or NULL with the error logged */
static const Variable *variable(ShimComponent *s, const char *function, fmi2ValueReference vr, int type)
{
    if (vr >= n_variables) {
        shim_error(s, "%s: unknown value reference %u", function, vr);
        return NULL;
    }
    const Variable *v = &variables[vr];
    if (v->type != type) {
        shim_error(s, "%s: %s (value reference %u) is a %s, not a %s", function, v->name, vr, TYPE_NAMES[v->type],
                   TYPE_NAMES[type]);
        return NULL;
    }
    return v;
}

/* x as Python's repr writes it: the shortest text that reads back as x */
static void real_text(double x, char *out, size_t n)
{
    if (x != x) snprintf(out, n, "nan");
    else if (x == INFINITY) snprintf(out, n, "inf");
    else if (x == -INFINITY) snprintf(out, n, "-inf");
    else {
        for (int digits = 1; digits <= 17; ++digits) {
            snprintf(out, n, "%.*g", digits, x);
            if (strtod(out, NULL) == x) break;
        }
    }
}

/* the slave's checks of a value (fmi/slave.py _set_parameter, _set_input; model/specs.py ParameterSpec.check):
   1 and the value stored, or 0 with the error logged and the previous value kept */
static int set_value(ShimComponent *s, fmi2ValueReference vr, const Variable *v, double x)
{
    const int mode = MODE_SLOT(s);
    char reason[160] = "", text[40];
#define VALUE_TEXT() (v->type == TYPE_REAL ? real_text(x, text, sizeof text) : (void)snprintf(text, sizeof text, "%.0f", x))
    if (v->causality == CAUSALITY_OUTPUT) {
        VALUE_TEXT();
        shim_error(s, "output %s cannot be set; value %s not applied", v->name, text);
        return 0;
    }
    if (v->causality == CAUSALITY_PARAMETER && (mode == STATE_STEP_COMPLETE || mode == STATE_ERROR)) {
        VALUE_TEXT();
        shim_error(s, "parameter %s is fixed after initialisation; value %s not applied", v->name, text);
        return 0;
    }
    if (v->type == TYPE_BOOLEAN && x != 0.0 && x != 1.0) {
        snprintf(reason, sizeof reason, "expected a boolean");
    } else if (x != x) {
        snprintf(reason, sizeof reason, v->causality == CAUSALITY_INPUT ? "not finite" : "NaN is not allowed");
    } else if ((x == INFINITY && !v->allow_inf) || x == -INFINITY) {
        snprintf(reason, sizeof reason, v->causality == CAUSALITY_INPUT ? "not finite" : "must be finite");
    } else if (v->has_min && (x < v->min || (v->min_exclusive && x == v->min))) {
        snprintf(reason, sizeof reason, "must be %s %g", v->min_exclusive ? ">" : ">=", v->min);
    } else if (v->has_max && x > v->max) {
        snprintf(reason, sizeof reason, "must be <= %g", v->max);
    }
    if (*reason) {
        VALUE_TEXT();
        if (v->causality == CAUSALITY_INPUT)
            shim_error(s, "input %s = %s: %s; the previous value %.17g is kept", v->name, text, reason, s->values[vr]);
        else
            shim_error(s, "parameter %s = %s: %s; value not applied", v->name, text, reason);
        return 0;
    }
#undef VALUE_TEXT
    s->values[vr] = x;
    /* outputs follow the inputs (and, before the first step, the parameters) until they are computed again */
    if (mode != STATE_STEP_COMPLETE || !block_sampled) STALE_SLOT(s) = 1.0;
    return 1;
}

#define FAST_SET(shim_name, real, type_code, ctype)                                                         \
    fmi2Status shim_name(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,          \
                         const ctype value[])                                                              \
    {                                                                                                      \
        BEGIN(c);                                                                                          \
        if (!FAST(c)) FORWARD(c, real(S(c)->inner, vr, nvr, value));                                       \
        ShimComponent *s = S(c);                                                                           \
        fmi2Status status = fmi2OK;                                                                        \
        for (size_t i = 0; i < nvr; ++i) {                                                                 \
            const Variable *v = variable(s, function, vr[i], type_code);                                   \
            if (!v || !set_value(s, vr[i], v, (double)value[i])) status = fmi2Error;                       \
        }                                                                                                  \
        return status;                                                                                     \
    }
FAST_SET(shim_set_real, real_fmi2SetReal, TYPE_REAL, fmi2Real)
FAST_SET(shim_set_integer, real_fmi2SetInteger, TYPE_INTEGER, fmi2Integer)
FAST_SET(shim_set_boolean, real_fmi2SetBoolean, TYPE_BOOLEAN, fmi2Boolean)

/* 1 when the buffer holds the value of every requested variable of the type; 0 when an output among them
   may be stale, so that the slave must compute the outputs first; -1 on an unknown or mistyped reference */
static int buffer_is_current(ShimComponent *s, const char *function, const fmi2ValueReference vr[], size_t nvr,
                             int type)
{
    const int mode = MODE_SLOT(s);
    const int stale = STALE_SLOT(s) != 0.0 && mode != STATE_ERROR && mode != STATE_STEP_FAILED;
    int current = 1;
    for (size_t i = 0; i < nvr; ++i) {
        const Variable *v = variable(s, function, vr[i], type);
        if (!v) return -1;
        if (stale && v->causality == CAUSALITY_OUTPUT && (mode != STATE_STEP_COMPLETE || (!block_sampled && v->feedthrough)))
            current = 0;
    }
    return current;
}

#define FAST_GET(shim_name, real, type_code, ctype, convert)                                               \
    fmi2Status shim_name(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,          \
                         ctype value[])                                                                    \
    {                                                                                                      \
        BEGIN(c);                                                                                          \
        if (!FAST(c)) FORWARD(c, real(S(c)->inner, vr, nvr, value));                                       \
        ShimComponent *s = S(c);                                                                           \
        const int current = buffer_is_current(s, function, vr, nvr, type_code);                            \
        if (current < 0) return fmi2Error;                                                                 \
        if (!current) {                                                                                    \
            s->error_logged = 0;                                                                           \
            call_slave(s, s->py_refresh, 0, 0.0, 0.0);                                                     \
            if (s->error_logged) return fmi2Error;                                                         \
        }                                                                                                  \
        for (size_t i = 0; i < nvr; ++i) value[i] = convert(s->values[vr[i]]);                             \
        return fmi2OK;                                                                                     \
    }
#define AS_REAL(x) (x)
#define AS_INTEGER(x) ((fmi2Integer)(x))
#define AS_BOOLEAN(x) ((x) != 0.0 ? fmi2True : fmi2False)
FAST_GET(shim_get_real, real_fmi2GetReal, TYPE_REAL, fmi2Real, AS_REAL)
FAST_GET(shim_get_integer, real_fmi2GetInteger, TYPE_INTEGER, fmi2Integer, AS_INTEGER)
FAST_GET(shim_get_boolean, real_fmi2GetBoolean, TYPE_BOOLEAN, fmi2Boolean, AS_BOOLEAN)

/* The FMUs have no String variable (variables[] holds Reals, Integers and Booleans): every value reference
   of a String call is refused here.  Forwarded, pythonfmu raised through its export layer (fmi2Fatal; found by
   tests/fuzz/fmi_fuzz.c). */
fmi2Status shim_no_strings(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr)
{
    BEGIN(c);
    if (nvr == 0) return fmi2OK;
    if (!vr) {
        shim_error(S(c), "%s: vr is NULL", function);
        return fmi2Error;
    }
    if (vr[0] < n_variables)
        shim_error(S(c), "%s: %s (value reference %u) is a %s, not a String (this FMU has no String variable)",
                   function, variables[vr[0]].name, vr[0], TYPE_NAMES[variables[vr[0]].type]);
    else
        shim_error(S(c), "%s: unknown value reference %u (this FMU has no String variable)", function, vr[0]);
    return fmi2Error;
}
