/* test_electrical.c - the cell and circuit solver (pvacc_electrical.h):
 * closed forms that hold exactly for the model, the robustness cases of
 * issue 9 (a dark cell, breakdown, all dark, one-cell bypass groups) and
 * errors that name the value at fault. */
#include "test_common.h"
#include "pvacc_electrical.h"

static pvacc_context *context;

static int setup(void **state)
{
    (void)state;
    return pvacc_context_create(&context) == PVACC_OK ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    pvacc_context_destroy(context);
    return 0;
}

static pvacc_circuit *module(const pvacc_cell_model *m, uint32_t cells, const uint32_t *groups, uint32_t ngroups)
{
    pvacc_circuit *c;
    uint32_t id;
    ASSERT_OK(context, pvacc_circuit_create(context, -0.5, &c));
    ASSERT_OK(context, pvacc_circuit_add_module(c, m, cells, groups, ngroups, &id));
    ASSERT_OK(context, pvacc_circuit_add_string(c, &id, 1));
    ASSERT_OK(context, pvacc_circuit_commit(c));
    return c;
}

/* The explicit parametrisation and its inverse agree; at I = IL the diode
 * voltage is 0 exactly, so V = -IL Rs. */
static void cell_inverse_and_closed_forms(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    m.i02 = 1e-6;
    double vt = 1.380649e-23 * 298.15 / 1.602176634e-19;
    ASSERT_NEAR("thermal voltage at 25 C, V", pvacc_thermal_voltage(25.0), vt, 1e-18);
    const double vds[] = {-14.9, -10, -1, -1e-3, 0, 0.2, 0.5, 0.62, 0.7};
    for (size_t k = 0; k < sizeof vds / sizeof *vds; ++k) {
        double i, v, v2;
        ASSERT_OK(context, pvacc_cell_at_diode_voltage(context, &m, 800, vds[k], &i, &v));
        ASSERT_OK(context, pvacc_cell_voltage_at_current(context, &m, 800, &i, 1, &v2));
        if (!(fabs(v2 - v) <= 1e-12 * (1 + fabs(v)))) fail_msg("vd %g: V %.17g vs inverse %.17g", vds[k], v, v2);
    }
    double il = 9.0 * 0.8, v;
    ASSERT_OK(context, pvacc_cell_voltage_at_current(context, &m, 800, &il, 1, &v));
    /* (vd = 0 is found to the rounding level of I over dI/dvd ~ 1/Rsh: ~1e-14 V) */
    ASSERT_NEAR("V at I = IL is -IL Rs", v, -il * m.rs, 1e-13);
}

/* A dark cell carries current only in reverse: V(I) < 0 for I > 0, and deep
 * in breakdown its voltage stays above vbr - I Rs (never below vbr at the diode). */
static void dark_cell_and_breakdown(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    double cur[] = {0, 1e-6, 0.5, 5, 50, 500}, v[6];
    ASSERT_OK(context, pvacc_cell_voltage_at_current(context, &m, 0, cur, 6, v));
    assert_true(v[0] == 0);
    for (int k = 1; k < 6; ++k) {
        printf("  dark cell at %g A: %.6f V\n", cur[k], v[k]);
        assert_true(v[k] < 0 && v[k] < v[k - 1]);
        assert_true(v[k] + cur[k] * m.rs > m.breakdown_vbr);
    }
    /* at 500 A Bishop's term carries the current: I ~ a (|vd|/Rsh) u^-m with
     * u = 1 - vd/vbr, so vd ~ vbr (1 - (a |vbr| / (Rsh I))^(1/m)) */
    double u = pow(m.breakdown_a * -m.breakdown_vbr / (m.rsh * 500), 1 / m.breakdown_m);
    ASSERT_NEAR("diode voltage deep in breakdown, V", v[5] + 500 * m.rs, m.breakdown_vbr * (1 - u), 0.01);
}

/* n identical cells in series: the MPP current is the cell's, the power n times. */
static void identical_cells_scale(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    pvacc_circuit *one = module(&m, 1, NULL, 0);
    uint32_t groups[3] = {20, 20, 20};
    pvacc_circuit *sixty = module(&m, 60, groups, 3);
    double g1 = 700, g60[60];
    for (int k = 0; k < 60; ++k) g60[k] = 700;
    pvacc_circuit_result r1 = {0}, r60 = {0};
    ASSERT_OK(context, pvacc_circuit_solve(one, &g1, &r1));
    ASSERT_OK(context, pvacc_circuit_solve(sixty, g60, &r60));
    ASSERT_NEAR("60 cells: P / 60 = one cell's P", r60.mpp.p_w / 60, r1.mpp.p_w, 1e-12 * r1.mpp.p_w);
    ASSERT_NEAR("60 cells: same MPP current", r60.mpp.i_a, r1.mpp.i_a, 1e-9 * r1.mpp.i_a);
    assert_int_equal(r60.peak_count, 1);
    pvacc_circuit_destroy(one);
    pvacc_circuit_destroy(sixty);
}

