/* Cost of the per-step FMI calls in a C host (no Python in the process but what the FMU brings).
 *
 * usage: fmi_calls FMU_DIR MODEL_IDENTIFIER GUID N "IN_VR,IN_VR,..." "OUT_VR,OUT_VR,..." ["PARAMETERS"]
 * Instantiates, sets the optional parameters ("b12=1,r40=0.02": Boolean or Real value reference = value),
 * initialises, takes 20 steps (what an FMU does once, e.g. the estimator's gain design at its second sample, is
 * not a per-step cost), then times N calls of each: fmi2SetReal of all inputs, fmi2GetReal of all outputs, and
 * N/100 of fmi2DoStep (h = 1 ms), and prints "set US", "get US", "step US": microseconds per call.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)category;
    if (status >= fmi2Error) fprintf(stderr, "log %d %s\n", (int)status, message);
}

static size_t parse_vrs(const char *text, fmi2ValueReference *out, size_t cap)
{
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *tok = strtok_r(copy, ",", &save); tok && n < cap; tok = strtok_r(NULL, ",", &save))
        out[n++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    free(copy);
    return n;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#define LOAD(name)                                                              \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                         \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

int main(int argc, char **argv)
{
    if (argc < 7) { fprintf(stderr, "usage: fmi_calls FMU_DIR MODEL GUID N IN_VRS OUT_VRS\n"); return 2; }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep) LOAD(fmi2SetBoolean)
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
    if (!c) return 4;
    long n = atol(argv[4]);
    fmi2ValueReference in_vr[64], out_vr[64];
    size_t n_in = parse_vrs(argv[5], in_vr, 64), n_out = parse_vrs(argv[6], out_vr, 64);
    double in[64] = {0}, out[64];
    if (argc > 7 && argv[7][0]) {
        char *copy = strdup(argv[7]), *save = NULL;
        for (char *tok = strtok_r(copy, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
            char *eq = strchr(tok, '=');
            if (!eq || (tok[0] != 'b' && tok[0] != 'r')) { fprintf(stderr, "bad parameter %s\n", tok); return 2; }
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(tok + 1, NULL, 10);
            fmi2Status st;
            if (tok[0] == 'b') { fmi2Boolean b = atoi(eq + 1) != 0; st = fmi2SetBoolean(c, &vr, 1, &b); }
            else { fmi2Real r = atof(eq + 1); st = fmi2SetReal(c, &vr, 1, &r); }
            if (st != fmi2OK) { fprintf(stderr, "setting %s failed\n", tok); return 8; }
        }
        free(copy);
    }
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    /* a few steps before the timing: the controller's state estimator designs its gains once, at its second
       sample (docs/MODEL.md, "State estimation"), a one-time cost that is not a step's */
    const long warmup = 20;
    for (long k = 0; k < warmup; ++k)
        if (fmi2DoStep(c, 1e-3 * (double)k, 1e-3, fmi2True) != fmi2OK) return 7;
    double t0 = now();
    for (long k = 0; k < n; ++k) {
        in[0] = 1e-9 * (double)k;
        if (fmi2SetReal(c, in_vr, n_in, in) != fmi2OK) return 5;
    }
    double t1 = now();
    for (long k = 0; k < n; ++k)
        if (fmi2GetReal(c, out_vr, n_out, out) != fmi2OK) return 6;
    double t2 = now();
    long steps = n / 100 > 0 ? n / 100 : 1;
    for (long k = 0; k < steps; ++k)
        if (fmi2DoStep(c, 1e-3 * (double)(k + warmup), 1e-3, fmi2True) != fmi2OK) return 7;
    double t3 = now();
    printf("set %.4f\nget %.4f\nstep %.4f\n", 1e6 * (t1 - t0) / n, 1e6 * (t2 - t1) / n, 1e6 * (t3 - t2) / steps);
    fmi2FreeInstance(c);
    return 0;
}
