/* FMI calls from several native threads, as libcosim and Ecos make them, for the tests.
 *
 * usage: thread_host FMU_DIR MODEL_IDENTIFIER GUID MODE N H VR=VALUE... -- OUT_VR...
 *   MODE sequential   one instance, N steps in the main thread
 *        concurrent   two instances, each stepped N times by its own thread, at the same time
 *        alternating  one instance, step k made by thread k % 2 (a new thread for every step)
 * The VR=VALUE pairs are set (fmi2SetReal, fmi3SetFloat64) after initialisation; every instance prints, after its
 * steps, "out INSTANCE VR VALUE" for each OUT_VR (%.17g), and "status INSTANCE S" with the worst status seen.
 * An FMU with a binaries/x86_64-linux binary is taken as FMI 3.0, otherwise binaries/linux64 as FMI 2.0.
 */
#include <dlfcn.h>
#include <pthread.h>
#include <unistd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "sanitizer_hooks.h"

static fmi2InstantiateTYPE *instantiate;
static fmi2SetupExperimentTYPE *setup;
static fmi2EnterInitializationModeTYPE *enter;
static fmi2ExitInitializationModeTYPE *exit_init;
static fmi2SetRealTYPE *set_real;
static fmi2GetRealTYPE *get_real;
static fmi2DoStepTYPE *do_step;
static fmi2FreeInstanceTYPE *free_instance;
static fmi3InstantiateCoSimulationTYPE *instantiate3;
static fmi3EnterInitializationModeTYPE *enter3;
static fmi3ExitInitializationModeTYPE *exit_init3;
static fmi3SetFloat64TYPE *set_float64;
static fmi3GetFloat64TYPE *get_float64;
static fmi3DoStepTYPE *do_step3;
static fmi3FreeInstanceTYPE *free_instance3;
static int fmi3;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)category;
    if (status >= fmi3Warning) fprintf(stderr, "log %d %s\n", (int)status, message);
}

static int step(void *c, double t, double h)
{
    if (!fmi3) return do_step(c, t, h, fmi2True);
    fmi3Boolean event, terminate, early;
    double last;
    return do_step3(c, t, h, fmi3True, &event, &terminate, &early, &last);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)category;
    if (status >= fmi2Warning) fprintf(stderr, "log %s %d %s\n", name, (int)status, message);
}

typedef struct {
    fmi2Component c;
    const char *name;
    int steps, first;
    double h;
    int worst;
} Job;

static void *run_steps(void *arg)
{
    Job *j = (Job *)arg;
    for (int k = j->first; k < j->first + j->steps; ++k) {
        int s = step(j->c, k * j->h, j->h);
        if ((int)s > j->worst) j->worst = (int)s;
    }
    return NULL;
}

static int n_in = 0, n_out = 0;
static fmi2ValueReference in_vr[64], out_vr[64];
static double in_val[64];
static char uri[4200], resources[4200], guid[256];
static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

static fmi2Component make(const char *name)
{
    if (fmi3) {
        fmi3Instance c = instantiate3(name, guid, resources, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                      log_message, NULL);
        if (!c) { printf("instantiate %s failed\n", name); exit(4); }
        enter3(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        exit_init3(c);
        set_float64(c, in_vr, n_in, in_val, n_in);
        return c;
    }
    fmi2Component c = instantiate(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (!c) { printf("instantiate %s failed\n", name); exit(4); }
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c);
    exit_init(c);
    set_real(c, in_vr, n_in, in_val);
    return c;
}

static void report(Job *j)
{
    double out[64];
    int s = fmi3 ? get_float64(j->c, out_vr, n_out, out, n_out) : get_real(j->c, out_vr, n_out, out);
    if ((int)s > j->worst) j->worst = (int)s;
    for (int i = 0; i < n_out; ++i) printf("out %s %u %.17g\n", j->name, out_vr[i], out[i]);
    printf("status %s %d\n", j->name, j->worst);
}

static void release(void *c)
{
    if (fmi3) free_instance3(c);
    else free_instance(c);
}

#define LOAD(var, name)                                                         \
    var = (name##TYPE *)dlsym(lib, #name);                                      \
    if (!var) { printf("missing %s\n", #name); return 3; }

int main(int argc, char **argv)
{
    if (argc < 8) { fprintf(stderr, "usage: thread_host FMU_DIR MODEL GUID MODE N H VR=V... -- OUT...\n"); return 2; }
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", argv[1], argv[2]);
    fmi3 = access(path, F_OK) == 0;
    if (!fmi3) snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    snprintf(resources, sizeof resources, "%s/resources/", argv[1]);
    snprintf(guid, sizeof guid, "%s", argv[3]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 3; }
    if (fmi3) {
        LOAD(instantiate3, fmi3InstantiateCoSimulation) LOAD(enter3, fmi3EnterInitializationMode)
        LOAD(exit_init3, fmi3ExitInitializationMode) LOAD(set_float64, fmi3SetFloat64)
        LOAD(get_float64, fmi3GetFloat64) LOAD(do_step3, fmi3DoStep) LOAD(free_instance3, fmi3FreeInstance)
    } else {
        LOAD(instantiate, fmi2Instantiate) LOAD(setup, fmi2SetupExperiment) LOAD(enter, fmi2EnterInitializationMode)
        LOAD(exit_init, fmi2ExitInitializationMode) LOAD(set_real, fmi2SetReal) LOAD(get_real, fmi2GetReal)
        LOAD(do_step, fmi2DoStep) LOAD(free_instance, fmi2FreeInstance)
    }
    const char *mode = argv[4];
    int n = atoi(argv[5]);
    double h = atof(argv[6]);
    int i = 7;
    for (; i < argc && strcmp(argv[i], "--"); ++i) {
        char *eq = strchr(argv[i], '=');
        in_vr[n_in] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        in_val[n_in++] = atof(eq + 1);
    }
    for (++i; i < argc; ++i) out_vr[n_out++] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);

    if (!strcmp(mode, "sequential")) {
        Job a = {make("a"), "a", n, 0, h, 0};
        run_steps(&a);
        report(&a);
        release(a.c);
    } else if (!strcmp(mode, "concurrent")) {
        Job a = {make("a"), "a", n, 0, h, 0}, b = {make("b"), "b", n, 0, h, 0};
        pthread_t ta, tb;
        pthread_create(&ta, NULL, run_steps, &a);
        pthread_create(&tb, NULL, run_steps, &b);
        pthread_join(ta, NULL);
        pthread_join(tb, NULL);
        report(&a);
        report(&b);
        release(a.c);
        release(b.c);
    } else if (!strcmp(mode, "alternating")) {
        Job a = {make("a"), "a", 1, 0, h, 0};
        for (int k = 0; k < n; ++k) {
            pthread_t t;
            a.first = k;
            pthread_create(&t, NULL, run_steps, &a);
            pthread_join(t, NULL);
        }
        report(&a);
        release(a.c);
    } else {
        fprintf(stderr, "unknown mode %s\n", mode);
        return 2;
    }
    return 0;
}
