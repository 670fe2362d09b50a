/*
 * supercav-cosim FMU runtime: the FMU's binary, in front of pythonfmu's export library, with one function table
 * linked to it: fmi2_functions.c for an FMI 2.0 FMU, fmi3_functions.c for an FMI 3.0 one (as the Reference-FMUs
 * keep each version's functions and state machine in a file of its own).  The tables call the functions of
 * shim.h, which are hidden: the binary exports the table's FMI functions and this runtime's Python module.
 *
 * Why: pythonfmu's export library does not link libpython; it expects libpython's symbols to be in the
 * process already (true in a Python host, false in a C/C++ host, where dlopen fails with
 * "undefined symbol: _Py_NoneStruct").  This shim
 *   1. makes a libpython available with RTLD_GLOBAL (so Python's extension modules resolve too), unless the
 *      process already has one;
 *   2. initialises the interpreter with an explicit home (isolated: no PYTHONHOME/PYTHONPATH, no user site,
 *      no signal handlers) unless it is already initialised, and releases the GIL;
 *   3. loads the real export library from the FMU's binaries folder and forwards to it what is not done here;
 *   4. wraps the host's logger: messages are formatted safely, honour the debug logging and its categories
 *      (errors are always passed on), and a call during which the slave logged an error returns fmi2Error;
 *   5. keeps every variable's value in C memory, one buffer of doubles per instance indexed by value
 *      reference, shared with the Python slave (which gets it as a memoryview from this library's Python
 *      module _supercav_shim while it is constructed).  fmi2Get* and fmi2Set* are answered from it, with the
 *      slave's checks (resources/variables.tsv, written by the build, gives each variable's type, causality,
 *      bounds and name), without entering Python; only an fmi2Get* of an output that the inputs or parameters
 *      set since the last computation may have changed goes on to Python, once;
 *   6. gives each host thread that calls into Python a thread state of its own that outlives the call, so a
 *      worker thread (libcosim, Ecos) pays for taking the GIL, not for creating and destroying a thread state.
 *
 * Compiled by supercav_cosim.build against the building interpreter's Python.h; the interpreter to load is
 * read from resources/python.cfg (lines "libpython=..." and "home=..."), overridable with the environment
 * variables SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "fmi2Functions.h"
#include "shim.h"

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

/* ---- the variables (resources/variables.tsv) -------------------------------------------------------- */
enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN };
enum { CAUSALITY_PARAMETER, CAUSALITY_INPUT, CAUSALITY_OUTPUT };

typedef struct {
    int type;
    int causality;
    int feedthrough;    /* an output that depends directly on inputs */
    int min_exclusive;
    int allow_inf;      /* +inf is a legal value (a parameter meaning "no limit") */
    int has_min, has_max;
    double min, max;
    int event_of;       /* a fault window's onset or end: the value reference of its "enabled" flag; else -1 */
    char name[128];
} Variable;

static Variable *variables = NULL;
static size_t n_variables = 0;
static int block_sampled = 0; /* the block holds its outputs over a step */
static char built_guid[128] = ""; /* the FMU's GUID (FMI 3.0: instantiation token), from the table; "" = not checked */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions wrapped;
    char *instance_name;
    int logging_on;
    size_t n_categories;
    char **categories;
    int error_logged;
    /* values by value reference, then the slave's mode and its "outputs may be stale" flag */
    double *values;
    int attached;        /* the Python slave took the buffer: the fast paths are on */
    PyObject *py_step;   /* the slave's do_step(t, h) -> bool, called directly by fmi2DoStep */
    PyObject *py_refresh; /* the slave's method that computes the outputs into the buffer */
    PyObject *py_check_state; /* the slave's check_state_bytes(payload) -> bool, before a state is decoded */
    int state;           /* the FMI state (STATE_*), where there is no buffer to keep it in */
    int fmu_type;        /* what the instance was instantiated with: a freed instance is kept for reuse */
    char *guid;
    char *resource_location;
    fmi2FMUstate *states; /* the FMU states this instance gave out and has not freed (live_state) */
    size_t n_states, cap_states;
} ShimComponent;

#define S(c) ((ShimComponent *)(c))
#define MODE_SLOT(s) ((int)(s)->values[n_variables])
#define STALE_SLOT(s) ((s)->values[n_variables + 1])
#define TIME_SLOT(s) ((s)->values[n_variables + 2])
/* the buffer: the values, then the mode, the stale flag and the slave's time (fmi/slave.py) */
#define BUFFER_SLOTS (n_variables + 3)

/* ---- the model's life-cycle states --------------------------------------------------------------------------
 * The states (shim.h SHIM_*), with the codes the slave keeps in the buffer's mode slot (fmi/slave.py MODES): those
 * of FMI 2.0 co-simulation, onto which fmi3_functions.c maps FMI 3.0's.  "error" is the state after the model
 * itself failed (inconsistent parameters, a failed step); "step failed" the state after a step the model could
 * not complete and after which it wants the simulation to end (a vehicle outside the model's envelope: fmi2DoStep
 * returns fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) says so, fmi2GetRealStatus(fmi2LastSuccessfulTime)
 * says when).  Which call is
 * legal in which state is each function table's (fmi2_functions.c, fmi3_functions.c): the runtime's functions
 * (shim_*) are called only where they are legal.  A call refused for its arguments (a NaN input, a step at the
 * wrong time) returns fmi2Error and leaves the state. */
