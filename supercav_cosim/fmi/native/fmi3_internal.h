/*
 * The FMI 3.0 function table's private declarations, shared by its files: fmi3_functions.c (the states, the
 * log callback, instantiation, the life cycle, the FMU state and the step), fmi3_values.c (the values of the
 * FMUs' variables) and fmi3_unsupported.c (the calls of what this FMU does not have).  Hidden (SHIM_INTERNAL,
 * shim.h): the binary exports only the table's fmi3* functions.
 */
#ifndef SUPERCAV_FMI3_INTERNAL_H
#define SUPERCAV_FMI3_INTERNAL_H

#include "fmi3Functions.h"
#include "shim.h"

/* ---- the states -------------------------------------------------------------------------------------- */
enum { F3_INSTANTIATED, F3_INITIALIZATION, F3_EVENT, F3_STEP, F3_TERMINATED, F3_ERROR, F3_N_STATES };
#define Instantiated (1 << F3_INSTANTIATED)
#define InitializationMode (1 << F3_INITIALIZATION)
#define EventMode (1 << F3_EVENT)
#define StepMode (1 << F3_STEP)
#define Terminated (1 << F3_TERMINATED)
#define Error (1 << F3_ERROR)
#define AnyState (~0)

/* which call is legal in which states (a call not listed is unsupported, and refused in every state) */
#define MASK_fmi3SetDebugLogging AnyState
#define MASK_fmi3EnterInitializationMode Instantiated
#define MASK_fmi3ExitInitializationMode InitializationMode
#define MASK_fmi3EnterEventMode StepMode
#define MASK_fmi3EnterStepMode EventMode
#define MASK_fmi3UpdateDiscreteStates EventMode
#define MASK_fmi3DoStep StepMode
#define MASK_fmi3Terminate (EventMode | StepMode)
#define MASK_fmi3Reset AnyState
#define MASK_GET (InitializationMode | EventMode | StepMode | Terminated | Error)
#define MASK_SET (Instantiated | InitializationMode | EventMode | StepMode)
#define MASK_FMU_STATE AnyState

typedef struct {
    void *inner;                       /* the shim's instance */
    fmi2CallbackFunctions callbacks;   /* given to the shim: its logger is bridge_logger */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    char *name;
    int state;                         /* F3_*; error is the shim's (the model failed) */
    int event_mode_used, early_return_allowed;
} Instance;

#define I(instance) ((Instance *)(instance))

/* an error of the call, to the host's log callback (category logStatusError) */
SHIM_INTERNAL void log_error(Instance *i, const char *fmt, ...);
/* 1 when `function` is legal in the instance's state (a mask of the states above); otherwise 0, and the refusal
   logged */
SHIM_INTERNAL int legal(Instance *i, const char *function, int mask);

/* the start of a call: an instance, in a state in which the call is legal */
#define REQUIRE(instance, function, mask)                                    \
    do {                                                                     \
        if (!(instance)) return fmi3Error;                                   \
        if (!legal(I(instance), function, mask)) return fmi3Error;           \
    } while (0)

#endif
