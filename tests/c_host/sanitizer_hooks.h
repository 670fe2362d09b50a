/* Included by the tests' C hosts; empty unless they are built with -fsanitize=address. */
#ifndef SANITIZER_HOOKS_H
#define SANITIZER_HOOKS_H
#ifdef __SANITIZE_ADDRESS__
/* Built with -fsanitize=address (tests/test_sanitizers.py): the FMU's bundled interpreter is never finalised, by
 * design (fmi/native/fmu_shim.c), so what it and pythonfmu's export library still hold at exit is not a leak
 * finding; any other leak, and every AddressSanitizer or UndefinedBehaviorSanitizer report, is. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) { return "leak:libpython3\nleak:libpythonfmu-export\n"; }
#endif
#endif
