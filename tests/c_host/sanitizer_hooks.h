/* Included by the tests' C hosts and the fuzzer; empty unless they are built with -fsanitize=address. */
#ifndef SANITIZER_HOOKS_H
#define SANITIZER_HOOKS_H
#if defined(__SANITIZE_ADDRESS__)   /* gcc */
#define SANITIZER_HOOKS_ASAN 1
#elif defined(__has_feature)        /* clang 14 */
#if __has_feature(address_sanitizer)
#define SANITIZER_HOOKS_ASAN 1
#endif
#endif
#ifdef SANITIZER_HOOKS_ASAN
/* Built with -fsanitize=address (tests/fmi/test_sanitizers.py): the FMU's bundled interpreter is never finalised, by
 * design (fmi/native/shim_instances.c), so what it and pythonfmu's export library still hold at exit is not a leak
 * finding; any other leak, and every AddressSanitizer or UndefinedBehaviorSanitizer report, is. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) { return "leak:libpython3\nleak:libpythonfmu-export\n"; }
#endif
#endif
