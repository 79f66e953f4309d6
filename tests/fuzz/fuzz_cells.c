/* fuzz_cells.c - pvacc_cell_statistics on arbitrary per-point values. */
#include "fuzz_input.h"
#include "pvacc.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input in = {data, size};
    static pvacc_context *ctx; /* one Embree device for the whole run */
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    const int raw = fuzz_u8(&in) & 1;
    const uint8_t present = fuzz_u8(&in); /* which optional arrays are given */
    size_t count = fuzz_u8(&in) % 33;
    uint32_t cell_count = fuzz_u8(&in) % 6;
    double acc[32], acc_se[32], sf[32], sf_se[32], weights[32];
    uint32_t cells[32];
    for (size_t i = 0; i < count; ++i) {
        acc[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 200.0;
        acc_se[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 2000.0;
        sf[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 200.0;
        sf_se[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 2000.0;
        weights[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 16.0;
        cells[i] = fuzz_u8(&in) % (cell_count + 1); /* cell_count: out of range */
    }
    pvacc_cell_result out[5];
    pvacc_cell_statistics(ctx, count, (present & 1) ? acc : NULL, (present & 2) ? acc_se : NULL,
                          (present & 4) ? sf : NULL, (present & 8) ? sf_se : NULL,
                          (present & 16) ? weights : NULL, (present & 32) ? cells : NULL, cell_count,
                          (present & 64) ? NULL : out);
    return 0;
}
