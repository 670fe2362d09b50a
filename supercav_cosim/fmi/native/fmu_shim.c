/*
 * supercav-cosim FMU loader shim: the FMU's binary, in front of pythonfmu's export library.
 *
 * Why: pythonfmu's export library does not link libpython; it expects libpython's symbols to be in the
 * process already (true in a Python host, false in a C/C++ host, where dlopen fails with
 * "undefined symbol: _Py_NoneStruct").  This shim
 *   1. makes a libpython available with RTLD_GLOBAL (so Python's extension modules resolve too), unless the
 *      process already has one;
 *   2. initialises the interpreter with an explicit home (isolated: no PYTHONHOME/PYTHONPATH, no user site,
 *      no signal handlers) unless it is already initialised, and releases the GIL;
 *   3. loads the real export library from the FMU's binaries folder and forwards every FMI call to it;
 *   4. wraps the host's logger: messages are formatted safely, honour fmi2SetDebugLogging and its categories
 *      (errors are always passed on), and a call during which the slave logged an error returns fmi2Error.
 *
 * Compiled by supercav_cosim.build against the building interpreter's Python.h; the interpreter to load is
 * read from resources/python.cfg (lines "libpython=..." and "home=..."), overridable with the environment
 * variables SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef SHIM_REAL_LIBRARY
#error "SHIM_REAL_LIBRARY (file name of the export library beside this one) must be defined"
#endif

/* ---- the real library's entry points ------------------------------------------------------------- */
#define FMI2_FUNCTIONS(X)                                                                              \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment)               \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset)        \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString)                               \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString)                               \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize)           \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative)               \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep)    \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus)             \
    X(fmi2GetStringStatus)

#define DECLARE_POINTER(name) static name##TYPE *real_##name = NULL;
FMI2_FUNCTIONS(DECLARE_POINTER)

static void (*real_finalize)(void) = NULL;
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded = 0;
static char load_error[8192] = "";

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions wrapped;
    char *instance_name;
    int logging_on;
    size_t n_categories;
    char **categories;
    int error_logged;
} ShimComponent;

/* ---- locating things ------------------------------------------------------------------------------ */
static void own_directory(char *out, size_t n)
{
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&own_directory, &info) && info.dli_fname) {
        snprintf(out, n, "%s", info.dli_fname);
        char *slash = strrchr(out, '/');
        if (slash) *slash = '\0';
    }
}

static void read_config(const char *key, const char *env, char *out, size_t n)
{
    out[0] = '\0';
    const char *e = getenv(env);
    if (e && *e) {
        snprintf(out, n, "%s", e);
        return;
    }
    /* binaries/linux64/<this>.so -> <fmu>/resources/python.cfg */
    char path[PATH_MAX];
    own_directory(path, sizeof path);
    strncat(path, "/../../resources/python.cfg", sizeof path - strlen(path) - 1);
    FILE *f = fopen(path, "r");
    if (!f) return;
    char line[PATH_MAX + 64];
    size_t klen = strlen(key);
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (strncmp(line, key, klen) == 0 && line[klen] == '=') {
            snprintf(out, n, "%s", line + klen + 1);
            break;
        }
    }
    fclose(f);
}

/* pythonfmu 0.7 keeps its interpreter state in a static shared_ptr and also resets that pointer in a
 * library destructor, finalizePythonInterpreter, which the loader runs *after* the static object's own
 * destructor: it then decrements a freed reference count, and now and then corrupts the heap at process
 * exit ("corrupted double-linked list", seen in Python hosts).  Calling it from an atexit handler of this
 * shim, registered after the export library is loaded, runs it first: the pointer is reset while it is
 * valid, and the two later destructors find it empty.  Instances hold their own reference to the state. */
static void release_export_library_state(void)
{
    if (real_finalize) real_finalize();
    real_finalize = NULL;
}

/* ---- the interpreter ------------------------------------------------------------------------------- */
typedef int (*IsInitializedFn)(void);
typedef void (*InitIsolatedConfigFn)(PyConfig *);
typedef PyStatus (*SetBytesStringFn)(PyConfig *, wchar_t **, const char *);
typedef PyStatus (*InitializeFromConfigFn)(const PyConfig *);
typedef void (*ConfigClearFn)(PyConfig *);
typedef int (*StatusExceptionFn)(PyStatus);
typedef PyThreadState *(*SaveThreadFn)(void);

