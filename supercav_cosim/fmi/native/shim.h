/*
 * supercav-cosim's native shim: the FMU's binary, in front of pythonfmu's export library, with one function
 * table linked to it: fmi2_functions.c for an FMI 2.0 FMU, fmi3_functions.c (with fmi3_values.c and
 * fmi3_unsupported.c) for an FMI 3.0 one (as the Reference-FMUs keep each version's functions and state machine in
 * files of their own).  The tables call the functions of this header, which are hidden: the binary exports the
 * table's FMI functions and the shim's Python module.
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
 * Compiled by the build (supercav_cosim/fmi/packaging.py) against the building interpreter's Python.h; the interpreter to load is
 * read from resources/python.cfg (lines "libpython=..." and "home=..."), overridable with the environment
 * variables SUPERCAV_FMU_LIBPYTHON and SUPERCAV_FMU_PYTHONHOME.
 *
 * The shim's files, one per job (what they share: shim_internal.h):
 *   shim_interpreter.c     1, 2: resources/python.cfg, a libpython in the process, the interpreter initialised
 *   shim_export_library.c  3: pythonfmu's export library loaded, once per process; its entry points (real_fmi2*)
 *   shim_logging.c         4: the host's logger wrapped; the debug logging and its categories
 *   shim_variables.c       resources/variables.tsv: the variables' types, causalities, bounds, names, fault events
 *   shim_python.c          5, 6: the Python module _supercav_shim, the direct calls of the slave, the GIL and the
 *                          threads' states
 *   shim_instances.c       instantiate and free: the resource location, the GUID, the pool of freed instances
 *   shim_lifecycle.c       the states and the calls that change them, the step, FMI 2.0's status queries
 *   shim_values.c          5: fmi2Get* and fmi2Set* from the value buffer
 *   shim_states.c          FMU states: the live-handle registry and the serialized-state header
 *
 * This header is the shim as the two function tables see it.  A table checks that a call is legal in its own
 * state machine, then calls the shim, which does the work and names `function` (the table's name of the
 * call) in what it logs.  Nothing here is exported from the binary.
 *
 * The shim's instance (void *) is created with the host's FMI 2.0-style callbacks: the FMI 3.0 table gives it
 * a logger that passes the messages on to its host's log callback.  Statuses are fmi2Status values, which are
 * FMI 3.0's too (OK, Warning, Discard, Error, Fatal).
 */
#ifndef SUPERCAV_SHIM_H
#define SUPERCAV_SHIM_H

#include <stddef.h>

#include "fmi2FunctionTypes.h"

#define SHIM_INTERNAL __attribute__((visibility("hidden")))

/* the model's life-cycle states (fmi/slave.py MODES): FMI 2.0's, onto which the FMI 3.0 table maps its own */
enum { SHIM_INSTANTIATED, SHIM_INITIALIZATION, SHIM_STEP_COMPLETE, SHIM_ERROR, SHIM_TERMINATED, SHIM_STEP_FAILED };
#define SHIM_IN(state) (1 << (state))
#define SHIM_IN_ANY (SHIM_IN(SHIM_INSTANTIATED) | SHIM_IN(SHIM_INITIALIZATION) | SHIM_IN(SHIM_STEP_COMPLETE) |   \
                     SHIM_IN(SHIM_ERROR) | SHIM_IN(SHIM_TERMINATED) | SHIM_IN(SHIM_STEP_FAILED))

/* ---- instances and their life cycle ---- */
/* resourceLocation: a "file:" URI (FMI 2.0's, percent-decoded here) or a plain path (FMI 3.0's resourcePath) */
SHIM_INTERNAL void *shim_instantiate(fmi2String instanceName, fmi2String guid, fmi2String resourceLocation,
                                     const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn);
SHIM_INTERNAL void shim_free_instance(void *c);
SHIM_INTERNAL fmi2Status shim_set_debug_logging(void *c, fmi2Boolean loggingOn, size_t nCategories,
                                                const fmi2String categories[]);
SHIM_INTERNAL fmi2Status shim_setup_experiment(void *c, const char *function, fmi2Boolean toleranceDefined,
                                               fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                                               fmi2Real stopTime);
