/* A minimal FMI 2.0 and FMI 3.0 co-simulation importer with no Python in it, for the tests.
 *
 * usage: fmu_host FMU_DIR MODEL_IDENTIFIER GUID COMMAND...
 * The FMU's version is that of its binary: binaries/x86_64-linux (FMI 3.0) when there is one, else
 * binaries/linux64 (FMI 2.0).  Commands (run in order; each prints one line, with the FMI status as a number,
 * the same in both versions):
 *   instantiate NAME          fmi2Instantiate | fmi3InstantiateCoSimulation (logging off) -> "instantiate NAME ok|null"
 *   logging on|off            SetDebugLogging                     -> "logging STATUS"
 *   init T0                   set up / enter + exit initialization -> "init STATUS"
 *   set VR VALUE              SetReal | SetFloat64 (VALUE may be nan/inf) -> "set VR STATUS"
 *   seti VR VALUE             SetInteger | SetInt32               -> "seti VR STATUS"
 *   setb VR 0|1               SetBoolean                          -> "setb VR STATUS"
 *   get VR                    GetReal | GetFloat64                -> "get VR STATUS VALUE"
 *   step N H                  N doSteps of size H from the current time -> "step STATUS T"
 *   reset                     Reset                               -> "reset STATUS"
 *   free                      FreeInstance                        -> "free"
 * Log messages are printed as "log STATUS CATEGORY MESSAGE".
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "sanitizer_hooks.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    char text[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("log %d %s %s\n", (int)status, category, text);
    fflush(stdout);
}

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    printf("log %d %s %s\n", (int)status, category, message);
    fflush(stdout);
}

#define LOAD(name)                                                              \
    name##_ = (name##TYPE *)dlsym(lib, #name);                                     \
    if (!name##_) { printf("missing %s\n", #name); return 3; }

#define FMI2_USED(X) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2SetReal) X(fmi2GetReal) X(fmi2SetInteger) X(fmi2DoStep) X(fmi2Reset)      \
    X(fmi2SetDebugLogging) X(fmi2SetBoolean)
#define FMI3_USED(X) X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode)            \
    X(fmi3ExitInitializationMode) X(fmi3SetFloat64) X(fmi3GetFloat64) X(fmi3SetInt32) X(fmi3DoStep) X(fmi3Reset)   \
    X(fmi3SetDebugLogging) X(fmi3SetBoolean)
#define DECLARE(name) static name##TYPE *name##_;
FMI2_USED(DECLARE)
FMI3_USED(DECLARE)

static int fmi3;   /* the FMU is an FMI 3.0 one */
static void *c;    /* the instance */

static int initialize(double t)
{
    if (fmi3) {
        fmi3Status s = fmi3EnterInitializationMode_(c, fmi3False, 0.0, t, fmi3False, 0.0);
        return s <= fmi3Warning ? fmi3ExitInitializationMode_(c) : s;
    }
    fmi2Status s = fmi2SetupExperiment_(c, fmi2False, 0.0, t, fmi2False, 0.0);
    if (s <= fmi2Warning) s = fmi2EnterInitializationMode_(c);
    return s <= fmi2Warning ? fmi2ExitInitializationMode_(c) : s;
}

static int set_real(unsigned vr, double v) { return fmi3 ? fmi3SetFloat64_(c, &vr, 1, &v, 1) : fmi2SetReal_(c, &vr, 1, &v); }
static int set_integer(unsigned vr, int v) { return fmi3 ? fmi3SetInt32_(c, &vr, 1, &v, 1) : fmi2SetInteger_(c, &vr, 1, &v); }
static int set_boolean(unsigned vr, int v)
{
    fmi3Boolean b = v != 0;
    fmi2Boolean i = v != 0;
    return fmi3 ? fmi3SetBoolean_(c, &vr, 1, &b, 1) : fmi2SetBoolean_(c, &vr, 1, &i);
}
static int get_real(unsigned vr, double *v) { return fmi3 ? fmi3GetFloat64_(c, &vr, 1, v, 1) : fmi2GetReal_(c, &vr, 1, v); }
static int do_step(double t, double h)
{
    if (!fmi3) return fmi2DoStep_(c, t, h, fmi2True);
    fmi3Boolean event, terminate, early;
    double last;
    return fmi3DoStep_(c, t, h, fmi3True, &event, &terminate, &early, &last);
}