static int ensure_python(void)
{
    void *scope = RTLD_DEFAULT;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        char lib[PATH_MAX];
        read_config("libpython", "SUPERCAV_FMU_LIBPYTHON", lib, sizeof lib);
        if (!*lib) snprintf(lib, sizeof lib, "libpython%d.%d.so.1.0", PY_MAJOR_VERSION, PY_MINOR_VERSION);
        /* RTLD_GLOBAL: the export library and Python's extension modules resolve against it. */
        scope = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
        if (!scope) {
            snprintf(load_error, sizeof load_error, "cannot load the Python library %s: %s", lib, dlerror());
            return 0;
        }
    }
    IsInitializedFn is_initialized = (IsInitializedFn)dlsym(scope, "Py_IsInitialized");
    if (!is_initialized) {
        snprintf(load_error, sizeof load_error, "no Py_IsInitialized in the Python library");
        return 0;
    }
    if (is_initialized()) return 1; /* a Python host, or another FMU did it: use that interpreter */

    InitIsolatedConfigFn init_config = (InitIsolatedConfigFn)dlsym(scope, "PyConfig_InitIsolatedConfig");
    SetBytesStringFn set_string = (SetBytesStringFn)dlsym(scope, "PyConfig_SetBytesString");
    InitializeFromConfigFn initialize = (InitializeFromConfigFn)dlsym(scope, "Py_InitializeFromConfig");
    ConfigClearFn clear = (ConfigClearFn)dlsym(scope, "PyConfig_Clear");
    StatusExceptionFn is_exception = (StatusExceptionFn)dlsym(scope, "PyStatus_Exception");
    SaveThreadFn save_thread = (SaveThreadFn)dlsym(scope, "PyEval_SaveThread");
    if (!init_config || !set_string || !initialize || !clear || !is_exception || !save_thread) {
        snprintf(load_error, sizeof load_error, "the Python library lacks the PyConfig API (Python >= 3.8 needed)");
        return 0;
    }
    char home[PATH_MAX];
    read_config("home", "SUPERCAV_FMU_PYTHONHOME", home, sizeof home);

    PyConfig config;
    init_config(&config);
    config.site_import = 0;          /* the FMU carries all it imports in resources/ */
    config.install_signal_handlers = 0;
    PyStatus status = {0};
    if (*home) status = set_string(&config, &config.home, home);
    if (!is_exception(status)) status = initialize(&config);
    clear(&config);
    if (is_exception(status)) {
        snprintf(load_error, sizeof load_error, "Python initialisation failed (home %s): %s",
                 *home ? home : "(default)", status.err_msg ? status.err_msg : "unknown error");
        return 0;
    }
    save_thread(); /* release the GIL: pythonfmu takes it with PyGILState_Ensure on every call */
    return 1;
}

static int load_real_library(void)
{
    pthread_mutex_lock(&load_lock);
    if (!loaded && !*load_error) {
        if (ensure_python()) {
            char path[PATH_MAX];
            own_directory(path, sizeof path);
            strncat(path, "/" SHIM_REAL_LIBRARY, sizeof path - strlen(path) - 1);
            void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
            if (!h) {
                snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
            } else {
                int ok = 1;
#define RESOLVE(name)                                                   \
    real_##name = (name##TYPE *)dlsym(h, #name);                       \
    if (!real_##name) ok = 0;
                FMI2_FUNCTIONS(RESOLVE)
                real_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
                if (real_finalize) atexit(release_export_library_state);
                if (ok) loaded = 1;
                else snprintf(load_error, sizeof load_error, "%s lacks FMI 2 functions", path);
            }
        }
    }
    pthread_mutex_unlock(&load_lock);
    return loaded;
}

/* ---- logging ----------------------------------------------------------------------------------------- */
static int category_enabled(const ShimComponent *s, const char *category)
{
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; ++i)
        if (category && strcmp(s->categories[i], category) == 0) return 1;
    return 0;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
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
    s->host.logger(s->host.componentEnvironment, instance ? instance : s->instance_name, status,
                   category ? category : "", escaped);
}

static fmi2Status checked(ShimComponent *s, fmi2Status status)
{
    if (s->error_logged && status < fmi2Error) status = fmi2Error;
    return status;
}

