/* A minimal FMI 2.0 co-simulation importer with no Python in it, for the tests.
 *
 * usage: fmu_host FMU_DIR MODEL_IDENTIFIER GUID COMMAND...
 * commands (run in order; each prints one line):
 *   instantiate NAME          fmi2Instantiate (logging off)      -> "instantiate NAME ok|null"
 *   logging on|off            fmi2SetDebugLogging                 -> "logging STATUS"
 *   init T0                   setup experiment, enter + exit init -> "init STATUS"
 *   set VR VALUE              fmi2SetReal (VALUE may be nan/inf)   -> "set VR STATUS"
 *   seti VR VALUE             fmi2SetInteger                      -> "seti VR STATUS"
 *   setb VR 0|1               fmi2SetBoolean                      -> "setb VR STATUS"
 *   get VR                    fmi2GetReal                         -> "get VR STATUS VALUE"
 *   step N H                  N doSteps of size H from the current time -> "step STATUS T"
 *   reset                     fmi2Reset                           -> "reset STATUS"
 *   free                      fmi2FreeInstance                    -> "free"
 * Log messages are printed as "log STATUS CATEGORY MESSAGE".
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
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

#define LOAD(name)                                                              \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                         \
    if (!name) { printf("missing %s\n", #name); return 3; }

int main(int argc, char **argv)
{
    if (argc < 4) { fprintf(stderr, "usage: fmu_host FMU_DIR MODEL GUID COMMAND...\n"); return 2; }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 3; }
    printf("dlopen ok\n");
    LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2SetInteger) LOAD(fmi2DoStep)
    LOAD(fmi2Reset) LOAD(fmi2SetDebugLogging) LOAD(fmi2SetBoolean)
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = NULL;
    double t = 0.0;
    for (int i = 4; i < argc; ++i) {
        const char *cmd = argv[i];
        if (!strcmp(cmd, "instantiate")) {
            c = fmi2Instantiate(argv[++i], fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
            printf("instantiate %s %s\n", argv[i], c ? "ok" : "null");
            if (!c) return 4;
        } else if (!strcmp(cmd, "logging")) {
            printf("logging %d\n", fmi2SetDebugLogging(c, !strcmp(argv[++i], "on"), 0, NULL));
        } else if (!strcmp(cmd, "init")) {
            t = atof(argv[++i]);
            fmi2Status s = fmi2SetupExperiment(c, fmi2False, 0.0, t, fmi2False, 0.0);
            if (s <= fmi2Warning) s = fmi2EnterInitializationMode(c);
            if (s <= fmi2Warning) s = fmi2ExitInitializationMode(c);
            printf("init %d\n", s);
        } else if (!strcmp(cmd, "set")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            double v = strtod(argv[++i], NULL);
            printf("set %u %d\n", vr, fmi2SetReal(c, &vr, 1, &v));
        } else if (!strcmp(cmd, "seti")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            fmi2Integer v = atoi(argv[++i]);
            printf("seti %u %d\n", vr, fmi2SetInteger(c, &vr, 1, &v));
        } else if (!strcmp(cmd, "setb")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            fmi2Boolean v = atoi(argv[++i]) != 0;
            printf("setb %u %d\n", vr, fmi2SetBoolean(c, &vr, 1, &v));
        } else if (!strcmp(cmd, "get")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            double v = NAN;
            fmi2Status s = fmi2GetReal(c, &vr, 1, &v);
            printf("get %u %d %.17g\n", vr, s, v);
        } else if (!strcmp(cmd, "step")) {
            int n = atoi(argv[++i]);
            double h = atof(argv[++i]);
            fmi2Status s = fmi2OK;
            for (int k = 0; k < n && s <= fmi2Warning; ++k) {
                s = fmi2DoStep(c, t, h, fmi2True);
                if (s <= fmi2Warning) t += h;
            }
            printf("step %d %.17g\n", s, t);
        } else if (!strcmp(cmd, "reset")) {
            printf("reset %d\n", fmi2Reset(c));
            t = 0.0;
        } else if (!strcmp(cmd, "free")) {
            fmi2FreeInstance(c);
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