int main(int argc, char **argv)
{
    if (argc < 4) { fprintf(stderr, "usage: fmu_host FMU_DIR MODEL GUID COMMAND...\n"); return 2; }
    char path[4096], uri[4200], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", argv[1], argv[2]);
    fmi3 = access(path, F_OK) == 0;
    if (!fmi3) snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 3; }
    printf("dlopen ok fmi%d\n", fmi3 ? 3 : 2);
    if (fmi3) { FMI3_USED(LOAD) } else { FMI2_USED(LOAD) }
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    snprintf(resources, sizeof resources, "%s/resources/", argv[1]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double t = 0.0;
    for (int i = 4; i < argc; ++i) {
        const char *cmd = argv[i];
        if (!strcmp(cmd, "instantiate")) {
            if (fmi3)
                c = fmi3InstantiateCoSimulation_(argv[++i], argv[3], resources, fmi3False, fmi3False, fmi3False, fmi3False,
                                                NULL, 0, NULL, log_message, NULL);
            else
                c = fmi2Instantiate_(argv[++i], fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
            printf("instantiate %s %s\n", argv[i], c ? "ok" : "null");
            if (!c) return 4;
        } else if (!strcmp(cmd, "logging")) {
            const int on = !strcmp(argv[++i], "on");
            printf("logging %d\n", fmi3 ? fmi3SetDebugLogging_(c, on, 0, NULL) : fmi2SetDebugLogging_(c, on, 0, NULL));
        } else if (!strcmp(cmd, "init")) {
            t = atof(argv[++i]);
            printf("init %d\n", initialize(t));
        } else if (!strcmp(cmd, "set")) {
            unsigned vr = (unsigned)atoi(argv[++i]);
            double v = strtod(argv[++i], NULL);
            printf("set %u %d\n", vr, set_real(vr, v));
        } else if (!strcmp(cmd, "seti")) {
            unsigned vr = (unsigned)atoi(argv[++i]);
            int v = atoi(argv[++i]);
            printf("seti %u %d\n", vr, set_integer(vr, v));
        } else if (!strcmp(cmd, "setb")) {
            unsigned vr = (unsigned)atoi(argv[++i]);
            int v = atoi(argv[++i]);
            printf("setb %u %d\n", vr, set_boolean(vr, v));
        } else if (!strcmp(cmd, "get")) {
            unsigned vr = (unsigned)atoi(argv[++i]);
            double v = NAN;
            int s = get_real(vr, &v);
            printf("get %u %d %.17g\n", vr, s, v);
        } else if (!strcmp(cmd, "step")) {
            int n = atoi(argv[++i]);
            double h = atof(argv[++i]);
            int s = 0;
            for (int k = 0; k < n && s <= fmi2Warning; ++k) {
                s = do_step(t, h);
                if (s <= fmi2Warning) t += h;
            }
            printf("step %d %.17g\n", s, t);
        } else if (!strcmp(cmd, "reset")) {
            printf("reset %d\n", fmi3 ? fmi3Reset_(c) : fmi2Reset_(c));
            t = 0.0;
        } else if (!strcmp(cmd, "free")) {
            if (fmi3) fmi3FreeInstance_(c);
            else fmi2FreeInstance_(c);
            c = NULL;
            printf("free\n");
        } else {
            printf("unknown command %s\n", cmd);
            return 2;
        }
        fflush(stdout);
    }
    return 0;
}
