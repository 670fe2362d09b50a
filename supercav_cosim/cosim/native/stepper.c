/*
 * The co-simulation master's stepping loop in C, for a system of FMI 2.0 and FMI 3.0 co-simulation FMUs
 * (supercav_cosim/cosim/stepper.py builds it, caches it and drives it; execution.py's Python loop is the
 * reference it must match byte for byte).
 *
 * It knows no model: each component is an instance with its FMI functions (taken from the FMU's shared
 * library by the caller), its value references and value buffers, and the connections into its inputs as
 * pointers to its sources' output buffers.  One call runs the communication steps k0 .. k1-1 of a grid and
 * writes a row of recorded values per step; it returns at the first status worse than fmi2Warning, naming the
 * component, the function and the step.  It takes no lock and calls no Python: the FMUs' own functions take
 * the interpreter lock when they need it, so the caller releases it (ctypes.CDLL does).
 *
 * The schedule and the record are those of algorithm.py and observer.py: Gauss-Seidel steps the components
 * in order, each on the latest outputs; Jacobi steps all of them on the outputs of the previous communication
 * point.  A continuous component is recorded with its values at the start of the step (the values read after
 * its previous step, its direct-feedthrough outputs read again after the new inputs are set); a sampled one
 * with the values it holds after its step.
 */
