/*
 * The shim's private declarations: what one of its files (shim_*.c) uses of another, and nothing the function
 * tables call (that is shim.h).  Everything here is SHIM_INTERNAL, hidden, as shim.h's functions are: the binary
 * exports only the table's FMI functions and the Python module's init (PyInit__supercav_shim, shim_python.c).
 * A variable shared here is defined once, in the file named with it.
 *
 * Each shim_*.c starts with "#define _GNU_SOURCE" and "#include <Python.h>" (Python.h before any system
 * header), then includes this header.
 */
#ifndef SUPERCAV_SHIM_INTERNAL_H
#define SUPERCAV_SHIM_INTERNAL_H

#include <Python.h>

#include <pthread.h>
#include <stddef.h>

#include "fmi2Functions.h"
#include "shim.h"

/* ---- pythonfmu's export library: its entry points, real_fmi2* (shim_export_library.c) ---------------------- */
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
#define DECLARE_EXTERN_POINTER(name) SHIM_INTERNAL extern name##TYPE *real_##name;
FMI2_FUNCTIONS(DECLARE_EXTERN_POINTER)

/* the loading of the interpreter and the export library, once per process; the instance pool's lock too */
SHIM_INTERNAL extern pthread_mutex_t load_lock;
/* why the loading failed ("" while it has not), given to every later instantiation */
SHIM_INTERNAL extern char load_error[8192];
/* the interpreter and the export library loaded (done by the first instantiation): 1, or 0 with load_error */
SHIM_INTERNAL int load_real_library(void);

/* ---- the interpreter (shim_interpreter.c) -------------------------------------------------------------- */
/* the folder of this binary (the FMU's binaries/<platform>) */
SHIM_INTERNAL void own_directory(char *out, size_t n);
/* a libpython in the process and the interpreter initialised, the GIL released: 1, or 0 with load_error */
SHIM_INTERNAL int ensure_python(void);

/* ---- the variables (resources/variables.tsv: shim_variables.c) ------------------------------------------ */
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

SHIM_INTERNAL extern Variable *variables;
SHIM_INTERNAL extern size_t n_variables;
SHIM_INTERNAL extern int block_sampled;     /* the block holds its outputs over a step */
SHIM_INTERNAL extern char built_guid[128];  /* the FMU's GUID (FMI 3.0: instantiation token); "" = not checked */
SHIM_INTERNAL void load_variables(void);

/* ---- the instance and its value buffer ------------------------------------------------------------------ */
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

/* the slave holds the buffer: a call is answered from it, without pythonfmu */
#define FAST(c) ((c) && S(c)->attached && S(c)->values)

/* ---- the model's life-cycle states --------------------------------------------------------------------------
 * The states (shim.h SHIM_*), with the codes the slave keeps in the buffer's mode slot (fmi/slave.py MODES): those
 * of FMI 2.0 co-simulation, onto which fmi3_functions.c maps FMI 3.0's.  "error" is the state after the model
 * itself failed (inconsistent parameters, a failed step); "step failed" the state after a step the model could
 * not complete and after which it wants the simulation to end (a vehicle outside the model's envelope: fmi2DoStep
 * returns fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) says so, fmi2GetRealStatus(fmi2LastSuccessfulTime)
 * says when).  Which call is
 * legal in which state is each function table's (fmi2_functions.c, fmi3_functions.c): the shim's functions
 * (shim_*) are called only where they are legal.  A call refused for its arguments (a NaN input, a step at the
 * wrong time) returns fmi2Error and leaves the state. */
enum { STATE_INSTANTIATED = SHIM_INSTANTIATED, STATE_INITIALIZATION = SHIM_INITIALIZATION,
       STATE_STEP_COMPLETE = SHIM_STEP_COMPLETE, STATE_ERROR = SHIM_ERROR, STATE_TERMINATED = SHIM_TERMINATED,
       STATE_STEP_FAILED = SHIM_STEP_FAILED, N_STATES };
/* the state, kept in the buffer's mode slot once the slave holds the buffer (shim_lifecycle.c) */
SHIM_INTERNAL void set_state(ShimComponent *s, int st);

/* the start of a shim function: a call of an instance, no error logged yet */
#define BEGIN(c)                                                       \
    do {                                                               \
        if (!(c)) return fmi2Error;                                    \
        S(c)->error_logged = 0;                                        \
    } while (0)

/* ---- logging (shim_logging.c) ------------------------------------------------------------------------- */
/* the logger the slave is given: formats, filters by the debug logging's categories, passes on to the host */
SHIM_INTERNAL void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                               fmi2String category, fmi2String message, ...);
/* an error of the call, to the host's logger (category logStatusError) */
SHIM_INTERNAL void shim_error(ShimComponent *s, const char *fmt, ...);
/* a status, fmi2Error when an error was logged during the call */
SHIM_INTERNAL fmi2Status checked(ShimComponent *s, fmi2Status status);
SHIM_INTERNAL void free_categories(ShimComponent *s);

/* a call forwarded to pythonfmu, its status checked */
#define FORWARD(c, call)                                   \
    do {                                                   \
        if (!(c)) return fmi2Error;                        \
        keep_thread_state();                               \
        S(c)->error_logged = 0;                            \
        fmi2Status st_ = call;                             \
        return checked(S(c), st_);                         \
    } while (0)

/* ---- the Python side: the module, the GIL, direct calls of the slave (shim_python.c) ------------------ */
/* the instance whose Python slave is being constructed on this thread (fmi2Instantiate, fmi2Reset) */
SHIM_INTERNAL extern __thread ShimComponent *attaching;

/* a thread state for this thread that outlives the call (a thread holding the GIL is left alone) */
SHIM_INTERNAL void keep_thread_state(void);
/* Python's GIL functions, resolved when the export library is loaded (shim_export_library.c) */
typedef int (*GILCheckFn)(void);
typedef PyGILState_STATE (*GILEnsureFn)(void);
typedef void (*GILReleaseFn)(PyGILState_STATE);
typedef PyThreadState *(*SaveThreadFn)(void);
SHIM_INTERNAL extern GILCheckFn gil_check;
SHIM_INTERNAL extern GILEnsureFn gil_ensure;
SHIM_INTERNAL extern GILReleaseFn gil_release;
SHIM_INTERNAL extern SaveThreadFn save_thread_fn;

/* a call of a slave method made directly (not through pythonfmu): with (t, h) and its truth returned
   (CALL_TIMED), with no arguments and 1 returned (CALL_NO_ARGS), or with a read-only memoryview of `n` bytes at
   `bytes` and its truth returned (CALL_BYTES); 0 with the error logged when the slave raised */
enum { CALL_TIMED, CALL_NO_ARGS, CALL_BYTES };
SHIM_INTERNAL int call_slave_with(ShimComponent *s, PyObject *fn, int kind, double t, double h, const void *bytes,
                                  size_t n);
/* call the slave's step(t, h) (with_time) or refresh() directly, with the GIL; 1 if it returned true */
SHIM_INTERNAL int call_slave(ShimComponent *s, PyObject *fn, int with_time, double t, double h);
/* the slave's methods the instance holds, released (under the GIL) */
SHIM_INTERNAL void release_slave_methods(ShimComponent *s);

#endif