/* All dark: no power, no peaks, nothing bypassed; a bypass group of one cell
 * that is dark is bypassed, and its cell sits at bypass_v. */
static void all_dark_and_one_cell_groups(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    uint32_t groups[4] = {1, 1, 1, 1};
    pvacc_circuit *c = module(&m, 4, groups, 4);
    double dark[4] = {0, 0, 0, 0}, cv[4], ci[4];
    uint8_t by[4];
    pvacc_circuit_result r = {.cell_v = cv, .cell_i = ci, .group_bypassed = by};
    ASSERT_OK(context, pvacc_circuit_solve(c, dark, &r));
    assert_true(r.mpp.p_w == 0 && r.peak_count == 0);
    for (int k = 0; k < 4; ++k) assert_true(!by[k] && cv[k] == 0);
    double g[4] = {1000, 1000, 1000, 0};
    ASSERT_OK(context, pvacc_circuit_solve(c, g, &r));
    assert_true(by[3] && !by[0] && !by[1] && !by[2]);
    ASSERT_NEAR("bypassed one-cell group: its cell at bypass_v", cv[3], -0.5, 1e-12);
    assert_true(ci[3] > 0 && ci[3] < r.mpp.i_a);
    /* three lit cells less the bypass diode's 0.5 V */
    pvacc_circuit *three = module(&m, 3, NULL, 0);
    pvacc_circuit_result r3 = {0};
    ASSERT_OK(context, pvacc_circuit_solve(three, g, &r3));
    printf("  3 lit + 1 dark bypassed: %.6f W; 3 lit cells alone: %.6f W\n", r.mpp.p_w, r3.mpp.p_w);
    /* P4 = max I (V3(I) - 0.5): at least P3 - 0.5 I3 (at the 3 cells' MPP
     * current), at most P3 - 0.5 I4 */
    assert_true(r.mpp.p_w >= r3.mpp.p_w - 0.5 * r3.mpp.i_a - 1e-12);
    assert_true(r.mpp.p_w <= r3.mpp.p_w - 0.5 * r.mpp.i_a + 1e-12);
    pvacc_circuit_destroy(c);
    pvacc_circuit_destroy(three);
}

/* Two cells 2 W/m2 apart in different groups of a 600-cell string with a
 * high shunt resistance: a narrow peak just before each of their
 * photocurrents (0.018 A apart) and the main one with both groups bypassed
 * (tests/reference/test_electrical_reference.py checks the same case against
 * a dense scan).  Each peak is a local maximum of the string's own P(I). */
static void close_knees_make_separate_peaks(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    m.rsh = 1000;
    pvacc_circuit *c;
    uint32_t ids[10], groups[3] = {20, 20, 20};
    ASSERT_OK(context, pvacc_circuit_create(context, -0.5, &c));
    for (int k = 0; k < 10; ++k) ASSERT_OK(context, pvacc_circuit_add_module(c, &m, 60, groups, 3, &ids[k]));
    ASSERT_OK(context, pvacc_circuit_add_string(c, ids, 10));
    ASSERT_OK(context, pvacc_circuit_commit(c));
    double g[600];
    for (int k = 0; k < 600; ++k) g[k] = 1000;
    g[333] = 500, g[77] = 502;
    pvacc_peak peaks[8];
    pvacc_circuit_result r = {.peaks = peaks, .peak_capacity = 8};
    ASSERT_OK(context, pvacc_circuit_solve(c, g, &r));
    assert_int_equal(r.peak_count, 3);
    for (uint32_t k = 0; k < r.peak_count; ++k) {
        double i = peaks[k].i_a, h = 1e-7 * i, x[2] = {i - h, i + h}, v[2];
        ASSERT_OK(context, pvacc_circuit_string_voltage(c, g, 0, x, 2, v));
        printf("  peak %u: %.10f W at %.9f A\n", k, peaks[k].p_w, i);
        assert_true(x[0] * v[0] < peaks[k].p_w && x[1] * v[1] < peaks[k].p_w);
    }
    /* the two narrow ones sit just below 4.5 A and 4.518 A */
    assert_true(peaks[1].i_a < 4.5 && peaks[1].i_a > 4.49 && peaks[2].i_a < 4.518 && peaks[2].i_a > 4.51);
    pvacc_circuit_destroy(c);
}

