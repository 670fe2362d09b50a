/* libFuzzer harness: random FMI 2.0 call sequences with random arguments into one of the project's FMUs.
 *
 * Built and run by tests/fuzz/run.sh, with the FMU's shim compiled by clang under the same sanitizers
 * (address, undefined) and the fuzzer's coverage.  Which FMU: the environment's FUZZ_FMU_DIR (the unzipped
 * FMU), FUZZ_MODEL (its model identifier) and FUZZ_GUID.
 *
 * An input is a program: each byte is an operation, followed by the bytes of its arguments (value references,
 * doubles taken bit for bit, so NaN, Inf and denormals come up; or one of SPECIALS; step sizes and times;
 * bytes given to fmi2DeSerializeFMUstate, whole or a real serialized state with one byte changed).  Each input
 * runs on one instance, instantiated first and freed at the end.  A finding: a crash, a sanitizer report, an
 * input that runs over libFuzzer's -timeout, or any call that returns fmi2Fatal or logs with it (abort()).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "../c_host/sanitizer_hooks.h"
#include "fuzz_input.h"

#define FUNCTIONS(X)                                                                                          \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode)            \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2SetReal) X(fmi2GetReal)                \
    X(fmi2SetInteger) X(fmi2GetInteger) X(fmi2SetBoolean) X(fmi2GetBoolean) X(fmi2SetString)                 \
    X(fmi2GetString) X(fmi2DoStep) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate)                 \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetStatus)       \
    X(fmi2GetRealStatus) X(fmi2SetDebugLogging) X(fmi2CancelStep) X(fmi2GetDirectionalDerivative)

#define DECLARE(name) static name##TYPE *name##_;
FUNCTIONS(DECLARE)

static char guid[256], uri[4200];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env, (void)name, (void)category, (void)message;
    if (status == fmi2Fatal) {
        fprintf(stderr, "fmi2Fatal logged: %s\n", message);
        abort();
    }
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    const char *dir = getenv("FUZZ_FMU_DIR"), *model = getenv("FUZZ_MODEL"), *id = getenv("FUZZ_GUID");
    if (!dir || !model || !id) {
        fprintf(stderr, "fmi_fuzz: set FUZZ_FMU_DIR, FUZZ_MODEL and FUZZ_GUID\n");
        exit(2);
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi_fuzz: %s\n", dlerror());
        exit(2);
    }
#define LOAD(name)                                                       \
    if (!(name##_ = (name##TYPE *)dlsym(lib, #name))) {                  \
        fprintf(stderr, "fmi_fuzz: %s does not export %s\n", path, #name); \
        exit(2);                                                         \
    }
    FUNCTIONS(LOAD)
    snprintf(guid, sizeof guid, "%s", id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    return 0;
}

static void check(fmi2Status status, const char *function)
{
    if (status == fmi2Fatal) {
        fprintf(stderr, "%s returned fmi2Fatal\n", function);
        abort();
    }
    if (status < fmi2OK || status > fmi2Pending) {
        fprintf(stderr, "%s returned %d, not an fmi2Status\n", function, (int)status);
        abort();
    }
}

#define CALL(name, ...) check(name##_(__VA_ARGS__), #name)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Input in = {data, size};
    fmi2Component c = fmi2Instantiate_("fuzz", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, byte(&in) & 1);
    if (!c) return 0;
    fmi2FMUstate states[4] = {NULL, NULL, NULL, NULL};
    double t = 0.0;
    for (int ops = 0; in.n && ops < 256; ++ops) {
        const uint8_t op = byte(&in) % 24;
        fmi2ValueReference vr[4];
        double values[4];
        fmi2Integer ints[4];
        fmi2Boolean bools[4];
        fmi2String strings[4];
        const size_t nvr = byte(&in) % 5;
        for (size_t i = 0; i < nvr; ++i) vr[i] = vref(&in);
        switch (op) {
        case 0: {
            /* the arguments read in order (a call's argument order is the compiler's): an input is one program */
            const int tolerance_defined = byte(&in) & 1;
            const double tolerance = real(&in), start = real(&in);
            const int stop_defined = byte(&in) & 1;
            const double stop = real(&in);
            CALL(fmi2SetupExperiment, c, tolerance_defined, tolerance, t = start, stop_defined, stop);
            break;
        }
        case 1: CALL(fmi2EnterInitializationMode, c); break;
        case 2: CALL(fmi2ExitInitializationMode, c); break;
        case 3:
            for (size_t i = 0; i < nvr; ++i) values[i] = real(&in);
            CALL(fmi2SetReal, c, vr, nvr, values);
            break;
        case 4: CALL(fmi2GetReal, c, vr, nvr, values); break;
        case 5:
            for (size_t i = 0; i < nvr; ++i) ints[i] = (fmi2Integer)(int8_t)byte(&in);
            CALL(fmi2SetInteger, c, vr, nvr, ints);
            break;
        case 6: CALL(fmi2GetInteger, c, vr, nvr, ints); break;
        case 7:
            for (size_t i = 0; i < nvr; ++i) bools[i] = byte(&in) % 3;   /* 2: neither fmi2True nor fmi2False */
            CALL(fmi2SetBoolean, c, vr, nvr, bools);
            break;
        case 8: CALL(fmi2GetBoolean, c, vr, nvr, bools); break;
        case 9: {
            const double h = real(&in);
            /* mostly at the FMU's time, sometimes anywhere */
            const double at = byte(&in) < 200 ? t : real(&in);
            const fmi2Status s = fmi2DoStep_(c, at, h, fmi2True);
            check(s, "fmi2DoStep");
            if (s <= fmi2Warning) t = at + h;
            break;
        }
        case 10: {
            const uint8_t k = byte(&in) % 4;
            CALL(fmi2GetFMUstate, c, &states[k]);
            break;
        }
        case 11: CALL(fmi2SetFMUstate, c, states[byte(&in) % 4]); break;
        case 12: {
            const uint8_t k = byte(&in) % 4;
            CALL(fmi2FreeFMUstate, c, &states[k]);
            break;
        }
        case 13: case 14: {
            /* serialize a state and read it back: whole, or with one byte changed, or cut short */
            fmi2FMUstate s = states[byte(&in) % 4], back = NULL;
            size_t n = 0;
            if (fmi2SerializedFMUstateSize_(c, s, &n) > fmi2Warning || n == 0 || n > (1u << 24)) break;
            fmi2Byte *bytes = (fmi2Byte *)malloc(n);
            const fmi2Status st = fmi2SerializeFMUstate_(c, s, bytes, n);
            check(st, "fmi2SerializeFMUstate");
            if (st <= fmi2Warning) {
                size_t m = n;
                if (op == 14) {
                    const size_t high = byte(&in);
                    const size_t at = (high << 8 | byte(&in)) % n;
                    if (byte(&in) & 1) bytes[at] ^= (fmi2Byte)(1 + byte(&in) % 255);
                    else m = at;
                }
                CALL(fmi2DeSerializeFMUstate, c, bytes, m, &back);
                if (back) {
                    CALL(fmi2SetFMUstate, c, back);
                    CALL(fmi2FreeFMUstate, c, &back);
                }
            }
            free(bytes);
            break;
        }
        case 15: {
            /* arbitrary bytes as a serialized state */
            size_t n = byte(&in);
            n = n < in.n ? n : in.n;
            fmi2FMUstate back = NULL;
            CALL(fmi2DeSerializeFMUstate, c, (const fmi2Byte *)in.p, n, &back);
            in.p += n, in.n -= n;
            if (back) {
                CALL(fmi2SetFMUstate, c, back);
                CALL(fmi2FreeFMUstate, c, &back);
            }
            break;
        }
        case 16: CALL(fmi2Terminate, c); break;
        case 17: CALL(fmi2Reset, c); t = 0.0; break;
        case 18:
            for (size_t i = 0; i < nvr; ++i) strings[i] = (byte(&in) & 1) ? "x" : "";
            CALL(fmi2SetString, c, vr, nvr, strings);
            break;
        case 19: CALL(fmi2GetString, c, vr, nvr, strings); break;
        case 20: {
            fmi2Status s;
            CALL(fmi2GetStatus, c, (fmi2StatusKind)(byte(&in) % 4), &s);
            break;
        }
        case 21: {
            fmi2Real r;
            CALL(fmi2GetRealStatus, c, (fmi2StatusKind)(byte(&in) % 4), &r);
            break;
        }
        case 22: CALL(fmi2SetDebugLogging, c, byte(&in) & 1, 0, NULL); break;
        default: CALL(fmi2CancelStep, c); break;
        }
    }
    for (int k = 0; k < 4; ++k)
        if (states[k]) CALL(fmi2FreeFMUstate, c, &states[k]);
    fmi2FreeInstance_(c);
    return 0;
}
