/* fuzz_electrical.c - the electrical model (include/pvacc_electrical.h) on
 * arbitrary cell models, circuits (module, group and string layouts, valid
 * or not), irradiances, currents and voltages: building, commit, the solve of
 * one hour, curves, and the batch of hours. */
#include <math.h>
#include <stdlib.h>

#include "fuzz_input.h"
#include "pvacc_electrical.h"

#define MAX_MODULES 4
#define MAX_CELLS 24   /* per module */
#define MAX_GROUPS 4

/* A field: the default, a power of two times it (small mode), or raw bits. */
static double field(fuzz_input *in, double def, int raw)
{
    uint8_t sel = fuzz_u8(in);
    if (sel == 0) return def;
    if (raw && (sel & 1)) return fuzz_f64(in);
    return def * ldexp(1.0, ((int)fuzz_u8(in) - 128) / 16);
}

static void read_model(fuzz_input *in, pvacc_cell_model *m, int raw)
{
    pvacc_cell_model_init(m);
    m->il_ref = field(in, m->il_ref, raw);
    m->g_ref = field(in, m->g_ref, raw);
    m->i0 = field(in, m->i0, raw);
    m->n = field(in, m->n, raw);
    m->i02 = field(in, 1e-6, raw) * (fuzz_u8(in) & 1);
    m->rs = field(in, m->rs, raw);
    m->rsh = field(in, m->rsh, raw);
    m->temperature_c = field(in, m->temperature_c, raw);
    m->breakdown_a = field(in, m->breakdown_a, raw) * !(fuzz_u8(in) == 1);
    m->breakdown_vbr = field(in, m->breakdown_vbr, raw);
    m->breakdown_m = field(in, m->breakdown_m, raw);
}

