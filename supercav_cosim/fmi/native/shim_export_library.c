/*
 * pythonfmu's export library, SHIM_REAL_LIBRARY (<id>-pythonfmu.so beside this binary): loaded once per process,
 * by the first instantiation and after the interpreter (shim_interpreter.c), with its FMI 2.0 entry points
 * resolved into real_fmi2* (shim_internal.h), through which the shim forwards to it what is not done here
 * (point 3 of shim.h).  Loading also resolves Python's GIL functions (shim_python.c) and reads the variables
 * table (shim_variables.c).  load_lock guards it (and the instance pool, shim_instances.c); load_error keeps
 * why it failed, for every later instantiation to say.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

#ifndef SHIM_REAL_LIBRARY
#error "SHIM_REAL_LIBRARY (file name of the export library beside this one) must be defined"
#endif

/* ---- the real library's entry points ------------------------------------------------------------- */
#define DECLARE_POINTER(name) name##TYPE *real_##name = NULL;
FMI2_FUNCTIONS(DECLARE_POINTER)

static void (*real_finalize)(void) = NULL;
pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded = 0;
char load_error[8192] = "";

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

int load_real_library(void)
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