#define S(c) ((ShimComponent *)(c))
#define FORWARD(c, call)                                   \
    do {                                                   \
        if (!(c)) return fmi2Error;                        \
        S(c)->error_logged = 0;                            \
        fmi2Status st_ = call;                             \
        return checked(S(c), st_);                         \
    } while (0)

/* ---- FMI 2 API ---------------------------------------------------------------------------------------- */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!functions) return NULL;
    if (!load_real_library()) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                              "logStatusError", "%s", load_error);
        return NULL;
    }
    ShimComponent *s = (ShimComponent *)calloc(1, sizeof *s);
    if (!s) return NULL;
    s->host = *functions;
    s->wrapped = *functions;
    s->wrapped.logger = shim_logger;
    s->wrapped.componentEnvironment = s;
    s->instance_name = strdup(instanceName ? instanceName : "");
    s->logging_on = loggingOn == fmi2True;
    /* the slave always logs to the shim, which filters by category */
    s->inner = real_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->wrapped, visible,
                                    fmi2True);
    if (!s->inner) {
        free(s->instance_name);
        free(s);
        return NULL;
    }
    return s;
}

static void free_categories(ShimComponent *s)
{
    for (size_t i = 0; i < s->n_categories; ++i) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    real_fmi2FreeInstance(S(c)->inner);
    free_categories(S(c));
    free(S(c)->instance_name);
    free(c);
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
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

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FORWARD(c, real_fmi2SetupExperiment(S(c)->inner, toleranceDefined, tolerance, startTime, stopTimeDefined,
                                        stopTime));
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FORWARD(c, real_fmi2EnterInitializationMode(S(c)->inner));
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FORWARD(c, real_fmi2ExitInitializationMode(S(c)->inner));
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(c, real_fmi2Terminate(S(c)->inner)); }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { FORWARD(c, real_fmi2Reset(S(c)->inner)); }

#define GETSET(name, type)                                                                             \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) \
    {                                                                                                  \
        FORWARD(c, real_##name(S(c)->inner, vr, nvr, value));                                          \
    }
GETSET(fmi2GetReal, fmi2Real)
GETSET(fmi2GetInteger, fmi2Integer)
GETSET(fmi2GetBoolean, fmi2Boolean)
GETSET(fmi2GetString, fmi2String)
GETSET(fmi2SetReal, const fmi2Real)
GETSET(fmi2SetInteger, const fmi2Integer)
GETSET(fmi2SetBoolean, const fmi2Boolean)
GETSET(fmi2SetString, const fmi2String)

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    FORWARD(c, real_fmi2GetFMUstate(S(c)->inner, state));
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    FORWARD(c, real_fmi2SetFMUstate(S(c)->inner, state));
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    FORWARD(c, real_fmi2FreeFMUstate(S(c)->inner, state));
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    FORWARD(c, real_fmi2SerializedFMUstateSize(S(c)->inner, state, size));
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    FORWARD(c, real_fmi2SerializeFMUstate(S(c)->inner, state, bytes, size));
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *state)
{
    FORWARD(c, real_fmi2DeSerializeFMUstate(S(c)->inner, bytes, size, state));
}
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    FORWARD(c, real_fmi2GetDirectionalDerivative(S(c)->inner, vUnknown, nUnknown, vKnown, nKnown, dvKnown,
                                                 dvUnknown));
}
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    FORWARD(c, real_fmi2SetRealInputDerivatives(S(c)->inner, vr, nvr, order, value));
}
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    FORWARD(c, real_fmi2GetRealOutputDerivatives(S(c)->inner, vr, nvr, order, value));
}
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FORWARD(c, real_fmi2DoStep(S(c)->inner, currentCommunicationPoint, communicationStepSize,
                               noSetFMUStatePriorToCurrentPoint));
}
FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(c, real_fmi2CancelStep(S(c)->inner)); }

#define STATUS_QUERY(name, type)                                                                        \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2StatusKind s, type *value)                  \
    {                                                                                                  \
        FORWARD(c, real_##name(S(c)->inner, s, value));                                                \
    }
STATUS_QUERY(fmi2GetStatus, fmi2Status)
STATUS_QUERY(fmi2GetRealStatus, fmi2Real)
STATUS_QUERY(fmi2GetIntegerStatus, fmi2Integer)
STATUS_QUERY(fmi2GetBooleanStatus, fmi2Boolean)
STATUS_QUERY(fmi2GetStringStatus, fmi2String)
