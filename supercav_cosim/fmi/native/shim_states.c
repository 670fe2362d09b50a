/*
 * FMU states: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and the serialization calls.  pythonfmu makes
 * and restores the states (the slave's state as JSON text, fmi/slave.py); the shim keeps the live handles each
 * instance gave out, so that a NULL, freed or foreign handle is refused, and puts a header before a serialized
 * state (magic, format, length, checksum, GUID), which it checks whole, with the payload's size and nesting,
 * before anything is decoded: bytes from elsewhere are refused with fmi2Error, never fmi2Fatal.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim_internal.h"

/* ---- serialized FMU states: untrusted input ------------------------------------------------------------
 * fmi2SerializeFMUstate writes a header before the slave's bytes; fmi2DeSerializeFMUstate checks it whole
 * before anything is decoded, so that bytes from elsewhere (a file, another process, another FMU or build)
 * are refused with fmi2Error and a message naming what is wrong, never fmi2Fatal.  Layout, little-endian:
 *   0  16 bytes  STATE_MAGIC
 *  16  u32       STATE_FORMAT (the layout of header and payload)
 *  20  u32       0 (reserved)
 *  24  u64       payload length n
 *  32  u64       FNV-1a 64-bit checksum of the payload
 *  40  64 bytes  the FMU's GUID, NUL-padded
 * 104  n bytes   the payload: the slave's state as JSON text (fmi/slave.py), at most STATE_MAX_PAYLOAD bytes
 *                and nested at most STATE_MAX_DEPTH deep, both checked here before the slave decodes it. */
#define STATE_MAGIC "supercav-state\n\0"
#define STATE_FORMAT 1u
#define STATE_GUID_BYTES 64
#define STATE_HEADER_BYTES (16 + 4 + 4 + 8 + 8 + STATE_GUID_BYTES)
#define STATE_MAX_PAYLOAD ((size_t)1 << 20)
#define STATE_MAX_DEPTH 8