enum { STATE_INSTANTIATED = SHIM_INSTANTIATED, STATE_INITIALIZATION = SHIM_INITIALIZATION,
       STATE_STEP_COMPLETE = SHIM_STEP_COMPLETE, STATE_ERROR = SHIM_ERROR, STATE_TERMINATED = SHIM_TERMINATED,
       STATE_STEP_FAILED = SHIM_STEP_FAILED, N_STATES };
static const char *STATE_NAMES[N_STATES] = {"instantiated", "initialization mode", "step complete", "error",
                                            "terminated", "step failed"};

static int state_of(const ShimComponent *s)
{
    const int st = s->values && s->attached ? MODE_SLOT(s) : s->state;
    return st >= 0 && st < N_STATES ? st : STATE_ERROR;
}

static void set_state(ShimComponent *s, int st)
{
    s->state = st;
    if (s->values && s->attached) s->values[n_variables] = st;
}

static void shim_error(ShimComponent *s, const char *fmt, ...);

/* 1 when function is legal in the instance's state (a mask of SHIM_IN_*); otherwise 0, and the refusal logged */
int shim_legal(void *c, const char *function, int states)
{
    ShimComponent *s = (ShimComponent *)c;
    s->error_logged = 0;
    if ((1 << state_of(s)) & states) return 1;
    shim_error(s, "%s is not allowed in state %s", function, STATE_NAMES[state_of(s)]);
    return 0;
}

/* the start of a runtime function: a call of an instance, no error logged yet */
#define BEGIN(c)                                                       \
    do {                                                               \
        if (!(c)) return fmi2Error;                                    \
        S(c)->error_logged = 0;                                        \
    } while (0)

/* the instance whose Python slave is being constructed on this thread (fmi2Instantiate, fmi2Reset) */
static __thread ShimComponent *attaching = NULL;
static void release_slave_methods(ShimComponent *s);

/* the instance whose slave this thread calls directly (fmi2DoStep, a refresh of the outputs): its messages go
   straight to the host's logger */
static __thread ShimComponent *calling = NULL;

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

/* <fmu>/resources, from binaries/linux64/<this>.so */
static void resources_directory(char *out, size_t n)
{
    own_directory(out, n);
    strncat(out, "/../../resources", n - strlen(out) - 1);
}

/* the value of "key=" in resources/python.cfg, or of the environment variable env when it is set (env may be
   NULL); a relative path value is taken relative to resources/ */
static void read_config(const char *key, const char *env, char *out, size_t n)
{
    out[0] = '\0';
    const char *e = env ? getenv(env) : NULL;
    if (e && *e) {
        snprintf(out, n, "%s", e);
        return;
    }
    char path[PATH_MAX];
    resources_directory(path, sizeof path);
    strncat(path, "/python.cfg", sizeof path - strlen(path) - 1);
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
    if (*out && *out != '/' && strcmp(key, "runtime") != 0 && strcmp(key, "version") != 0 &&
        strcmp(key, "preload") != 0) {
        char relative[PATH_MAX];
        snprintf(relative, sizeof relative, "%s", out);
        resources_directory(path, sizeof path);
        snprintf(out, n, "%s/%s", path, relative);
    }
}

/* resources/variables.tsv: "sampled 0|1", "guid GUID", then per value reference, in order:
 * vr type causality feedthrough min_exclusive allow_inf min max event name (tab-separated; "-" = no bound;
 * event: the value reference of the "enabled" flag of the fault window whose onset or end this is, or -1) */
static void load_variables(void)
{
    char path[PATH_MAX];
    own_directory(path, sizeof path);
    strncat(path, "/../../resources/variables.tsv", sizeof path - strlen(path) - 1);
    FILE *f = fopen(path, "r");
    if (!f) return; /* an FMU without the table: every call goes to the slave */
    char line[512];
    size_t cap = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#') continue;
        if (strncmp(line, "sampled ", 8) == 0) {
            block_sampled = atoi(line + 8);
            continue;
        }
        if (strncmp(line, "guid ", 5) == 0) {
            snprintf(built_guid, sizeof built_guid, "%s", line + 5);
            built_guid[strcspn(built_guid, "\r\n")] = '\0';
            continue;
        }
        unsigned vr;
        char type, causality[16], min[64], max[64], name[128];
        int ff, mex, inf, event;
        if (sscanf(line, "%u %c %15s %d %d %d %63s %63s %d %127s", &vr, &type, causality, &ff, &mex, &inf, min, max,
                   &event, name) != 10 || vr != n_variables) {
            n_variables = 0; /* a malformed table: no fast paths */
            break;
        }
        if (n_variables == cap) {
            cap = cap ? 2 * cap : 64;
            Variable *grown = (Variable *)realloc(variables, cap * sizeof *variables);
            if (!grown) { n_variables = 0; break; }
            variables = grown;
        }
        Variable *v = &variables[n_variables++];
        v->type = type == 'R' ? TYPE_REAL : type == 'I' ? TYPE_INTEGER : TYPE_BOOLEAN;
        v->causality = strcmp(causality, "parameter") == 0 ? CAUSALITY_PARAMETER
                       : strcmp(causality, "input") == 0   ? CAUSALITY_INPUT
                                                           : CAUSALITY_OUTPUT;
        v->feedthrough = ff;
        v->min_exclusive = mex;
        v->allow_inf = inf;
        v->has_min = strcmp(min, "-") != 0;
        v->has_max = strcmp(max, "-") != 0;
        v->min = v->has_min ? strtod(min, NULL) : 0.0;
        v->max = v->has_max ? strtod(max, NULL) : 0.0;
        v->event_of = event;
        snprintf(v->name, sizeof v->name, "%s", name);
    }
    fclose(f);
    for (size_t i = 0; i < n_variables; ++i) {
        const int e = variables[i].event_of;
        if (e >= 0 && ((size_t)e >= n_variables || variables[e].type != TYPE_BOOLEAN)) variables[i].event_of = -1;
    }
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