static double irradiance(fuzz_input *in, int raw)
{
    if (raw) return fuzz_f64(in);
    return 8.0 * fuzz_u8(in); /* 0 .. 2040 W/m2 */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static pvacc_context *ctx;
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    fuzz_input in = {data, size};
    uint8_t mode = fuzz_u8(&in);
    int raw_model = mode & 1, raw_g = mode & 2, raw_x = mode & 4;
    pvacc_cell_model models[2];
    read_model(&in, &models[0], raw_model);
    read_model(&in, &models[1], raw_model);
    double vd = fuzz_coordinate(&in, raw_x), g0 = irradiance(&in, raw_g), ci, cv;
    pvacc_cell_at_diode_voltage(ctx, &models[0], g0, vd, &ci, &cv);
    double cur[3] = {fuzz_coordinate(&in, raw_x) * 4, fuzz_coordinate(&in, raw_x) * 4, 0}, volt[3];
    pvacc_cell_voltage_at_current(ctx, &models[0], g0, cur, 3, volt);
    pvacc_cell_model_check(NULL, &models[1]);

    double bypass_v = (mode & 8) ? fuzz_f64(&in) : -fuzz_u8(&in) / 64.0;
    pvacc_circuit *c;
    if (pvacc_circuit_create(ctx, bypass_v, &c) != PVACC_OK) return 0;
    uint32_t n_mod = 1 + fuzz_u8(&in) % MAX_MODULES, cells = 0;
    for (uint32_t m = 0; m < n_mod; ++m) {
        uint32_t count = fuzz_u8(&in) % (MAX_CELLS + 1), gc = fuzz_u8(&in) % (MAX_GROUPS + 1), sizes[MAX_GROUPS];
        uint32_t left = count;
        for (uint32_t k = 0; k < gc; ++k) {
            uint8_t b = fuzz_u8(&in);
            /* mostly consistent sizes (the rest of the cells in the last group), sometimes not */
            sizes[k] = (b & 0x80) ? b & 0x7F : (k + 1 == gc ? left : (left ? 1 + b % left : 0));
            left -= sizes[k] <= left ? sizes[k] : left;
        }
        uint32_t id;
        if (pvacc_circuit_add_module(c, &models[fuzz_u8(&in) & 1], count, gc ? sizes : NULL, gc, &id) == PVACC_OK)
            cells += count;
    }
    uint32_t n_str = fuzz_u8(&in) % 4;
    for (uint32_t s = 0; s < n_str; ++s) {
        uint32_t ids[MAX_MODULES + 1], k = fuzz_u8(&in) % (MAX_MODULES + 2);
        for (uint32_t j = 0; j < k; ++j) ids[j] = fuzz_u8(&in) % (MAX_MODULES + 1);
        pvacc_circuit_add_string(c, k ? ids : NULL, k);
    }
    pvacc_circuit_info info;
    if (pvacc_circuit_commit(c) != PVACC_OK || pvacc_circuit_get_info(c, &info) != PVACC_OK) {
        pvacc_circuit_destroy(c);
        return 0;
    }
    (void)cells;
    size_t n = info.cell_count ? info.cell_count : 1, hours = 2;
    double *g = malloc(hours * n * sizeof *g);
    double *cell_v = malloc(hours * n * sizeof *cell_v), *cell_i = malloc(hours * n * sizeof *cell_i);
    uint8_t *bypassed = malloc(hours * (info.group_count + 1));
    double *string_i = malloc((info.string_count + 1) * sizeof *string_i);
    pvacc_peak peaks[2 * 8];
    if (!g || !cell_v || !cell_i || !bypassed || !string_i) goto done;
    uint8_t pattern = fuzz_u8(&in);
    for (size_t k = 0; k < hours * n; ++k)
        g[k] = (pattern & 1) && k >= n ? g[k - n] * 0.5 : (pattern & 2) && k % n ? g[k - 1] : irradiance(&in, raw_g);
    uint32_t cap = fuzz_u8(&in) % 9;
    pvacc_circuit_result r = {0};
    r.peak_capacity = cap;
    r.peaks = cap ? peaks : NULL;
    r.cell_v = (pattern & 4) ? cell_v : NULL;
    r.cell_i = (pattern & 8) ? cell_i : NULL;
    r.group_bypassed = (pattern & 16) ? bypassed : NULL;
    r.string_i = (pattern & 32) ? string_i : NULL;
    if (pvacc_circuit_solve(c, g, &r) == PVACC_OK) {
        /* the contract: peaks sorted, the first one the MPP, finite values */
        if (r.peak_count && cap && r.peaks[0].p_w != r.mpp.p_w) abort();
        for (uint32_t k = 1; k < r.peak_count && k < cap; ++k)
            if (r.peaks[k].p_w > r.peaks[k - 1].p_w) abort();
        if (!isfinite(r.mpp.p_w) || r.mpp.p_w < 0) abort();
        /* one string with a positive open-circuit voltage: P > 0 just above 0 A, so a peak exists */
        double zero = 0, voc = 0;
        if (info.string_count == 1 && pvacc_circuit_string_voltage(c, g, 0, &zero, 1, &voc) == PVACC_OK &&
            voc > 1e-9 && isfinite(voc) && r.peak_count == 0)
            abort();
    }
    double x[4] = {fuzz_coordinate(&in, raw_x) * 4, fuzz_coordinate(&in, raw_x) * 16, 0, 1}, y[4];
    pvacc_circuit_string_voltage(c, g, fuzz_u8(&in) % (info.string_count + 1), x, 4, y);
    pvacc_circuit_current(c, g, x, 4, y);
    pvacc_circuit_batch b = {0};
    b.hour_count = hours;
    b.irradiance = g;
    b.threads = fuzz_u8(&in) % 3;
    double p[2], i[2], v[2], pu[2];
    uint32_t pc[2];
    b.p_mp_w = p, b.i_mp_a = i, b.v_mp_v = v;
    b.p_uniform_w = (pattern & 64) ? pu : NULL;
    b.peak_capacity = cap / 2;
    b.peaks = cap / 2 ? peaks : NULL;
    b.peak_count = pc;
    b.cell_v = (pattern & 128) ? cell_v : NULL;
    b.cell_i = (pattern & 4) ? cell_i : NULL;
    b.group_bypassed = (pattern & 8) ? bypassed : NULL;
    pvacc_circuit_solve_hours(c, &b);
done:
    free(g), free(cell_v), free(cell_i), free(bypassed), free(string_i);
    pvacc_circuit_destroy(c);
    return 0;
}
