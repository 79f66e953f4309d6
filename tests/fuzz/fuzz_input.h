/* fuzz_input.h - reads a fuzzer's bytes as a stream of little-endian values
 * (zeros once exhausted), shared by the fuzz targets.  tests/fuzz/seeds.py
 * writes seed inputs in the same layout. */
#ifndef PVACC_FUZZ_INPUT_H
#define PVACC_FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef struct fuzz_input {
    const uint8_t *data;
    size_t size;
} fuzz_input;

static void fuzz_take(fuzz_input *in, void *out, size_t n)
{
    size_t k = in->size < n ? in->size : n;
    memset(out, 0, n);
    memcpy(out, in->data, k);
    in->data += k, in->size -= k;
}

static uint8_t fuzz_u8(fuzz_input *in) { uint8_t v; fuzz_take(in, &v, 1); return v; }
static uint32_t fuzz_u32(fuzz_input *in) { uint32_t v; fuzz_take(in, &v, 4); return v; }
static uint64_t fuzz_u64(fuzz_input *in) { uint64_t v; fuzz_take(in, &v, 8); return v; }
static float fuzz_f32(fuzz_input *in) { float v; fuzz_take(in, &v, 4); return v; }
static double fuzz_f64(fuzz_input *in) { double v; fuzz_take(in, &v, 8); return v; }

/* A coordinate: raw bits (NaN, Inf, 1e308, denormals...) when the mode byte
 * says so, else a small grid value in [-4, 4) that reaches the code past the
 * input checks. */
static double fuzz_coordinate(fuzz_input *in, int raw)
{
    if (raw) return fuzz_f64(in);
    return ((int)fuzz_u8(in) - 128) / 32.0;
}

#endif
