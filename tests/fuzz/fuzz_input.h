/* The fuzz harnesses' input reader (fmi_fuzz.c, fmi3_fuzz.c): an input is a program, read from the front; past
 * its end every read gives zeros.  Doubles are special values or taken bit for bit, so NaN, Inf and denormals
 * come up; value references are those of the variables (0 .. 63 covers every FMU's) or far out. */
#ifndef SUPERCAV_FUZZ_INPUT_H
#define SUPERCAV_FUZZ_INPUT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    const uint8_t *p;
    size_t n;
} Input;

static uint8_t byte(Input *in)
{
    if (!in->n) return 0;
    --in->n;
    return *in->p++;
}

/* 0.05 and 0.1: a fault onset of the tests and a coarse step */
static const double SPECIALS[] = {0.0, -0.0, 1e-3, 1.0, -1.0, 0.5, 20.0, NAN, INFINITY, -INFINITY, 1e308, -1e308,
                                  4.9e-324, 2.2250738585072014e-308, 1e-300, 1e9, 0.05, 0.1};

static double real(Input *in)
{
    const uint8_t how = byte(in);
    if (how < 192) return SPECIALS[how % (sizeof SPECIALS / sizeof *SPECIALS)];
    uint64_t bits = 0;
    for (int i = 0; i < 8; ++i) bits |= (uint64_t)byte(in) << (8 * i);
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

static unsigned int vref(Input *in)
{
    const uint8_t b = byte(in);
    return b < 250 ? (unsigned int)(b % 64) : 0xFFFFFFF0u + b % 16;
}

#endif
