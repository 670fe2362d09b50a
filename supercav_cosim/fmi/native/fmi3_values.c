/*
 * The FMI 3.0 values: the FMUs' variables are Float64, Int32 and Boolean (FMI 2.0 Real, Integer and Boolean), got and
 * set through the shim (shim.h), plus the independent variable "time" (value reference = the number of
 * variables), a Float64 that can be got and not set.  Part of the FMI 3.0 function table (fmi3_functions.c); the
 * types the FMUs have no variable of are fmi3_unsupported.c's.
 */
#include <stdlib.h>

#include "fmi3_internal.h"

/* ---- values ---------------------------------------------------------------------------------------------- */
#define SMALL 64

static void free_split(const fmi3ValueReference vr[], fmi3ValueReference *rest, size_t *at,
                       const fmi3ValueReference *small_vr, const size_t *small_at)
{
    if (rest != vr && rest != small_vr) free(rest);
    if (at && at != small_at) free(at);
}

/* the value references of a call without "time" (n of them, in `rest`, which may be the caller's own array),
   and where "time" was asked for (positions in `at`, count in *n_time) */
static int split_time(Instance *i, const char *function, const fmi3ValueReference vr[], size_t nvr,
                      size_t nValues, fmi3ValueReference **rest, size_t *n_rest, size_t **at, size_t *n_time,
                      fmi3ValueReference *small_vr, size_t *small_at)
{
    if (nvr && !vr) {
        log_error(i, "%s: valueReferences is NULL", function);
        return 0;
    }
    if (nValues != nvr) {
        log_error(i, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)", function, nValues,
                  nvr);
        return 0;
    }
    const fmi3ValueReference time_vr = (fmi3ValueReference)shim_variable_count();
    size_t t = 0;
    for (size_t k = 0; k < nvr; ++k) t += vr[k] == time_vr;
    *n_time = t;
    if (t == 0) {
        *rest = (fmi3ValueReference *)vr;
        *n_rest = nvr;
        *at = NULL;
        return 1;
    }
    *rest = nvr <= SMALL ? small_vr : (fmi3ValueReference *)malloc(nvr * sizeof **rest);
    *at = nvr <= SMALL ? small_at : (size_t *)malloc(nvr * sizeof **at);
    if (!*rest || !*at) {
        free_split(vr, *rest, *at, small_vr, small_at);
        log_error(i, "%s: out of memory", function);
        return 0;
    }
    size_t r = 0, a = 0;
    for (size_t k = 0; k < nvr; ++k) {
        if (vr[k] == time_vr) (*at)[a++] = k;
        else (*rest)[r++] = vr[k];
    }
    *n_rest = r;
    return 1;
}

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetFloat64", MASK_GET);
    Instance *i = I(instance);
    fmi3ValueReference small_vr[SMALL], *rest;
    size_t small_at[SMALL], *at, n_rest, n_time;
    if (!split_time(i, "fmi3GetFloat64", valueReferences, nValueReferences, nValues, &rest, &n_rest, &at, &n_time,
                    small_vr, small_at))
        return fmi3Error;
    if (nValueReferences && !values) {
        free_split(valueReferences, rest, at, small_vr, small_at);
        log_error(i, "fmi3GetFloat64: values is NULL");
        return fmi3Error;
    }
    fmi2Status st = fmi2OK;
    if (n_time == 0) {
        st = shim_get_real(i->inner, "fmi3GetFloat64", valueReferences, nValueReferences, values);
    } else {
        double small_values[SMALL];
        double *got = n_rest <= SMALL ? small_values : (double *)malloc(n_rest * sizeof *got);
        if (!got) st = fmi2Error;
        else if (n_rest) st = shim_get_real(i->inner, "fmi3GetFloat64", rest, n_rest, got);
        if (st <= fmi2Warning) {
            const double t = shim_time(i->inner);
            for (size_t k = 0, r = 0, a = 0; k < nValueReferences; ++k)
                values[k] = a < n_time && at[a] == k ? (++a, t) : got[r++];
        }
        if (got && got != small_values) free(got);
    }
    free_split(valueReferences, rest, at, small_vr, small_at);
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetFloat64", MASK_SET);
    Instance *i = I(instance);
    fmi3ValueReference small_vr[SMALL], *rest;
    size_t small_at[SMALL], *at, n_rest, n_time;
    if (!split_time(i, "fmi3SetFloat64", valueReferences, nValueReferences, nValues, &rest, &n_rest, &at, &n_time,
                    small_vr, small_at))
        return fmi3Error;
    free_split(valueReferences, rest, at, small_vr, small_at);
    if (n_time) {
        log_error(i, "fmi3SetFloat64: time (value reference %zu) is the independent variable; it cannot be set",
                  shim_variable_count());
        return fmi3Error;
    }
    if (nValueReferences && !values) {
        log_error(i, "fmi3SetFloat64: values is NULL");
        return fmi3Error;
    }
    return (fmi3Status)shim_set_real(i->inner, "fmi3SetFloat64", valueReferences, nValueReferences, values);
}

/* the count check of a call of Int32 or Boolean values: "time" is a Float64, the shim refuses it there */
static int scalars(Instance *i, const char *function, const void *vr, size_t nvr, const void *values,
                   size_t nValues)
{
    if (nValues != nvr) {
        log_error(i, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)", function, nValues,
                  nvr);
        return 0;
    }
    if (nvr && (!vr || !values)) {
        log_error(i, "%s: %s is NULL", function, vr ? "values" : "valueReferences");
        return 0;
    }
    return 1;
}

FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetInt32", MASK_GET);
    if (!scalars(I(instance), "fmi3GetInt32", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    return (fmi3Status)shim_get_integer(I(instance)->inner, "fmi3GetInt32", valueReferences, nValueReferences,
                                        values);
}

FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetInt32", MASK_SET);
    if (!scalars(I(instance), "fmi3SetInt32", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    return (fmi3Status)shim_set_integer(I(instance)->inner, "fmi3SetInt32", valueReferences, nValueReferences,
                                        values);
}

/* fmi3Boolean is a C bool, fmi2Boolean an int: converted through a buffer */
FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance, "fmi3GetBoolean", MASK_GET);
    Instance *i = I(instance);
    if (!scalars(i, "fmi3GetBoolean", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    fmi2Boolean small[SMALL];
    fmi2Boolean *got = nValueReferences <= SMALL ? small : (fmi2Boolean *)malloc(nValueReferences * sizeof *got);
    if (!got) return fmi3Error;
    fmi2Status st = shim_get_boolean(i->inner, "fmi3GetBoolean", valueReferences, nValueReferences, got);
    if (st <= fmi2Warning)
        for (size_t k = 0; k < nValueReferences; ++k) values[k] = got[k] != fmi2False;
    if (got != small) free(got);
    return (fmi3Status)st;
}

FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    REQUIRE(instance, "fmi3SetBoolean", MASK_SET);
    Instance *i = I(instance);
    if (!scalars(i, "fmi3SetBoolean", valueReferences, nValueReferences, values, nValues)) return fmi3Error;
    fmi2Boolean small[SMALL];
    fmi2Boolean *given = nValueReferences <= SMALL ? small : (fmi2Boolean *)malloc(nValueReferences * sizeof *given);
    if (!given) return fmi3Error;
    for (size_t k = 0; k < nValueReferences; ++k) given[k] = values[k] ? fmi2True : fmi2False;
    fmi2Status st = shim_set_boolean(i->inner, "fmi3SetBoolean", valueReferences, nValueReferences, given);
    if (given != small) free(given);
    return (fmi3Status)st;
}