#include <stdbool.h>
#include <stddef.h>
#include <string.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*get_boolean_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*do_step_fn)(void *, double, double, int);
/* FMI 3.0's: a count of values after the values, C bools, and the step's four results */
typedef int (*set_float64_fn)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*get_float64_fn)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*get_boolean3_fn)(void *, const unsigned int *, size_t, bool *, size_t);
typedef int (*do_step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum { FMI2_WARNING = 1 };

/* what failed; the function codes index each instance's STEP_FUNCTIONS (fmi2_instance.py, fmi3_instance.py) */
enum { FN_SET_REAL = 0, FN_GET_REAL = 1, FN_GET_BOOLEAN = 2, FN_DO_STEP = 3 };

typedef struct {
    void *instance;
    set_real_fn set_real;
    get_real_fn get_real;
    get_boolean_fn get_boolean;
    do_step_fn do_step;
    int sampled;
    size_t n_in, n_out, n_bool, n_ff;
    const unsigned int *in_vr;
    double *in_val;
    const unsigned int *out_vr;
    double *out_val;
    const unsigned int *bool_vr;
    int *bool_val;
    const unsigned int *ff_vr;   /* the direct-feedthrough outputs, re-read for the record */
    double *ff_val;
    const size_t *ff_pos;        /* their positions in out_val */
    double *rec_val;             /* the values a row records (out_val itself for a sampled component) */
    int *rec_bool;
    size_t n_sources;
    double *const *source;       /* in_val[target[i]] = *source[i] */
    const size_t *target;
    int timed;                   /* nonzero: add each call's wall time to seconds[function code] */
    double seconds[4];
    int fmi3;                    /* nonzero: the functions are FMI 3.0's (fmi3SetFloat64, ...) */
    bool *bool_bytes;            /* FMI 3.0: the Booleans as read, copied into bool_val */
    bool terminate;              /* FMI 3.0: the last fmi3DoStep's terminateSimulation ... */
    double last_successful_time; /* ... and lastSuccessfulTime */
} stepper_component;

typedef struct {
    size_t component;
    int function;
    int status;
    size_t step;
} stepper_failure;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* a call of an FMI function, timed when the component asks for it */
#define CALL(c, code, expr) ((c)->timed ? timed_call((c), (code), ((c)->seconds[code] -= now(), (expr))) : (expr))

static int timed_call(stepper_component *c, int code, int status) {
    c->seconds[code] += now();
    return status;
}

static void pull(stepper_component *c) {
    for (size_t i = 0; i < c->n_sources; i++)
        c->in_val[c->target[i]] = *c->source[i];
}

/* each returns 0, or the function code of the call that failed (its status in *status) */
/* the calls, in either version's form */
static int set_real(stepper_component *c, const unsigned int *vr, size_t n, const double *v) {
    return c->fmi3 ? ((set_float64_fn)(void *)c->set_real)(c->instance, vr, n, v, n) : c->set_real(c->instance, vr, n, v);
}

static int get_real(stepper_component *c, const unsigned int *vr, size_t n, double *v) {
    return c->fmi3 ? ((get_float64_fn)(void *)c->get_real)(c->instance, vr, n, v, n) : c->get_real(c->instance, vr, n, v);
}

static int get_boolean(stepper_component *c) {
    if (!c->fmi3)
        return c->get_boolean(c->instance, c->bool_vr, c->n_bool, c->bool_val);
    int status = ((get_boolean3_fn)(void *)c->get_boolean)(c->instance, c->bool_vr, c->n_bool, c->bool_bytes,
                                                           c->n_bool);
    for (size_t j = 0; j < c->n_bool; j++)
        c->bool_val[j] = c->bool_bytes[j];
    return status;
}

static int step(stepper_component *c, double t, double h) {
    if (!c->fmi3)
        return c->do_step(c->instance, t, h, 1);
    bool event_handling_needed, early_return;
    return ((do_step3_fn)(void *)c->do_step)(c->instance, t, h, true, &event_handling_needed, &c->terminate,
                                             &early_return, &c->last_successful_time);
}

static int set_inputs(stepper_component *c, int *status) {
    if (c->n_in && (*status = CALL(c, FN_SET_REAL, set_real(c, c->in_vr, c->n_in, c->in_val))) > FMI2_WARNING)
        return FN_SET_REAL + 1;
    return 0;
}

static int read_outputs(stepper_component *c, int *status) {
    if (c->n_out && (*status = CALL(c, FN_GET_REAL, get_real(c, c->out_vr, c->n_out, c->out_val))) > FMI2_WARNING)
        return FN_GET_REAL + 1;
    if (c->n_bool && (*status = CALL(c, FN_GET_BOOLEAN, get_boolean(c))) > FMI2_WARNING)
        return FN_GET_BOOLEAN + 1;
    return 0;
}

static int keep_for_record(stepper_component *c, int *status) {
    memcpy(c->rec_val, c->out_val, c->n_out * sizeof(double));
    memcpy(c->rec_bool, c->bool_val, c->n_bool * sizeof(int));
    if (c->n_ff) {
        if ((*status = CALL(c, FN_GET_REAL, get_real(c, c->ff_vr, c->n_ff, c->ff_val))) > FMI2_WARNING)
            return FN_GET_REAL + 1;
        for (size_t j = 0; j < c->n_ff; j++)
            c->rec_val[c->ff_pos[j]] = c->ff_val[j];
    }
    return 0;
}

static int do_step(stepper_component *c, double t, double h, int *status) {
    if ((*status = CALL(c, FN_DO_STEP, step(c, t, h))) > FMI2_WARNING)
        return FN_DO_STEP + 1;
    return 0;
}

/* Gauss-Seidel: in order, inputs from the latest outputs, then the step */
static int gauss_seidel_step(stepper_component *cs, size_t n, double t, double h, size_t *who, int *status) {
    int failed;
    for (size_t i = 0; i < n; i++) {
        stepper_component *c = &cs[i];
        *who = i;
        pull(c);
        if ((failed = set_inputs(c, status)))
            return failed;
        if (!c->sampled && (failed = keep_for_record(c, status)))
            return failed;
        if ((failed = do_step(c, t, h, status)) || (failed = read_outputs(c, status)))
            return failed;
    }
    return 0;
}

/* Jacobi: every component on the outputs of the previous communication point */
static int jacobi_step(stepper_component *cs, size_t n, double t, double h, size_t *who, int *status) {
    int failed;
    for (size_t i = 0; i < n; i++)
        pull(&cs[i]);
    for (size_t i = 0; i < n; i++) {
        *who = i;
        if ((failed = set_inputs(&cs[i], status)))
            return failed;
    }
    for (size_t i = 0; i < n; i++) {
        *who = i;
        if (!cs[i].sampled && (failed = keep_for_record(&cs[i], status)))
            return failed;
    }
    for (size_t i = 0; i < n; i++) {
        *who = i;
        if ((failed = do_step(&cs[i], t, h, status)))
            return failed;
    }
    for (size_t i = 0; i < n; i++) {
        *who = i;
        if ((failed = read_outputs(&cs[i], status)))
            return failed;
    }
    return 0;
}

/* Row k: every component's record buffer, Reals then Booleans (as doubles), in component order. */
static void store_row(const stepper_component *cs, size_t n, double *row) {
    for (size_t i = 0; i < n; i++) {
        const stepper_component *c = &cs[i];
        memcpy(row, c->rec_val, c->n_out * sizeof(double));
        row += c->n_out;
        for (size_t j = 0; j < c->n_bool; j++)
            *row++ = (double)c->rec_bool[j];
    }
}

/*
 * Run the steps k0 .. k1-1 of the communication grid (grid[k] to grid[k+1]), storing row k (row_width
 * doubles at rows + k * row_width) after step k.  Returns the number of steps done; if that is short of
 * k1 - k0, *failure says which component's which function failed at which step, and the row of that step
 * holds the values the record buffers had when it failed (as the Python loop's observer fills it: observer.py).
 */
size_t stepper_run(stepper_component *cs, size_t n, int jacobi, const double *grid, size_t k0, size_t k1,
                   double *rows, size_t row_width, stepper_failure *failure) {
    for (size_t k = k0; k < k1; k++) {
        size_t who = 0;
        int status = 0;
        double t = grid[k], h = grid[k + 1] - grid[k];
        int failed = jacobi ? jacobi_step(cs, n, t, h, &who, &status) : gauss_seidel_step(cs, n, t, h, &who, &status);
        store_row(cs, n, rows + k * row_width);
        if (failed) {
            failure->component = who;
            failure->function = failed - 1;
            failure->status = status;
            failure->step = k;
            return k - k0;
        }
    }
    return k1 - k0;
}

/* The final row: a continuous component's values after the last step (with the inputs of that step). */
void stepper_final_row(stepper_component *cs, size_t n, double *row) {
    for (size_t i = 0; i < n; i++) {
        stepper_component *c = &cs[i];
        if (!c->sampled) {
            memcpy(c->rec_val, c->out_val, c->n_out * sizeof(double));
            memcpy(c->rec_bool, c->bool_val, c->n_bool * sizeof(int));
        }
    }
    store_row(cs, n, row);
}
