/*
 * The FMU runtime (fmu_shim.c: the interpreter loader, the Python bridge, the C-side value cache and the
 * serialized-state header), as the two function tables see it: fmi2_functions.c (FMI 2.0) and fmi3_functions.c
 * (FMI 3.0), each linked with the runtime into an FMU's binary.  A table checks that a call is legal in its own
 * state machine, then calls the runtime, which does the work and names `function` (the table's name of the
 * call) in what it logs.  Nothing here is exported from the binary.
 *
 * The runtime's instance (void *) is created with the host's FMI 2.0-style callbacks: the FMI 3.0 table gives it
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
