/*
 * The instances: fmi2Instantiate and fmi2FreeInstance, as the function tables call them (shim_instantiate,
 * shim_free_instance).  An instance (ShimComponent, shim_internal.h) wraps pythonfmu's, with the host's callbacks,
 * its logging and the value buffer it shares with its slave; the first instantiation loads the interpreter and the
 * export library.  The resource location is decoded and checked here (pythonfmu 0.7 reads it wrongly), the GUID
 * against the build's, and a freed instance is kept in a pool, for reuse by the next instantiation of the same FMU
 * (pythonfmu 0.7 leaks on every one).
 */
#define _GNU_SOURCE
#include <Python.h>

#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

/* ---- the instances: the shim's functions for the function tables (shim.h) -------------------------------- */
/* Freed instances, kept for reuse by the next fmi2Instantiate of the same FMU from the same folder: pythonfmu
 * 0.7 leaks on every instantiation (findClass runs the slave module again and keeps the classes it creates, their
 * MRO lists and repr strings, about 6 KB, and adds the resources folder to sys.path once more), while fmi2Reset
 * constructs a fresh slave without any of that.  A reused instance is reset: to the host it is a new one. */
#define POOL_SIZE 8
static ShimComponent *pool[POOL_SIZE];
static size_t pool_count = 0;

static ShimComponent *take_from_pool(fmi2Type type, fmi2String guid, fmi2String location)
{
    ShimComponent *found = NULL;
    pthread_mutex_lock(&load_lock);
    for (size_t i = 0; i < pool_count && !found; ++i) {
        ShimComponent *p = pool[i];
        if (p->fmu_type == (int)type && strcmp(p->guid, guid ? guid : "") == 0 &&
            strcmp(p->resource_location, location ? location : "") == 0) {
            found = p;
            pool[i] = pool[--pool_count];
        }
    }
    pthread_mutex_unlock(&load_lock);
    return found;
}

static int put_in_pool(ShimComponent *s)
{
    int kept = 0;
    pthread_mutex_lock(&load_lock);
    if (pool_count < POOL_SIZE) {
        pool[pool_count++] = s;
        kept = 1;
    }
    pthread_mutex_unlock(&load_lock);
    return kept;
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

/* the host's side of an instance: its callbacks, name and logging (set anew when an instance is reused) */
static void adopt(ShimComponent *s, fmi2String instanceName, const fmi2CallbackFunctions *functions,
                  fmi2Boolean loggingOn)
{
    s->host = *functions;
    free(s->instance_name);
    s->instance_name = strdup(instanceName ? instanceName : "");
    free_categories(s);
    s->logging_on = loggingOn == fmi2True;
    s->error_logged = 0;
}

static void destroy(ShimComponent *s)
{
    if (s->inner) real_fmi2FreeInstance(s->inner);
    free_categories(s);
    free(s->values);
    free(s->instance_name);
    free(s->guid);
    free(s->resource_location);
    free(s->states);
    free(s);
}

/* The resources folder of a resource location: a "file:" URI (FMI 2.0: file:///path or file://localhost/path,
 * percent-encoded; a host may encode any byte, as fmpy's Path.as_uri() does spaces, '#', '%' and non-ASCII
 * bytes) decoded into a path, or a plain path (FMI 3.0's resourcePath) taken as it is.  1 with the path in
 * `out`, or 0 with the reason in `why`.  pythonfmu 0.7 reads the location itself, decoding only "%20", and
 * dereferences a NULL class when the slave module is not found there: it is given the path found here, checked
 * to hold the slave module, and never one it would read as another (a literal "%20" in the path). */
static int hex_digit(char c) { return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10
                                      : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1; }

static int resources_folder(const char *location, char *out, size_t n, char *why, size_t why_n)
{
    if (!location || !*location) {
        snprintf(why, why_n, "no resource location given");
        return 0;
    }
    size_t j = 0;
    if (strncmp(location, "file:", 5) == 0) {
        const char *p = location + 5;
        if (strncmp(p, "//localhost/", 12) == 0) p += 11;
        else if (strncmp(p, "///", 3) == 0) p += 2;
        else if (strncmp(p, "//", 2) == 0) {
            snprintf(why, why_n, "resource location %s: a file URI of another host", location);
            return 0;
        }
        for (; *p && j + 1 < n; ++p) {
            if (*p == '%' && hex_digit(p[1]) >= 0 && hex_digit(p[2]) >= 0) {
                out[j++] = (char)(16 * hex_digit(p[1]) + hex_digit(p[2]));
                p += 2;
            } else {
                out[j++] = *p;
            }
        }
        out[j] = '\0';
    } else {
        snprintf(out, n, "%s", location);
        j = strlen(out);
    }
    while (j > 1 && out[j - 1] == '/') out[--j] = '\0';
    if (strstr(out, "%20")) {
        snprintf(why, why_n, "the FMU's folder %s has \"%%20\" in its name, which pythonfmu's export library reads "
                 "as a space: unzip the FMU elsewhere", out);
        return 0;
    }
    char module[PATH_MAX + 32];
    snprintf(module, sizeof module, "%s/slavemodule.txt", out);
    FILE *f = fopen(module, "r");
    if (!f) {
        snprintf(why, why_n, "resource location %s: no FMU resources at %s (%s)", location, out, strerror(errno));
        return 0;
    }
    fclose(f);
    return 1;
}

/* why an instantiation is refused, to the host's logger as shim_logger passes messages: the text, '%' doubled,
   no variadic arguments (a host that cannot read them, as fmpy's, gets the text too) */
static void refuse_instance(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *why)
{
    char escaped[2 * (PATH_MAX + 256)];
    size_t j = 0;
    for (size_t i = 0; why[i] && j + 2 < sizeof escaped; ++i) {
        if (why[i] == '%') escaped[j++] = '%';
        escaped[j++] = why[i];
    }
    escaped[j] = '\0';
    functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error, "logStatusError",
                      escaped);
}

