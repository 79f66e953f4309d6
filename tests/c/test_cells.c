/* test_cells.c - per-cell statistics against direct (O(n^2)) formulas. */
#include "test_common.h"

static void cell_statistics_match_direct_formulas(void **state)
{
    (void)state;
    pvacc_context *context;
    ASSERT_OK(NULL, pvacc_context_create(&context));
    enum { N = 301, CELLS = 4 };
    double acc[N], se[N], sf[N], w[N];
    uint32_t cells[N];
    uint64_t x = 12345;
    for (int i = 0; i < N; ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        acc[i] = (double)(x >> 11) * 0x1.0p-53;
        se[i] = 0.01 + 0.001 * (i % 7);
        sf[i] = acc[i] * 0.9;
        w[i] = 0.5 + (i % 3);
        cells[i] = (uint32_t)(i % 3); /* cell 3 stays empty */
    }
    pvacc_cell_result r[CELLS];
    ASSERT_OK(context, pvacc_cell_statistics(context, N, acc, se, sf, NULL, w, cells, CELLS, r));
    for (uint32_t c = 0; c < 3; ++c) {
        double W = 0, mean = 0, var = 0, lo = 1e9, hi = -1e9, sfm = 0;
        for (int i = 0; i < N; ++i)
            if (cells[i] == c) {
                W += w[i], mean += w[i] * acc[i], var += w[i] * w[i] * se[i] * se[i], sfm += w[i] * sf[i];
                lo = fmin(lo, acc[i]), hi = fmax(hi, acc[i]);
            }
        mean /= W;
        double pair = 0;
        for (int i = 0; i < N; ++i)
            for (int j = 0; j < N; ++j)
                if (cells[i] == c && cells[j] == c) pair += w[i] * w[j] * fabs(acc[i] - acc[j]);
        double mad = pair / (W * W * mean) * 100;
        ASSERT_NEAR("weighted mean", r[c].acc_mean, mean, 1e-12);
        ASSERT_NEAR("stderr of the mean", r[c].acc_mean_stderr, sqrt(var) / W, 1e-12);
        ASSERT_NEAR("min", r[c].acc_min, lo, 0);
        ASSERT_NEAR("max", r[c].acc_max, hi, 0);
        ASSERT_NEAR("min/max", r[c].acc_min_over_max, lo / hi, 1e-15);
        ASSERT_NEAR("MAD/G (sorted) vs O(n^2)", r[c].mad_g, mad, 1e-9);
        ASSERT_NEAR("SF mean", r[c].sf_mean, sfm / W, 1e-12);
        ASSERT_NEAR("total weight", r[c].weight, W, 1e-12);
    }
    assert_int_equal(r[3].point_count, 0);
    /* equal weights reduce to the unweighted n^2 definition: 2 values 1 and 3 ->
     * sum |Gi-Gj| = 4, n^2 = 4, mean 2 -> 50 */
    double two[2] = {1, 3};
    ASSERT_OK(context, pvacc_cell_statistics(context, 2, two, NULL, NULL, NULL, NULL, NULL, 1, r));
    ASSERT_NEAR("MAD/G of {1, 3}", r[0].mad_g, 50, 1e-12);
    uint32_t bad_cell = 9;
    assert_int_equal(pvacc_cell_statistics(context, 1, two, NULL, NULL, NULL, NULL, &bad_cell, 1, r),
                     PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_context_destroy(context);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(cell_statistics_match_direct_formulas)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
