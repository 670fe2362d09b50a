/*
 * The Python side of the shim:
 *   - this library's Python module _supercav_shim (PyInit__supercav_shim, exported): the slave, while it is
 *     constructed, takes its instance's value buffer from it as a memoryview (point 5 of shim.h) with attach, and
 *     hands it the methods the shim then calls directly; log passes the slave's messages straight to the host's
 *     logger during such a call;
 *   - those direct calls of the slave (fmi2DoStep, the refresh of outputs that may be stale, the check of a
 *     serialized state), with the GIL, and the process's Python gate in front of it;
 *   - point 6 of shim.h: each host thread that calls into Python gets a thread state of its own that outlives
 *     the call, so a worker thread (libcosim, Ecos) pays for taking the GIL, not for creating and destroying a
 *     thread state.
 * Python's functions are found with dlsym in the process's libpython (shim_interpreter.c).
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <sched.h>
#include <stdlib.h>

#include "shim_internal.h"

/* the instance whose Python slave is being constructed on this thread (fmi2Instantiate, fmi2Reset) */
__thread ShimComponent *attaching = NULL;

/* the instance whose slave this thread calls directly (fmi2DoStep, a refresh of the outputs): its messages go
   straight to the host's logger */
static __thread ShimComponent *calling = NULL;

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
GILCheckFn gil_check = NULL;
GILEnsureFn gil_ensure = NULL;
GILReleaseFn gil_release = NULL;
SaveThreadFn save_thread_fn = NULL;
static __thread int thread_state_kept = 0;

void keep_thread_state(void)
{
    if (thread_state_kept || !gil_check || !gil_ensure || !save_thread_fn) return;
    thread_state_kept = 1;
    if (gil_check()) return;
    gil_ensure();     /* creates this thread's state (or takes the existing one) and the GIL */
    save_thread_fn(); /* releases the GIL; the state's use count stays above zero, so it is never deleted */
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


int call_slave_with(ShimComponent *s, PyObject *fn, int kind, double t, double h, const void *bytes,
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

int call_slave(ShimComponent *s, PyObject *fn, int with_time, double t, double h)
{
    return call_slave_with(s, fn, with_time ? CALL_TIMED : CALL_NO_ARGS, t, h, NULL, 0);
}

void release_slave_methods(ShimComponent *s)
{
    if (!s->py_step && !s->py_refresh && !s->py_check_state) return;
    PyGILState_STATE gil = gil_ensure();
    if (s->py_step) decref(s->py_step);
    if (s->py_refresh) decref(s->py_refresh);
    if (s->py_check_state) decref(s->py_check_state);
    s->py_step = s->py_refresh = s->py_check_state = NULL;
    gil_release(gil);
}