/* a new instance for the host's callbacks (its logger is required), or NULL with the reason logged; the
   shim loads the interpreter and pythonfmu's library on the first */
void *shim_instantiate(fmi2String instanceName, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                       const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const fmi2Type fmuType = fmi2CoSimulation;
    if (!functions || !functions->logger) return NULL;
    if (!load_real_library()) {
        refuse_instance(functions, instanceName, load_error);
        return NULL;
    }
    char resources[PATH_MAX], why[PATH_MAX + 256];
    if (*built_guid && strcmp(fmuGUID ? fmuGUID : "", built_guid) != 0) {
        /* as the Reference-FMUs check theirs: a modelDescription.xml of another build than these binaries */
        snprintf(why, sizeof why, "the GUID (FMI 3.0: instantiation token) given, %.100s, is not this FMU's, %s: the "
                 "modelDescription.xml it came from is of another build", fmuGUID ? fmuGUID : "NULL", built_guid);
        refuse_instance(functions, instanceName, why);
        return NULL;
    }
    if (!resources_folder(fmuResourceLocation, resources, sizeof resources, why, sizeof why)) {
        refuse_instance(functions, instanceName, why);
        return NULL;
    }
    keep_thread_state();
    ShimComponent *s = take_from_pool(fmuType, fmuGUID, resources);
    if (s) {
        adopt(s, instanceName, functions, loggingOn);
        s->attached = 0;
        attaching = s;
        fmi2Status st = real_fmi2Reset(s->inner); /* a fresh slave, which takes the buffer again */
        attaching = NULL;
        if (st <= fmi2Warning && !s->error_logged) {
            set_state(s, STATE_INSTANTIATED);
            return s;
        }
        destroy(s);
    }
    s = (ShimComponent *)calloc(1, sizeof *s);
    if (!s) return NULL;
    adopt(s, instanceName, functions, loggingOn);
    s->wrapped = *functions;
    s->wrapped.logger = shim_logger;
    s->wrapped.allocateMemory = allocate; /* the shim's own: the host's may be gone when an instance is reused */
    s->wrapped.freeMemory = free;
    s->wrapped.stepFinished = NULL;
    s->wrapped.componentEnvironment = s;
    s->fmu_type = (int)fmuType;
    s->guid = strdup(fmuGUID ? fmuGUID : "");
    s->resource_location = strdup(resources);
    if (n_variables) s->values = (double *)calloc(BUFFER_SLOTS, sizeof(double));
    /* the slave always logs to the shim, which filters by category; while it is constructed it may take the
       value buffer */
    attaching = s;
    s->inner = real_fmi2Instantiate(instanceName, fmuType, fmuGUID, resources, &s->wrapped, visible, fmi2True);
    attaching = NULL;
    if (!s->inner) {
        destroy(s);
        return NULL;
    }
    set_state(s, STATE_INSTANTIATED);
    return s;
}

void shim_free_instance(void *c)
{
    if (!c) return;
    ShimComponent *s = S(c);
    keep_thread_state();
    release_slave_methods(s);
    s->host.logger = NULL; /* nothing more goes to this host */
    if (!put_in_pool(s)) destroy(s);
}
