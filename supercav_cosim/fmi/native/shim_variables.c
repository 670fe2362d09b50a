/*
 * The variables: resources/variables.tsv, written by the build and read once, when the export library is loaded
 * (load_variables): per value reference the variable's type, causality, bounds and name, with which the value
 * buffer is answered and checked (shim_values.c); whether the block holds its outputs over a step; the FMU's
 * GUID; and the variables that are a fault window's onset or end, the events of the FMI 3.0 table
 * (shim_next_event).
 */
#define _GNU_SOURCE
#include <Python.h>

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

/* ---- the variables (resources/variables.tsv) -------------------------------------------------------- */
Variable *variables = NULL;
size_t n_variables = 0;
int block_sampled = 0; /* the block holds its outputs over a step */
char built_guid[128] = ""; /* the FMU's GUID (FMI 3.0: instantiation token), from the table; "" = not checked */

/* resources/variables.tsv: "sampled 0|1", "guid GUID", then per value reference, in order:
 * vr type causality feedthrough min_exclusive allow_inf min max event name (tab-separated; "-" = no bound;
 * event: the value reference of the "enabled" flag of the fault window whose onset or end this is, or -1) */
void load_variables(void)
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

/* ---- for the FMI 3.0 function table (shim.h) -------------------------------------------------------------- */
size_t shim_variable_count(void) { return n_variables; }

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