SHIM_INTERNAL fmi2Status shim_enter_initialization_mode(void *c);
SHIM_INTERNAL fmi2Status shim_exit_initialization_mode(void *c);
SHIM_INTERNAL fmi2Status shim_terminate(void *c);
SHIM_INTERNAL fmi2Status shim_reset(void *c);
SHIM_INTERNAL fmi2Status shim_do_step(void *c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint);

/* the instance's state (SHIM_*) */
SHIM_INTERNAL int shim_state(void *c);
/* 1 when the state is in `states` (SHIM_IN_* bits); otherwise 0, with "<function> is not allowed in state ..."
   logged.  Either way the instance's "an error was logged" flag is reset for the call. */
SHIM_INTERNAL int shim_legal(void *c, const char *function, int states);
/* fmi2Error, with "<function> is not supported by this FMU" logged */
SHIM_INTERNAL fmi2Status shim_unsupported(void *c, const char *function);

/* ---- values: from the C-side cache, with the slave's checks ---- */
SHIM_INTERNAL fmi2Status shim_set_real(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Real value[]);
SHIM_INTERNAL fmi2Status shim_set_integer(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                          const fmi2Integer value[]);
SHIM_INTERNAL fmi2Status shim_set_boolean(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                          const fmi2Boolean value[]);
SHIM_INTERNAL fmi2Status shim_get_real(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                       fmi2Real value[]);
SHIM_INTERNAL fmi2Status shim_get_integer(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                          fmi2Integer value[]);
SHIM_INTERNAL fmi2Status shim_get_boolean(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                          fmi2Boolean value[]);
/* a call of String values: the FMUs have none (fmi2OK for no value reference) */
SHIM_INTERNAL fmi2Status shim_no_strings(void *c, const char *function, const fmi2ValueReference vr[], size_t nvr);
/* the number of variables, value references 0 .. n-1 (the FMI 3.0 independent variable "time" is n) */
SHIM_INTERNAL size_t shim_variable_count(void);
/* the slave's time, s (its value buffer's time slot) */
SHIM_INTERNAL double shim_time(void *c);
/* the earliest time within (after, until] at which one of the block's enabled fault windows begins or ends
   (the variables table's event column), or +inf */
SHIM_INTERNAL double shim_next_event(void *c, double after, double until);

/* ---- FMU states: the live-handle registry and the serialized-state header ---- */
SHIM_INTERNAL fmi2Status shim_get_fmu_state(void *c, const char *function, fmi2FMUstate *state);
SHIM_INTERNAL fmi2Status shim_set_fmu_state(void *c, const char *function, fmi2FMUstate state);
SHIM_INTERNAL fmi2Status shim_free_fmu_state(void *c, const char *function, fmi2FMUstate *state);
SHIM_INTERNAL fmi2Status shim_serialized_fmu_state_size(void *c, const char *function, fmi2FMUstate state,
                                                        size_t *size);
SHIM_INTERNAL fmi2Status shim_serialize_fmu_state(void *c, const char *function, fmi2FMUstate state,
                                                  fmi2Byte bytes[], size_t size);
SHIM_INTERNAL fmi2Status shim_deserialize_fmu_state(void *c, const char *function, const fmi2Byte bytes[],
                                                    size_t size, fmi2FMUstate *state);

/* ---- FMI 2.0's status queries (pythonfmu answers them) ---- */
SHIM_INTERNAL fmi2Status shim_get_status(void *c, const fmi2StatusKind s, fmi2Status *value);
SHIM_INTERNAL fmi2Status shim_get_real_status(void *c, const fmi2StatusKind s, fmi2Real *value);
SHIM_INTERNAL fmi2Status shim_get_integer_status(void *c, const fmi2StatusKind s, fmi2Integer *value);
SHIM_INTERNAL fmi2Status shim_get_boolean_status(void *c, const fmi2StatusKind s, fmi2Boolean *value);
SHIM_INTERNAL fmi2Status shim_get_string_status(void *c, const fmi2StatusKind s, fmi2String *value);

#endif