typedef const char *(*GetVersionFn)(void);
typedef void (*PreConfigInitFn)(PyPreConfig *);
typedef PyStatus (*PreInitializeFn)(const PyPreConfig *);
typedef PyStatus (*WideListAppendFn)(PyWideStringList *, const wchar_t *);

/* the runtime: "bundled" (resources/python, needsExecutionTool="false") or "system" (python.cfg's paths) */
static int runtime_is_bundled(void)
{
    char runtime[32];
    read_config("runtime", NULL, runtime, sizeof runtime);
    return strcmp(runtime, "bundled") == 0;
}

static int ensure_python(void)
{
    const int bundled = runtime_is_bundled();
    char version[32];
    read_config("version", NULL, version, sizeof version);
    void *scope = RTLD_DEFAULT;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        char lib[PATH_MAX];
        if (bundled) {
            /* the libraries the bundled extension modules need (zlib), by soname, before Python asks for them */
            char preload[PATH_MAX], resources[PATH_MAX], one[2 * PATH_MAX];
            read_config("preload", NULL, preload, sizeof preload);
            resources_directory(resources, sizeof resources);
            for (char *save = NULL, *tok = strtok_r(preload, ":", &save); tok; tok = strtok_r(NULL, ":", &save)) {
                snprintf(one, sizeof one, "%s/%s", resources, tok);
                if (!dlopen(one, RTLD_NOW | RTLD_GLOBAL)) {
                    snprintf(load_error, sizeof load_error, "cannot load %s from the FMU: %s", one, dlerror());
                    return 0;
                }
            }
            read_config("libpython", NULL, lib, sizeof lib);
        } else {
            read_config("libpython", "SUPERCAV_FMU_LIBPYTHON", lib, sizeof lib);
        }
        if (!*lib) snprintf(lib, sizeof lib, "libpython%d.%d.so.1.0", PY_MAJOR_VERSION, PY_MINOR_VERSION);
        /* RTLD_GLOBAL: the export library and Python's extension modules resolve against it. */
        scope = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
        if (!scope) {
            snprintf(load_error, sizeof load_error,
                     bundled ? "cannot load the FMU's Python runtime %s: %s (the FMU needs Linux x86-64 with glibc; "
                               "rebuild it, or build it with --runtime system for this machine's Python)"
                             : "cannot load the Python library %s: %s (install that Python, point "
                               "SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME at another shared build of the "
                               "same version, or rebuild the FMU with the default --runtime bundled)",
                     lib, dlerror());
            return 0;
        }
    }
    IsInitializedFn is_initialized = (IsInitializedFn)dlsym(scope, "Py_IsInitialized");
    if (!is_initialized) {
        snprintf(load_error, sizeof load_error, "no Py_IsInitialized in the Python library");
        return 0;
    }
    /* a Python host, or another FMU did it: use that interpreter, whatever its version (the FMU's Python code
       runs on 3.10 and later); never a second libpython in the process */
    if (is_initialized()) return 1;

    GetVersionFn get_version = (GetVersionFn)dlsym(scope, "Py_GetVersion");
    char expected[40];
    snprintf(expected, sizeof expected, "%s.", *version ? version : "");
    if (*version && get_version && strncmp(get_version(), expected, strlen(expected)) != 0 &&
        strncmp(get_version(), version, strlen(version)) != 0) {
        snprintf(load_error, sizeof load_error,
                 "this process has a Python library %.20s loaded but not started, and the FMU's runtime is Python %s: "
                 "start that interpreter before loading the FMU, or load the FMU in a process without Python",
                 get_version(), version);
        return 0;
    }
    InitIsolatedConfigFn init_config = (InitIsolatedConfigFn)dlsym(scope, "PyConfig_InitIsolatedConfig");
    SetBytesStringFn set_string = (SetBytesStringFn)dlsym(scope, "PyConfig_SetBytesString");
    InitializeFromConfigFn initialize = (InitializeFromConfigFn)dlsym(scope, "Py_InitializeFromConfig");
    ConfigClearFn clear = (ConfigClearFn)dlsym(scope, "PyConfig_Clear");
    StatusExceptionFn is_exception = (StatusExceptionFn)dlsym(scope, "PyStatus_Exception");
    SaveThreadFn save_thread = (SaveThreadFn)dlsym(scope, "PyEval_SaveThread");
    WideListAppendFn list_append = (WideListAppendFn)dlsym(scope, "PyWideStringList_Append");
    if (!init_config || !set_string || !initialize || !clear || !is_exception || !save_thread || !list_append) {
        snprintf(load_error, sizeof load_error, "the Python library lacks the PyConfig API (Python >= 3.8 needed)");
        return 0;
    }
    char home[PATH_MAX];
    read_config("home", bundled ? NULL : "SUPERCAV_FMU_PYTHONHOME", home, sizeof home);

    if (bundled) {
        /* UTF-8 mode: whatever the host's locale, the bundle's UTF-8 codec is the only one start-up needs */
        PreConfigInitFn preconfig_init = (PreConfigInitFn)dlsym(scope, "PyPreConfig_InitIsolatedConfig");
        PreInitializeFn preinitialize = (PreInitializeFn)dlsym(scope, "Py_PreInitialize");
        if (preconfig_init && preinitialize) {
            PyPreConfig preconfig;
            preconfig_init(&preconfig);
            preconfig.utf8_mode = 1;
            PyStatus pre = preinitialize(&preconfig);
            if (is_exception(pre)) {
                snprintf(load_error, sizeof load_error, "Python pre-initialisation failed: %s",
                         pre.err_msg ? pre.err_msg : "unknown error");
                return 0;
            }
        }
    }

    PyConfig config;
    init_config(&config);
    config.site_import = 0;          /* the FMU carries all it imports in resources/ */
    config.install_signal_handlers = 0;
    config.write_bytecode = 0;       /* never write into the FMU's folder */
    PyStatus status = {0};
    if (*home) status = set_string(&config, &config.home, home);
    if (bundled && !is_exception(status)) {
        /* exactly the bundle: the compiled standard library and its extension modules */
        char path[PATH_MAX + 64];
        wchar_t wide[PATH_MAX + 64];
        const char *parts[] = {"%s/lib/python%d%d.zip", "%s/lib/python%d.%d/lib-dynload"};
        for (int i = 0; i < 2 && !is_exception(status); ++i) {
            snprintf(path, sizeof path, parts[i], home, PY_MAJOR_VERSION, PY_MINOR_VERSION);
            mbstowcs(wide, path, sizeof wide / sizeof wide[0]);
            status = list_append(&config.module_search_paths, wide);
        }
        config.module_search_paths_set = 1;
    }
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

