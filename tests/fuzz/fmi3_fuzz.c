/* libFuzzer harness: random FMI 3.0 call sequences with random arguments into one of the project's FMI 3.0 FMUs
 * (fmi_fuzz.c is the FMI 2.0 one; this one drives native/fmi3_functions.c and, through it, the same runtime).
 *
 * Built and run by tests/fuzz/run.sh, with the FMU's binary compiled by clang under the same sanitizers
 * (address, undefined) and the fuzzer's coverage.  Which FMU: the environment's FUZZ_FMU_DIR (the unzipped
 * FMU), FUZZ_MODEL (its model identifier) and FUZZ_GUID (its instantiation token).
 *
 * An input is a program, read as fmi_fuzz.c reads one: the first bytes choose eventModeUsed and
 * earlyReturnAllowed, then each byte is an operation followed by its arguments: value references (the
 * variables, "time" among them, and unknown ones), a count of values that may differ from the count of value
 * references, doubles bit for bit or special, the event-mode calls, the calls of types and capabilities the FMUs
 * do not have, and serialized states whole, changed or arbitrary.  A finding: a crash, a sanitizer report, a
 * hang, or any call that returns fmi3Fatal or logs with it (abort()).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "../c_host/sanitizer_hooks.h"
#include "fuzz_input.h"

#define FUNCTIONS(X)                                                                                          \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode)                        \
    X(fmi3ExitInitializationMode) X(fmi3EnterEventMode) X(fmi3EnterStepMode) X(fmi3UpdateDiscreteStates)     \
    X(fmi3Terminate) X(fmi3Reset) X(fmi3SetFloat64) X(fmi3GetFloat64) X(fmi3SetInt32) X(fmi3GetInt32)        \
    X(fmi3SetBoolean) X(fmi3GetBoolean) X(fmi3GetFloat32) X(fmi3SetUInt64) X(fmi3GetString) X(fmi3GetBinary)  \
    X(fmi3GetClock) X(fmi3DoStep) X(fmi3GetFMUState) X(fmi3SetFMUState) X(fmi3FreeFMUState)                  \
    X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState) X(fmi3SetDebugLogging)  \
    X(fmi3GetDirectionalDerivative) X(fmi3EnterContinuousTimeMode) X(fmi3GetIntervalDecimal)

#define DECLARE(name) static name##TYPE *name##_;
FUNCTIONS(DECLARE)

static char token[256], resources[4200];

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env, (void)category;
    if (status == fmi3Fatal) {
        fprintf(stderr, "fmi3Fatal logged: %s\n", message);
        abort();
    }
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    const char *dir = getenv("FUZZ_FMU_DIR"), *model = getenv("FUZZ_MODEL"), *id = getenv("FUZZ_GUID");
    if (!dir || !model || !id) {
        fprintf(stderr, "fmi3_fuzz: set FUZZ_FMU_DIR, FUZZ_MODEL and FUZZ_GUID\n");
        exit(2);
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi3_fuzz: %s\n", dlerror());
        exit(2);
    }
#define LOAD(name)                                                        \
    if (!(name##_ = (name##TYPE *)dlsym(lib, #name))) {                   \
        fprintf(stderr, "fmi3_fuzz: %s does not export %s\n", path, #name); \
        exit(2);                                                          \
    }
    FUNCTIONS(LOAD)
    snprintf(token, sizeof token, "%s", id);
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    return 0;
}

static void check(fmi3Status status, const char *function)
{
    if (status == fmi3Fatal) {
        fprintf(stderr, "%s returned fmi3Fatal\n", function);
        abort();
    }
    if (status < fmi3OK || status > fmi3Fatal) {
        fprintf(stderr, "%s returned %d, not an fmi3Status\n", function, (int)status);
        abort();
    }
}

#define CALL(name, ...) check(name##_(__VA_ARGS__), #name)
#define MAX_VALUES 8

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Input in = {data, size};
    const uint8_t flags = byte(&in);
    fmi3Instance c = fmi3InstantiateCoSimulation_("fuzz", token, resources, fmi3False, flags & 1, (flags >> 1) & 1,
                                                  (flags >> 2) & 1, NULL, 0, NULL, log_message, NULL);
    if (!c) return 0;
    fmi3FMUState states[4] = {NULL, NULL, NULL, NULL};
    double t = 0.0;
    for (int ops = 0; in.n && ops < 256; ++ops) {
        const uint8_t op = byte(&in) % 26;
        fmi3ValueReference vr[4];
        double values[MAX_VALUES];
        fmi3Int32 ints[MAX_VALUES];
        fmi3Boolean bools[MAX_VALUES];
        const size_t nvr = byte(&in) % 5;
        for (size_t i = 0; i < nvr; ++i) vr[i] = vref(&in);
        /* nValues: mostly nvr, sometimes another count (never more than the buffers hold) */
        const uint8_t count = byte(&in);
        const size_t nvalues = count < 224 ? nvr : count % (MAX_VALUES + 1);
        switch (op) {
        case 0: {
            const int tolerance_defined = byte(&in) & 1;
            const double tolerance = real(&in), start = real(&in);
            const int stop_defined = byte(&in) & 1;
            const double stop = real(&in);
            CALL(fmi3EnterInitializationMode, c, tolerance_defined, tolerance, t = start, stop_defined, stop);
            break;
        }
        case 1: CALL(fmi3ExitInitializationMode, c); break;
        case 2:
            for (size_t i = 0; i < nvalues; ++i) values[i] = real(&in);
            CALL(fmi3SetFloat64, c, vr, nvr, values, nvalues);
            break;
        case 3: CALL(fmi3GetFloat64, c, vr, nvr, values, nvalues); break;
        case 4:
            for (size_t i = 0; i < nvalues; ++i) ints[i] = (fmi3Int32)(int8_t)byte(&in);
            CALL(fmi3SetInt32, c, vr, nvr, ints, nvalues);
            break;
        case 5: CALL(fmi3GetInt32, c, vr, nvr, ints, nvalues); break;
        case 6:
            for (size_t i = 0; i < nvalues; ++i) bools[i] = byte(&in) & 1;
            CALL(fmi3SetBoolean, c, vr, nvr, bools, nvalues);
            break;
        case 7: CALL(fmi3GetBoolean, c, vr, nvr, bools, nvalues); break;
        case 8: case 9: {
            const double h = real(&in);
            const double at = byte(&in) < 200 ? t : real(&in);
            fmi3Boolean event = 0, terminate = 0, early = 0;
            double last = NAN;
            const fmi3Status s = fmi3DoStep_(c, at, h, fmi3True, &event, &terminate, &early, &last);
            check(s, "fmi3DoStep");
            if (s <= fmi3Warning) t = last;
            break;
        }
        case 10: CALL(fmi3EnterEventMode, c); break;
        case 11: CALL(fmi3EnterStepMode, c); break;
        case 12: {
            fmi3Boolean a, b, d, e, f;
            double next;
            CALL(fmi3UpdateDiscreteStates, c, &a, &b, &d, &e, &f, &next);
            break;
        }
        case 13: {
            const uint8_t k = byte(&in) % 4;
            CALL(fmi3GetFMUState, c, &states[k]);
            break;
        }
        case 14: CALL(fmi3SetFMUState, c, states[byte(&in) % 4]); break;
        case 15: {
            const uint8_t k = byte(&in) % 4;
            CALL(fmi3FreeFMUState, c, &states[k]);
            break;
        }
        case 16: case 17: {
            fmi3FMUState s = states[byte(&in) % 4], back = NULL;
            size_t n = 0;
            if (fmi3SerializedFMUStateSize_(c, s, &n) > fmi3Warning || n == 0 || n > (1u << 24)) break;
            fmi3Byte *bytes = (fmi3Byte *)malloc(n);
            const fmi3Status st = fmi3SerializeFMUState_(c, s, bytes, n);
            check(st, "fmi3SerializeFMUState");
            if (st <= fmi3Warning) {
                size_t m = n;
                if (op == 17) {
                    const size_t high = byte(&in);
                    const size_t at = (high << 8 | byte(&in)) % n;
                    if (byte(&in) & 1) bytes[at] ^= (fmi3Byte)(1 + byte(&in) % 255);
                    else m = at;
                }
                CALL(fmi3DeserializeFMUState, c, bytes, m, &back);
                if (back) {
                    CALL(fmi3SetFMUState, c, back);
                    CALL(fmi3FreeFMUState, c, &back);
                }
            }
            free(bytes);
            break;
        }
        case 18: {
            size_t n = byte(&in);
            n = n < in.n ? n : in.n;
            fmi3FMUState back = NULL;
            CALL(fmi3DeserializeFMUState, c, (const fmi3Byte *)in.p, n, &back);
            in.p += n, in.n -= n;
            if (back) {
                CALL(fmi3SetFMUState, c, back);
                CALL(fmi3FreeFMUState, c, &back);
            }
            break;
        }
        case 19: CALL(fmi3Terminate, c); break;
        case 20: CALL(fmi3Reset, c); t = 0.0; break;
        case 21: CALL(fmi3SetDebugLogging, c, byte(&in) & 1, 0, NULL); break;
        case 22: {
            float f[MAX_VALUES];
            fmi3UInt64 u[MAX_VALUES] = {0};
            CALL(fmi3GetFloat32, c, vr, nvr, f, nvalues);
            CALL(fmi3SetUInt64, c, vr, nvr, u, nvalues);
            break;
        }
        case 23: {
            fmi3String strings[MAX_VALUES];
            size_t sizes[MAX_VALUES];
            fmi3Binary binaries[MAX_VALUES];
            fmi3Clock clocks[MAX_VALUES];
            CALL(fmi3GetString, c, vr, nvr, strings, nvalues);
            CALL(fmi3GetBinary, c, vr, nvr, sizes, binaries, nvalues);
            CALL(fmi3GetClock, c, vr, nvr, clocks);
            break;
        }
        case 24: {
            double seed[4] = {1, 1, 1, 1}, sensitivity[4];
            CALL(fmi3GetDirectionalDerivative, c, vr, nvr, vr, nvr, seed, nvr, sensitivity, nvr);
            CALL(fmi3EnterContinuousTimeMode, c);
            break;
        }
        default: {
            double intervals[4];
            fmi3IntervalQualifier qualifiers[4];
            CALL(fmi3GetIntervalDecimal, c, vr, nvr, intervals, qualifiers);
            break;
        }
        }
    }
    for (int k = 0; k < 4; ++k)
        if (states[k]) CALL(fmi3FreeFMUState, c, &states[k]);
    fmi3FreeInstance_(c);
    return 0;
}