static uint64_t fnv1a64(const unsigned char *p, size_t n)
{
    uint64_t h = 14695981039346656037ull;
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

static void put_le(unsigned char *p, uint64_t v, int n)
{
    for (int i = 0; i < n; ++i) p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_le(const unsigned char *p, int n)
{
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= (uint64_t)p[i] << (8 * i);
    return v;
}

/* the deepest nesting of [ and { in JSON text, outside strings; -1 for brackets that do not match */
static int json_depth(const unsigned char *p, size_t n)
{
    int depth = 0, deepest = 0, in_string = 0;
    for (size_t i = 0; i < n; ++i) {
        const unsigned char c = p[i];
        if (in_string) {
            if (c == '\\') ++i;
            else if (c == '"') in_string = 0;
        } else if (c == '"') in_string = 1;
        else if (c == '[' || c == '{') {
            if (++depth > deepest) deepest = depth;
            if (deepest > STATE_MAX_DEPTH) return deepest;
        } else if (c == ']' || c == '}') {
            if (--depth < 0) return -1;
        }
    }
    return depth == 0 && !in_string ? deepest : -1;
}

/* 1 when the serialized state `b` of `size` bytes must be refused, with the reason logged */
static int state_bytes_refused(ShimComponent *s, const char *fn, const unsigned char *b, size_t size)
{
    if (!b || size < STATE_HEADER_BYTES) {
        shim_error(s, "%s: %zu bytes, shorter than the %d-byte header of a serialized state", fn, b ? size : 0,
                   STATE_HEADER_BYTES);
        return 1;
    }
    if (memcmp(b, STATE_MAGIC, 16) != 0) {
        shim_error(s, "%s: not a serialized state of this FMU (its header is missing)", fn);
        return 1;
    }
    const uint64_t format = get_le(b + 16, 4), n = get_le(b + 24, 8);
    if (format != STATE_FORMAT) {
        shim_error(s, "%s: the state is in format %llu; this FMU reads format %u", fn, (unsigned long long)format,
                   STATE_FORMAT);
        return 1;
    }
    if (n != size - STATE_HEADER_BYTES) {
        shim_error(s, "%s: the header gives %llu bytes of state but %zu follow it (truncated or padded)", fn,
                   (unsigned long long)n, size - STATE_HEADER_BYTES);
        return 1;
    }
    if (n > STATE_MAX_PAYLOAD) {
        shim_error(s, "%s: %llu bytes of state, more than the %zu a state of this FMU can have", fn,
                   (unsigned long long)n, STATE_MAX_PAYLOAD);
        return 1;
    }
    char guid[STATE_GUID_BYTES + 1];
    memcpy(guid, b + 40, STATE_GUID_BYTES);
    guid[STATE_GUID_BYTES] = '\0';
    for (char *g = guid; *g; ++g)
        if (*g < 32 || *g > 126) *g = '?';   /* printable in the message */
    if (strncmp(guid, s->guid, STATE_GUID_BYTES) != 0) {
        shim_error(s, "%s: the state is of another FMU or build (GUID %s; this FMU's is %s)", fn, guid, s->guid);
        return 1;
    }
    if (fnv1a64(b + STATE_HEADER_BYTES, n) != get_le(b + 32, 8)) {
        shim_error(s, "%s: the state's checksum does not match its bytes (corrupted)", fn);
        return 1;
    }
    const int depth = json_depth(b + STATE_HEADER_BYTES, n);
    if (depth < 0 || depth > STATE_MAX_DEPTH) {
        shim_error(s, depth < 0 ? "%s: the state's brackets do not match" : "%s: the state is nested deeper than %d",
                   fn, STATE_MAX_DEPTH);
        return 1;
    }
    return 0;
}

/* FMU states are handles into pythonfmu, which trusts them: a NULL, freed or foreign handle handed back by a
   host made it raise (fmi2Fatal) or read freed memory (found by tests/fuzz/fmi_fuzz.c).  The shim keeps the
   handles each instance gave out and not yet freed, and refuses any other. */
static int remember_state(ShimComponent *s, fmi2FMUstate state)
{
    if (s->n_states == s->cap_states) {
        const size_t cap = s->cap_states ? 2 * s->cap_states : 8;
        fmi2FMUstate *grown = (fmi2FMUstate *)realloc(s->states, cap * sizeof *grown);
        if (!grown) return 0;
        s->states = grown, s->cap_states = cap;
    }
    s->states[s->n_states++] = state;
    return 1;
}

/* the index of a live state of s, or -1 with the refusal logged */
static long live_state(ShimComponent *s, const char *function, fmi2FMUstate state)
{
    for (size_t i = 0; state && i < s->n_states; ++i)
        if (s->states[i] == state) return (long)i;
    shim_error(s, "%s: %s", function, state ? "not an FMU state of this instance (freed, or another instance's)"
                                            : "the FMU state is NULL");
    return -1;
}

/* a state just made by pythonfmu (fmi2GetFMUstate, fmi2DeSerializeFMUstate): remembered, or freed again */
static fmi2Status new_state(ShimComponent *s, fmi2Status st, fmi2FMUstate *state)
{
    if (st > fmi2Warning || !*state) return st;
    if (remember_state(s, *state)) return st;
    real_fmi2FreeFMUstate(s->inner, state);
    *state = NULL;
    shim_error(s, "out of memory for the FMU state");
    return fmi2Error;
}

fmi2Status shim_get_fmu_state(void *c, const char *function, fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (!state) {
        shim_error(s, "%s: state is NULL", function);
        return fmi2Error;
    }
    /* FMI 2.0 lets a host pass a state back to be updated in place; pythonfmu always makes a new one */
    if (*state) {
        const long i = live_state(s, function, *state);
        if (i < 0) return fmi2Error;
        real_fmi2FreeFMUstate(s->inner, state);
        s->states[i] = s->states[--s->n_states];
        *state = NULL;
    }
    return new_state(s, checked(s, real_fmi2GetFMUstate(s->inner, state)), state);
}
fmi2Status shim_set_fmu_state(void *c, const char *function, fmi2FMUstate state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    /* the slave restores the buffer, mode included; without a buffer the state is taken as step complete */
    fmi2Status st = checked(s, real_fmi2SetFMUstate(s->inner, state));
    if (st <= fmi2Warning && !(s->values && s->attached)) set_state(s, STATE_STEP_COMPLETE);
    return st;
}
fmi2Status shim_free_fmu_state(void *c, const char *function, fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (!state || !*state) return fmi2OK; /* nothing to free */
    const long i = live_state(s, function, *state);
    if (i < 0) return fmi2Error;
    s->states[i] = s->states[--s->n_states];
    return checked(s, real_fmi2FreeFMUstate(s->inner, state));
}
fmi2Status shim_serialized_fmu_state_size(void *c, const char *function, fmi2FMUstate state, size_t *size)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    size_t inner = 0;
    if (!size) {
        shim_error(s, "%s: size is NULL", function);
        return fmi2Error;
    }
    const fmi2Status st = checked(s, real_fmi2SerializedFMUstateSize(s->inner, state, &inner));
    if (st <= fmi2Warning) *size = STATE_HEADER_BYTES + inner;
    return st;
}
fmi2Status shim_serialize_fmu_state(void *c, const char *function, fmi2FMUstate state, fmi2Byte bytes[],
                                    size_t size)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    if (live_state(s, function, state) < 0) return fmi2Error;
    size_t inner = 0;
    fmi2Status st = checked(s, real_fmi2SerializedFMUstateSize(s->inner, state, &inner));
    if (st > fmi2Warning) return st;
    if (!bytes || size < STATE_HEADER_BYTES + inner) {
        shim_error(s, "%s: %zu bytes given; the state needs %zu (the serialized state's size)", function,
                   bytes ? size : 0, STATE_HEADER_BYTES + inner);
        return fmi2Error;
    }
    unsigned char *h = (unsigned char *)bytes;
    st = checked(s, real_fmi2SerializeFMUstate(s->inner, state, bytes + STATE_HEADER_BYTES, inner));
    if (st > fmi2Warning) return st;
    memcpy(h, STATE_MAGIC, 16);
    put_le(h + 16, STATE_FORMAT, 4);
    put_le(h + 20, 0, 4);
    put_le(h + 24, inner, 8);
    put_le(h + 32, fnv1a64(h + STATE_HEADER_BYTES, inner), 8);
    memset(h + 40, 0, STATE_GUID_BYTES);
    memcpy(h + 40, s->guid, strnlen(s->guid, STATE_GUID_BYTES));
    return st;
}
fmi2Status shim_deserialize_fmu_state(void *c, const char *function, const fmi2Byte bytes[], size_t size,
                                      fmi2FMUstate *state)
{
    BEGIN(c);
    ShimComponent *s = S(c);
    keep_thread_state();
    const unsigned char *b = (const unsigned char *)bytes;
    if (!state) {
        shim_error(s, "%s: state is NULL", function);
        return fmi2Error;
    }
    if (state_bytes_refused(s, function, b, size)) return fmi2Error;
    /* the slave checks the content (fmi/slave.py check_state_bytes) before pythonfmu decodes it, which would
       raise through its export layer on anything it cannot decode (fmi2Fatal) */
    if (s->py_check_state &&
        !call_slave_with(s, s->py_check_state, CALL_BYTES, 0.0, 0.0, b + STATE_HEADER_BYTES, size - STATE_HEADER_BYTES))
        return fmi2Error;
    *state = NULL;
    return new_state(s, checked(s, real_fmi2DeSerializeFMUstate(s->inner, bytes + STATE_HEADER_BYTES,
                                                                size - STATE_HEADER_BYTES, state)), state);
}