/* ---- the Python module _supercav_shim: hands the value buffer to the slave being constructed ------- */
typedef PyObject *(*ModuleCreateFn)(struct PyModuleDef *, int);
typedef PyObject *(*MemoryViewFromMemoryFn)(char *, Py_ssize_t, int);
typedef Py_ssize_t (*AsSsizeFn)(PyObject *);
typedef void (*RefFn)(PyObject *);
typedef int (*ParseTupleFn)(PyObject *, const char *, ...);
typedef PyObject *(*CallFunctionFn)(PyObject *, const char *, ...);
typedef PyObject *(*CallNoArgsFn)(PyObject *);
typedef int (*IsTrueFn)(PyObject *);
typedef void (*ErrClearFn)(void);
static MemoryViewFromMemoryFn memoryview_from_memory = NULL;
static AsSsizeFn as_ssize = NULL;
static RefFn incref = NULL, decref = NULL;
static ParseTupleFn parse_tuple = NULL;
static CallFunctionFn call_function = NULL;
static CallNoArgsFn call_no_args = NULL;
static IsTrueFn is_true = NULL;
static ErrClearFn err_clear = NULL;
static PyObject *py_none = NULL, *py_true = NULL, *py_false = NULL;

static PyObject *new_reference(PyObject *o)
{
    incref(o);
    return o;
}

/* attach(nbytes, step, refresh, check_state): a writable memoryview of the buffer of the instance being
 * constructed on this thread, which from then on calls step(t, h) for fmi2DoStep, refresh() before it answers
 * an fmi2Get* of outputs that may be stale, and check_state(payload) before a serialized state is decoded; or
 * None (no such instance, or a buffer of another size: the slave then keeps its own, and every call goes to
 * it through pythonfmu) */
static PyObject *shim_attach(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *nbytes, *step, *refresh, *check_state;
    if (!parse_tuple(args, "OOOO", &nbytes, &step, &refresh, &check_state)) return NULL;
    ShimComponent *s = attaching;
    Py_ssize_t n = as_ssize(nbytes);
    if (!s || !s->values || n != (Py_ssize_t)(BUFFER_SLOTS * sizeof(double))) return new_reference(py_none);
    if (s->py_step) decref(s->py_step);
    if (s->py_refresh) decref(s->py_refresh);
    if (s->py_check_state) decref(s->py_check_state);
    s->py_step = new_reference(step);
    s->py_refresh = new_reference(refresh);
    s->py_check_state = new_reference(check_state);
    s->attached = 1;
    return memoryview_from_memory((char *)s->values, n, PyBUF_WRITE);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...);

/* log(status, category, message): to the host's logger of the instance this thread calls directly; False
 * when there is none (the slave then queues the message for pythonfmu to pass on) */
static PyObject *shim_log(PyObject *self, PyObject *args)
{
    (void)self;
    int status;
    const char *category, *message;
    if (!parse_tuple(args, "iss", &status, &category, &message)) return NULL;
    ShimComponent *s = calling;
    if (!s) return new_reference(py_false);
    shim_logger(s, s->instance_name, (fmi2Status)status, category, "%s", message);
    return new_reference(py_true);
}