/* Two strings in parallel, identical: twice the current at the same voltage. */
static void parallel_strings(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    pvacc_circuit *c;
    uint32_t a, b, groups[2] = {5, 5};
    ASSERT_OK(context, pvacc_circuit_create(context, -0.5, &c));
    ASSERT_OK(context, pvacc_circuit_add_module(c, &m, 10, groups, 2, &a));
    ASSERT_OK(context, pvacc_circuit_add_module(c, &m, 10, groups, 2, &b));
    ASSERT_OK(context, pvacc_circuit_add_string(c, &a, 1));
    ASSERT_OK(context, pvacc_circuit_add_string(c, &b, 1));
    ASSERT_OK(context, pvacc_circuit_commit(c));
    pvacc_circuit *s = module(&m, 10, groups, 2);
    double g[20];
    for (int k = 0; k < 20; ++k) g[k] = 600;
    pvacc_circuit_result r2 = {0}, r1 = {0};
    ASSERT_OK(context, pvacc_circuit_solve(c, g, &r2));
    ASSERT_OK(context, pvacc_circuit_solve(s, g, &r1));
    ASSERT_NEAR("2 parallel strings: P = 2 x one string's", r2.mpp.p_w, 2 * r1.mpp.p_w, 1e-11 * r1.mpp.p_w);
    ASSERT_NEAR("2 parallel strings: same voltage", r2.mpp.v_v, r1.mpp.v_v, 1e-8 * r1.mpp.v_v);
    pvacc_circuit_destroy(c);
    pvacc_circuit_destroy(s);
}

/* The batch gives what one solve gives; p_uniform at uniform irradiance is P. */
static void batch_matches_single(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    uint32_t groups[3] = {4, 4, 4};
    pvacc_circuit *c = module(&m, 12, groups, 3);
    enum { H = 7 };
    double g[H * 12], p[H], pu[H];
    for (int h = 0; h < H; ++h)
        for (int k = 0; k < 12; ++k) g[h * 12 + k] = h == 0 ? 500 : 100.0 * h + (k == h ? -90.0 * h : 0.0);
    pvacc_circuit_batch b = {.hour_count = H, .irradiance = g, .threads = 2, .p_mp_w = p, .p_uniform_w = pu};
    ASSERT_OK(context, pvacc_circuit_solve_hours(c, &b));
    for (int h = 0; h < H; ++h) {
        pvacc_circuit_result r = {0};
        ASSERT_OK(context, pvacc_circuit_solve(c, g + 12 * h, &r));
        assert_true(r.mpp.p_w == p[h]);
        assert_true(p[h] <= pu[h] * (1 + 1e-12));
    }
    ASSERT_NEAR("uniform hour: P = P_uniform", p[0], pu[0], 1e-12 * pu[0]);
    pvacc_circuit_destroy(c);
}

static void errors_name_the_value(void **state)
{
    (void)state;
    pvacc_cell_model m;
    pvacc_cell_model_init(&m);
    pvacc_circuit *c;
    uint32_t id, bad[2] = {5, 4};
    ASSERT_OK(context, pvacc_circuit_create(context, -0.5, &c));
    m.rsh = -1;
    assert_int_equal(pvacc_circuit_add_module(c, &m, 10, NULL, 0, &id), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "rsh"));
    pvacc_cell_model_init(&m);
    assert_int_equal(pvacc_circuit_add_module(c, &m, 10, bad, 2, &id), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "sum to 9"));
    ASSERT_OK(context, pvacc_circuit_add_module(c, &m, 10, NULL, 0, &id));
    ASSERT_OK(context, pvacc_circuit_add_string(c, &id, 1));
    assert_int_equal(pvacc_circuit_add_string(c, &id, 1), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "already in string 0"));
    ASSERT_OK(context, pvacc_circuit_commit(c));
    double g[10] = {1000, 1000, -1};
    pvacc_circuit_result r = {0};
    assert_int_equal(pvacc_circuit_solve(c, g, &r), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "cell 2"));
    pvacc_circuit_destroy(c);
    assert_int_equal(pvacc_circuit_create(context, 0.3, &c), PVACC_ERROR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(cell_inverse_and_closed_forms), cmocka_unit_test(dark_cell_and_breakdown),
        cmocka_unit_test(identical_cells_scale),         cmocka_unit_test(all_dark_and_one_cell_groups),
        cmocka_unit_test(parallel_strings),              cmocka_unit_test(batch_matches_single),
        cmocka_unit_test(errors_name_the_value),         cmocka_unit_test(close_knees_make_separate_peaks),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
