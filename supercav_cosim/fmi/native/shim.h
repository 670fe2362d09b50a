/*
 * What the FMU runtime (fmu_shim.c: the interpreter loader, the Python bridge, the C-side value cache and the
 * FMI 2.0 function table) gives the FMI 3.0 function table (fmi3_functions.c) linked into the same library.
 * The FMI 3.0 table reaches the runtime through the FMI 2.0 entry points, which an FMI 3.0 binary does not
 * export (the build links it with a version script), and through these.
 */
#ifndef SUPERCAV_SHIM_H
#define SUPERCAV_SHIM_H

#include <stddef.h>

/* the runtime's FMI 2.0 states (fmu_shim.c STATE_*; fmi/slave.py MODES) */
enum { SHIM_INSTANTIATED, SHIM_INITIALIZATION, SHIM_STEP_COMPLETE, SHIM_ERROR, SHIM_TERMINATED };

/* the runtime's state of an instance (fmi2Component) */
int shim_state(void *component);
/* the number of variables, value references 0 .. n-1 (the FMI 3.0 independent variable "time" is n) */
size_t shim_variable_count(void);
/* the slave's time, s (its value buffer's time slot) */
double shim_time(void *component);
/* the times, within (after, until], at which the block's enabled fault windows begin or end (the variables
   table's event column): the earliest, or +inf */
double shim_next_event(void *component, double after, double until);

#endif