static PyMethodDef shim_methods[] = {
    {"attach", shim_attach, METH_VARARGS, "attach(nbytes, step, refresh, check_state): the value buffer of the "
                                          "FMU instance being constructed, or None."},
    {"log", shim_log, METH_VARARGS, "log(status, category, message): to the host's logger, if a call is direct."},
    {NULL, NULL, 0, NULL},
};
static struct PyModuleDef shim_module = {
    PyModuleDef_HEAD_INIT, "_supercav_shim", "The FMU's native shim: the instances' value buffers.", -1,
    shim_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__supercav_shim(void)
{
    ModuleCreateFn create = (ModuleCreateFn)dlsym(RTLD_DEFAULT, "PyModule_Create2");
    memoryview_from_memory = (MemoryViewFromMemoryFn)dlsym(RTLD_DEFAULT, "PyMemoryView_FromMemory");
    as_ssize = (AsSsizeFn)dlsym(RTLD_DEFAULT, "PyLong_AsSsize_t");
    incref = (RefFn)dlsym(RTLD_DEFAULT, "Py_IncRef");
    decref = (RefFn)dlsym(RTLD_DEFAULT, "Py_DecRef");
    parse_tuple = (ParseTupleFn)dlsym(RTLD_DEFAULT, "PyArg_ParseTuple");
    call_function = (CallFunctionFn)dlsym(RTLD_DEFAULT, "PyObject_CallFunction");
    call_no_args = (CallNoArgsFn)dlsym(RTLD_DEFAULT, "PyObject_CallNoArgs");
    is_true = (IsTrueFn)dlsym(RTLD_DEFAULT, "PyObject_IsTrue");
    err_clear = (ErrClearFn)dlsym(RTLD_DEFAULT, "PyErr_Clear");
    py_none = (PyObject *)dlsym(RTLD_DEFAULT, "_Py_NoneStruct");
    py_true = (PyObject *)dlsym(RTLD_DEFAULT, "_Py_TrueStruct");
    py_false = (PyObject *)dlsym(RTLD_DEFAULT, "_Py_FalseStruct");
    if (!create || !memoryview_from_memory || !as_ssize || !incref || !decref || !parse_tuple || !call_function ||
        !call_no_args || !is_true || !err_clear || !py_none || !py_true || !py_false)
        return NULL;
    return create(&shim_module, PYTHON_API_VERSION);
}

/* Each thread that calls into the slave gets a thread state that stays: pythonfmu takes the GIL with
 * PyGILState_Ensure on every call, which on a thread without a state creates one and deletes it again on
 * release.  A thread that holds the GIL already (a Python host calling without releasing it) is left alone. */
typedef int (*GILCheckFn)(void);
typedef PyGILState_STATE (*GILEnsureFn)(void);
typedef void (*GILReleaseFn)(PyGILState_STATE);
typedef PyThreadState *(*SaveThreadFn)(void);
static GILCheckFn gil_check = NULL;
static GILEnsureFn gil_ensure = NULL;
static GILReleaseFn gil_release = NULL;
static SaveThreadFn save_thread_fn = NULL;
static __thread int thread_state_kept = 0;

static void keep_thread_state(void)
{
    if (thread_state_kept || !gil_check || !gil_ensure || !save_thread_fn) return;
    thread_state_kept = 1;
    if (gil_check()) return;
    gil_ensure();     /* creates this thread's state (or takes the existing one) and the GIL */
    save_thread_fn(); /* releases the GIL; the state's use count stays above zero, so it is never deleted */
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
                gil_check = (GILCheckFn)dlsym(RTLD_DEFAULT, "PyGILState_Check");
                gil_ensure = (GILEnsureFn)dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
                gil_release = (GILReleaseFn)dlsym(RTLD_DEFAULT, "PyGILState_Release");
                save_thread_fn = (SaveThreadFn)dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
                load_variables();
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
    (void)instance; /* the name the host gave this instance (a reused one keeps pythonfmu's first name) */
    s->host.logger(s->host.componentEnvironment, s->instance_name, status, category ? category : "", escaped);
}

static fmi2Status checked(ShimComponent *s, fmi2Status status)
{
    if (s->error_logged && status < fmi2Error) status = fmi2Error;
    return status;
}

#define FORWARD(c, call)                                   \
    do {                                                   \
        if (!(c)) return fmi2Error;                        \
        keep_thread_state();                               \
        S(c)->error_logged = 0;                            \
        fmi2Status st_ = call;                             \
        return checked(S(c), st_);                         \
    } while (0)

/* ---- the instances: the runtime's functions for the function tables (shim.h) -------------------------------- */
/* a call of a capability modelDescription.xml says the FMU does not have */
fmi2Status shim_unsupported(void *c, const char *function)
{
    if (!c) return fmi2Error;
    shim_error(S(c), "%s is not supported by this FMU (see its modelDescription.xml capabilities)", function);
    return fmi2Error;
}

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

static void free_categories(ShimComponent *s)
{
    for (size_t i = 0; i < s->n_categories; ++i) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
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
   runtime loads the interpreter and pythonfmu's library on the first */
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

/* ---- fmi2Get* and fmi2Set* from the value buffer ---------------------------------------------------------- */
static void shim_error(ShimComponent *s, const char *fmt, ...)
{
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    shim_logger(s, s->instance_name, fmi2Error, "logStatusError", "%s", text);
}

/* call the slave's step(t, h) or refresh() directly, with the GIL; 1 if it returned true */
/* The Python gate: one flag per process, shared by every FMU's shim through the sys module (set up under the
 * GIL, so once), that a thread takes before it asks for the GIL for a direct call and drops after.  A host
 * that steps FMUs from several worker threads (libcosim, Ecos) otherwise has them queue on the GIL itself,
 * where a waiting thread sleeps and is woken by the one that drops it: on two cores that costs tens of
 * microseconds a step, more than the calls.  Spinning on the gate instead, the next thread finds the GIL free.
 * The gate only orders the threads that use it; the GIL is still what makes the calls safe, and a thread that
 * already holds the GIL never waits on the gate (it could be the one the gate's holder waits for). */
typedef PyObject *(*SysGetFn)(const char *);
typedef int (*SysSetFn)(const char *, PyObject *);
typedef PyObject *(*CapsuleNewFn)(void *, const char *, void *);
typedef void *(*CapsuleGetFn)(PyObject *, const char *);
static volatile int *python_gate = NULL;
#define GATE_CAPSULE "supercav_cosim.python_gate"

static void find_python_gate(void)
{   /* with the GIL held */
    SysGetFn sys_get = (SysGetFn)dlsym(RTLD_DEFAULT, "PySys_GetObject");
    SysSetFn sys_set = (SysSetFn)dlsym(RTLD_DEFAULT, "PySys_SetObject");
    CapsuleNewFn capsule_new = (CapsuleNewFn)dlsym(RTLD_DEFAULT, "PyCapsule_New");
    CapsuleGetFn capsule_get = (CapsuleGetFn)dlsym(RTLD_DEFAULT, "PyCapsule_GetPointer");
    if (!sys_get || !sys_set || !capsule_new || !capsule_get) return;
    PyObject *capsule = sys_get("_supercav_python_gate"); /* borrowed */
    if (capsule) {
        python_gate = (volatile int *)capsule_get(capsule, GATE_CAPSULE);
        if (!python_gate) err_clear();
        return;
    }
    int *gate = (int *)calloc(1, sizeof(int)); /* lives as long as the process */
    capsule = gate ? capsule_new(gate, GATE_CAPSULE, NULL) : NULL;
    if (capsule && sys_set("_supercav_python_gate", capsule) == 0) python_gate = gate;
    if (capsule) decref(capsule);
    if (!python_gate) err_clear();
}

static int enter_python_gate(void)
{
    if (!python_gate || gil_check()) return 0;
    for (unsigned spins = 0; !__sync_bool_compare_and_swap(python_gate, 0, 1); ++spins) {
        if (spins > 4000) sched_yield(); /* the holder was descheduled: let it run */
        else __builtin_ia32_pause();
    }
    return 1;
}

static void leave_python_gate(int entered)
{
    if (entered) __sync_lock_release(python_gate);
}

/* a call of a slave method made directly (not through pythonfmu): with (t, h) and its truth returned
   (CALL_TIMED), with no arguments and 1 returned (CALL_NO_ARGS), or with a read-only memoryview of `n` bytes at
   `bytes` and its truth returned (CALL_BYTES); 0 with the error logged when the slave raised */
enum { CALL_TIMED, CALL_NO_ARGS, CALL_BYTES };

static int call_slave_with(ShimComponent *s, PyObject *fn, int kind, double t, double h, const void *bytes,
                           size_t n)
{
    keep_thread_state();
    const int gated = enter_python_gate();
    PyGILState_STATE gil = gil_ensure();
    if (!python_gate) find_python_gate();
    ShimComponent *outer = calling;
    calling = s;
    PyObject *r = NULL;
    if (kind == CALL_TIMED) r = call_function(fn, "dd", t, h);
    else if (kind == CALL_NO_ARGS) r = call_no_args(fn);
    else {
        PyObject *view = memoryview_from_memory((char *)bytes, (Py_ssize_t)n, PyBUF_READ);
        if (view) {
            r = call_function(fn, "(O)", view);
            decref(view);
        }
    }
    calling = outer;
    int ok = 0;
    if (r) {
        ok = kind == CALL_NO_ARGS ? 1 : is_true(r) > 0;
        decref(r);
    } else {
        err_clear();
        shim_error(s, "the slave raised an exception (it must report errors, not raise them)");
    }
    gil_release(gil);
    leave_python_gate(gated);
    return ok;
}

static int call_slave(ShimComponent *s, PyObject *fn, int with_time, double t, double h)
{
    return call_slave_with(s, fn, with_time ? CALL_TIMED : CALL_NO_ARGS, t, h, NULL, 0);
}

static void release_slave_methods(ShimComponent *s)
{
    if (!s->py_step && !s->py_refresh && !s->py_check_state) return;
    PyGILState_STATE gil = gil_ensure();
    if (s->py_step) decref(s->py_step);
    if (s->py_refresh) decref(s->py_refresh);
    if (s->py_check_state) decref(s->py_check_state);
    s->py_step = s->py_refresh = s->py_check_state = NULL;
    gil_release(gil);
}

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

#define FAST(c) ((c) && S(c)->attached && S(c)->values)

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

/* ---- serialized FMU states: untrusted input ------------------------------------------------------------
 * fmi2SerializeFMUstate writes a header before the slave's bytes; fmi2DeSerializeFMUstate checks it whole
 * before anything is decoded, so that bytes from elsewhere (a file, another process, another FMU or build)
 * are refused with fmi2Error and a message naming what is wrong, never fmi2Fatal.  Layout, little-endian:
 *   0  16 bytes  STATE_MAGIC
 *  16  u32       STATE_FORMAT (the layout of header and payload)
 *  20  u32       0 (reserved)
 *  24  u64       payload length n
 *  32  u64       FNV-1a 64-bit checksum of the payload
 *  40  64 bytes  the FMU's GUID, NUL-padded
 * 104  n bytes   the payload: the slave's state as JSON text (fmi/slave.py), at most STATE_MAX_PAYLOAD bytes
 *                and nested at most STATE_MAX_DEPTH deep, both checked here before the slave decodes it. */
#define STATE_MAGIC "supercav-state\n\0"
#define STATE_FORMAT 1u
#define STATE_GUID_BYTES 64
#define STATE_HEADER_BYTES (16 + 4 + 4 + 8 + 8 + STATE_GUID_BYTES)
#define STATE_MAX_PAYLOAD ((size_t)1 << 20)
#define STATE_MAX_DEPTH 8

static uint64_t fnv1a64(const unsigned char *p, size_t n)
{
    uint64_t h = 14695981039346656037ull;
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

static void put_le(unsigned char *p, uint64_t v, int n)
{
    for (int i = 0; i < n; ++i) p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_le(const unsigned char *p, int n)
{
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= (uint64_t)p[i] << (8 * i);
    return v;
}

/* the deepest nesting of [ and { in JSON text, outside strings; -1 for brackets that do not match */
static int json_depth(const unsigned char *p, size_t n)
{
    int depth = 0, deepest = 0, in_string = 0;
    for (size_t i = 0; i < n; ++i) {
        const unsigned char c = p[i];
        if (in_string) {
            if (c == '\\') ++i;
            else if (c == '"') in_string = 0;
        } else if (c == '"') in_string = 1;
        else if (c == '[' || c == '{') {
            if (++depth > deepest) deepest = depth;
            if (deepest > STATE_MAX_DEPTH) return deepest;
        } else if (c == ']' || c == '}') {
            if (--depth < 0) return -1;
        }
    }
    return depth == 0 && !in_string ? deepest : -1;
}

/* 1 when the serialized state `b` of `size` bytes must be refused, with the reason logged */
static int state_bytes_refused(ShimComponent *s, const char *fn, const unsigned char *b, size_t size)
{
    if (!b || size < STATE_HEADER_BYTES) {
        shim_error(s, "%s: %zu bytes, shorter than the %d-byte header of a serialized state", fn, b ? size : 0,
                   STATE_HEADER_BYTES);
        return 1;
    }
    if (memcmp(b, STATE_MAGIC, 16) != 0) {
        shim_error(s, "%s: not a serialized state of this FMU (its header is missing)", fn);
        return 1;
    }
    const uint64_t format = get_le(b + 16, 4), n = get_le(b + 24, 8);
    if (format != STATE_FORMAT) {
        shim_error(s, "%s: the state is in format %llu; this FMU reads format %u", fn, (unsigned long long)format,
                   STATE_FORMAT);
        return 1;
    }
    if (n != size - STATE_HEADER_BYTES) {
        shim_error(s, "%s: the header gives %llu bytes of state but %zu follow it (truncated or padded)", fn,
                   (unsigned long long)n, size - STATE_HEADER_BYTES);
        return 1;
    }
    if (n > STATE_MAX_PAYLOAD) {
        shim_error(s, "%s: %llu bytes of state, more than the %zu a state of this FMU can have", fn,
                   (unsigned long long)n, STATE_MAX_PAYLOAD);
        return 1;
    }
    char guid[STATE_GUID_BYTES + 1];
    memcpy(guid, b + 40, STATE_GUID_BYTES);
    guid[STATE_GUID_BYTES] = '\0';
    for (char *g = guid; *g; ++g)
        if (*g < 32 || *g > 126) *g = '?';   /* printable in the message */
    if (strncmp(guid, s->guid, STATE_GUID_BYTES) != 0) {
        shim_error(s, "%s: the state is of another FMU or build (GUID %s; this FMU's is %s)", fn, guid, s->guid);
        return 1;
    }
    if (fnv1a64(b + STATE_HEADER_BYTES, n) != get_le(b + 32, 8)) {
        shim_error(s, "%s: the state's checksum does not match its bytes (corrupted)", fn);
        return 1;
    }
    const int depth = json_depth(b + STATE_HEADER_BYTES, n);
    if (depth < 0 || depth > STATE_MAX_DEPTH) {
        shim_error(s, depth < 0 ? "%s: the state's brackets do not match" : "%s: the state is nested deeper than %d",
                   fn, STATE_MAX_DEPTH);
        return 1;
    }
    return 0;
}

/* FMU states are handles into pythonfmu, which trusts them: a NULL, freed or foreign handle handed back by a
   host made it raise (fmi2Fatal) or read freed memory (found by tests/fuzz/fmi_fuzz.c).  The shim keeps the
   handles each instance gave out and not yet freed, and refuses any other. */
static int remember_state(ShimComponent *s, fmi2FMUstate state)
{
    if (s->n_states == s->cap_states) {
        const size_t cap = s->cap_states ? 2 * s->cap_states : 8;
        fmi2FMUstate *grown = (fmi2FMUstate *)realloc(s->states, cap * sizeof *grown);
        if (!grown) return 0;
        s->states = grown, s->cap_states = cap;
    }
    s->states[s->n_states++] = state;
    return 1;
}

/* the index of a live state of s, or -1 with the refusal logged */
static long live_state(ShimComponent *s, const char *function, fmi2FMUstate state)
{
    for (size_t i = 0; state && i < s->n_states; ++i)
        if (s->states[i] == state) return (long)i;
    shim_error(s, "%s: %s", function, state ? "not an FMU state of this instance (freed, or another instance's)"
                                            : "the FMU state is NULL");
    return -1;
}

/* a state just made by pythonfmu (fmi2GetFMUstate, fmi2DeSerializeFMUstate): remembered, or freed again */
static fmi2Status new_state(ShimComponent *s, fmi2Status st, fmi2FMUstate *state)
{
    if (st > fmi2Warning || !*state) return st;
    if (remember_state(s, *state)) return st;
    real_fmi2FreeFMUstate(s->inner, state);
    *state = NULL;
    shim_error(s, "out of memory for the FMU state");
    return fmi2Error;
}

fmi2Status shim_get_fmu_state(void *c, const char *function, fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (!state) {
        shim_error(s, "%s: state is NULL", function);
        return fmi2Error;
    }
    /* FMI 2.0 lets a host pass a state back to be updated in place; pythonfmu always makes a new one */
    if (*state) {
        const long i = live_state(s, function, *state);
        if (i < 0) return fmi2Error;
        real_fmi2FreeFMUstate(s->inner, state);
        s->states[i] = s->states[--s->n_states];
        *state = NULL;
    }
    return new_state(s, checked(s, real_fmi2GetFMUstate(s->inner, state)), state);
}
fmi2Status shim_set_fmu_state(void *c, const char *function, fmi2FMUstate state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    /* the slave restores the buffer, mode included; without a buffer the state is taken as step complete */
    fmi2Status st = checked(s, real_fmi2SetFMUstate(s->inner, state));
    if (st <= fmi2Warning && !(s->values && s->attached)) set_state(s, STATE_STEP_COMPLETE);
    return st;
}
fmi2Status shim_free_fmu_state(void *c, const char *function, fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (!state || !*state) return fmi2OK; /* nothing to free */
    const long i = live_state(s, function, *state);
    if (i < 0) return fmi2Error;
    s->states[i] = s->states[--s->n_states];
    return checked(s, real_fmi2FreeFMUstate(s->inner, state));
}
fmi2Status shim_serialized_fmu_state_size(void *c, const char *function, fmi2FMUstate state, size_t *size)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    size_t inner = 0;
    if (!size) {
        shim_error(s, "%s: size is NULL", function);
        return fmi2Error;
    }
    const fmi2Status st = checked(s, real_fmi2SerializedFMUstateSize(s->inner, state, &inner));
    if (st <= fmi2Warning) *size = STATE_HEADER_BYTES + inner;
    return st;
}
fmi2Status shim_serialize_fmu_state(void *c, const char *function, fmi2FMUstate state, fmi2Byte bytes[],
                                    size_t size)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    size_t inner = 0;
    fmi2Status st = checked(s, real_fmi2SerializedFMUstateSize(s->inner, state, &inner));
    if (st > fmi2Warning) return st;
    if (!bytes || size < STATE_HEADER_BYTES + inner) {
        shim_error(s, "%s: %zu bytes given; the state needs %zu (the serialized state's size)", function,
                   bytes ? size : 0, STATE_HEADER_BYTES + inner);
        return fmi2Error;
    }
    unsigned char *h = (unsigned char *)bytes;
    st = checked(s, real_fmi2SerializeFMUstate(s->inner, state, bytes + STATE_HEADER_BYTES, inner));
    if (st > fmi2Warning) return st;
    memcpy(h, STATE_MAGIC, 16);
    put_le(h + 16, STATE_FORMAT, 4);
    put_le(h + 20, 0, 4);
    put_le(h + 24, inner, 8);
    put_le(h + 32, fnv1a64(h + STATE_HEADER_BYTES, inner), 8);
    memset(h + 40, 0, STATE_GUID_BYTES);
    memcpy(h + 40, s->guid, strnlen(s->guid, STATE_GUID_BYTES));
    return st;
}
fmi2Status shim_deserialize_fmu_state(void *c, const char *function, const fmi2Byte bytes[], size_t size,
                                      fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    const unsigned char *b = (const unsigned char *)bytes;
    if (!state) {
        shim_error(s, "%s: state is NULL", function);
        return fmi2Error;
    }
    if (state_bytes_refused(s, function, b, size)) return fmi2Error;
    /* the slave checks the content (fmi/slave.py check_state_bytes) before pythonfmu decodes it, which would
       raise through its export layer on anything it cannot decode (fmi2Fatal) */
    if (s->py_check_state &&
        !call_slave_with(s, s->py_check_state, CALL_BYTES, 0.0, 0.0, b + STATE_HEADER_BYTES, size - STATE_HEADER_BYTES))
        return fmi2Error;
    *state = NULL;
    return new_state(s, checked(s, real_fmi2DeSerializeFMUstate(s->inner, bytes + STATE_HEADER_BYTES,
                                                                size - STATE_HEADER_BYTES, state)), state);
}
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
size_t shim_variable_count(void) { return n_variables; }
double shim_time(void *c) { return FAST(c) ? TIME_SLOT(S(c)) : 0.0; }

double shim_next_event(void *c, double after, double until)
{
    double next = INFINITY;
    if (!FAST(c)) return next;
    const double *values = S(c)->values;
    for (size_t i = 0; i < n_variables; ++i) {
        const Variable *v = &variables[i];
        if (v->event_of < 0 || values[v->event_of] == 0.0) continue;
        const double te = values[i];
        if (te > after && te <= until && te < next) next = te;
    }
    return next;
}
