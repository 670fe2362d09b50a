/*
 * Logging: the host's logger, wrapped (point 4 of shim.h).  The slave always logs to the shim (shim_logger), which
 * formats the message safely and passes it on as the debug logging and its categories say (errors are always
 * passed on; fmi2SetDebugLogging sets them); a call during which an error was logged returns fmi2Error (checked,
 * and FORWARD in shim_internal.h).  shim_error is how the shim itself logs an error of a call.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

/* ---- logging ----------------------------------------------------------------------------------------- */
static int category_enabled(const ShimComponent *s, const char *category)
{
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; ++i)
        if (category && strcmp(s->categories[i], category) == 0) return 1;
    return 0;
}

void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                 fmi2String category, fmi2String message, ...)
{
    ShimComponent *s = (ShimComponent *)env;
    if (status == fmi2Error || status == fmi2Fatal) s->error_logged = 1;
    if (!s->host.logger) return;
    if (status < fmi2Error && !category_enabled(s, category)) return;
    char text[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "", ap);
    va_end(ap);
    /* pass the formatted text as the message, '%' doubled, with no variadic arguments: hosts that format it get
       the text, and hosts that cannot read variadic arguments (ctypes, as in fmpy) get it too */
    char escaped[2 * sizeof text];
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; ++i) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    (void)instance; /* the name the host gave this instance (a reused one keeps pythonfmu's first name) */
    s->host.logger(s->host.componentEnvironment, s->instance_name, status, category ? category : "", escaped);
}

fmi2Status checked(ShimComponent *s, fmi2Status status)
{
    if (s->error_logged && status < fmi2Error) status = fmi2Error;
    return status;
}

void shim_error(ShimComponent *s, const char *fmt, ...)
{
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    shim_logger(s, s->instance_name, fmi2Error, "logStatusError", "%s", text);
}

/* ---- the debug logging and its categories (fmi2SetDebugLogging) ------------------------------------------ */
void free_categories(ShimComponent *s)
{
    for (size_t i = 0; i < s->n_categories; ++i) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
}

fmi2Status shim_set_debug_logging(void *c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    if (!c) return fmi2Error;
    ShimComponent *s = S(c);
    free_categories(s);
    s->logging_on = loggingOn == fmi2True;
    if (nCategories > 0 && categories) {
        s->categories = (char **)calloc(nCategories, sizeof(char *));
        for (size_t i = 0; i < nCategories; ++i) s->categories[i] = strdup(categories[i] ? categories[i] : "");
        s->n_categories = nCategories;
    }
    return fmi2OK;
}
