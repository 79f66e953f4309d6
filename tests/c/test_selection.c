/* test_selection.c - what choosing a cell's extreme costs (extremes.h,
 * pv_selection_shortfall): nothing for a clear winner; on a flat top, where
 * candidates are tied within their noise, the chosen one's truth falls short
 * of the best, and the winner's error bar must carry that to cover the true
 * extreme. */
#include "test_common.h"

#include "extremes.c" /* white box: the internal function itself */

static double normal(uint64_t seed, uint64_t i) { return pv_standard_normal(pv_hash3(seed, i, 0x5e1ec7)); }

static void clear_winners_cost_nothing(void **state)
{
    (void)state;
    const double key[3] = {1.0, 0.5, 0.4}, sigma[3] = {0.01, 0.01, 0.01};
    double scratch[4];
    /* 50 sigma apart: never chosen wrong */
    assert_true(pv_selection_shortfall(key, sigma, 3, 0, 256, 1, scratch) == 0);
    assert_true(pv_selection_shortfall(key, sigma, 3, 1, 256, 1, scratch) == 0);
    assert_true(pv_selection_shortfall(key, sigma, 1, 0, 256, 1, scratch) == 0); /* one candidate: nothing to choose */
    const double exact[2] = {0.7, 0.7}, none[2] = {0, 0};
    assert_true(pv_selection_shortfall(exact, none, 2, 0, 256, 1, scratch) == 0);
    /* the same on every call: keyed by the seed */
    /* keys that differ by no more than their noise: taken for tied truths, no shortfall */
    const double tied[4] = {0.80, 0.81, 0.79, 0.805}, s4[4] = {0.01, 0.01, 0.01, 0.01};
    assert_true(pv_selection_shortfall(tied, s4, 4, 0, 256, 9, scratch) == 0);
    /* apart by 1-3 sigma: a shortfall of a sigma or less, the same on every call (keyed by the seed) */
    const double apart[4] = {0.80, 0.83, 0.77, 0.815};
    double a = pv_selection_shortfall(apart, s4, 4, 0, 256, 9, scratch);
    assert_true(a == pv_selection_shortfall(apart, s4, 4, 0, 256, 9, scratch) && a > 0.001 && a < 0.01);
}

/* Truths on a ramp (32 candidates, 0.25 sigma apart), keys and the
 * winner's own estimate with noise sigma = 1: over 4000 trials the winner's
 * estimate +- 2 sigma misses the best truth twice as often as 5 % (the
 * chosen truth falls short); with the shortfall in its error bar it covers as
 * the error bar says, and not much more (at most 0.99).  With a clear winner
 * (one candidate 10 sigma above the rest), and with 32 exactly tied truths
 * (nothing to fall short of), the error bar stays (nearly) as it was. */
static void flat_tops_widen_the_winner_error_bar(void **state)
{
    (void)state;
    enum { M = 32, TRIALS = 4000 };
    for (int clear = 0; clear <= 2; ++clear) { /* 0 ramp, 1 clear winner, 2 tied */
        double truth[M], best = -INFINITY;
        for (int j = 0; j < M; ++j) {
            truth[j] = clear == 2 ? 0.0 : -8.0 * j / M + (clear && j == 7 ? 12.0 : 0.0);
            best = fmax(best, truth[j]);
        }
        int covered_plain = 0, covered = 0;
        double scratch[M];
        double width = 0;
        for (int t = 0; t < TRIALS; ++t) {
            double key[M], sigma[M];
            size_t chosen = 0;
            for (int j = 0; j < M; ++j) {
                key[j] = truth[j] + normal((uint64_t)t, (uint64_t)j);
                sigma[j] = 1;
                if (key[j] > key[chosen]) chosen = (size_t)j;
            }
            double estimate = truth[chosen] + normal((uint64_t)t + 1000003, 77); /* afresh */
            double se = hypot(1.0, pv_selection_shortfall(key, sigma, M, 0, 256, (uint64_t)t, scratch));
            covered_plain += fabs(estimate - best) <= 2;
            covered += fabs(estimate - best) <= 2 * se;
            width += se / TRIALS;
        }
        printf("  %s: 2-sigma coverage of the best truth %.3f with the winner's own error bar, %.3f with the "
               "shortfall's (mean sigma %.2f)\n", clear == 2 ? "tied" : clear ? "clear winner" : "ramp",
               (double)covered_plain / TRIALS,
               (double)covered / TRIALS, width);
        if (clear) {
            assert_true(width < (clear == 1 ? 1.01 : 1.1));
            assert_true(fabs((double)covered / TRIALS - 0.954) < 0.02);
        } else {
            assert_true((double)covered_plain / TRIALS < 0.92);
            assert_true((double)covered / TRIALS >= 0.94 && (double)covered / TRIALS <= 0.99);
        }
    }
}

/* Candidates say which extreme they stand for, so that each extreme's choice
 * is bootstrapped over its own candidates (a tied low plateau next to high
 * values is not a ramp); a point that could be either is listed once, both. */
static void candidates_name_their_extreme(void **state)
{
    (void)state;
    const double acc[7] = {0.10, 0.10, 0.10, 0.90, 0.95, 0.50, 0.42}, se[7] = {0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.3};
    const uint32_t cells[7] = {0, 0, 0, 0, 0, 0, 1};
    size_t out[7];
    unsigned char ends[7];
    size_t n = pv_extreme_candidates(7, acc, se, cells, 2, 3.0, 32, out, ends);
    assert_int_equal(n, 5); /* the plateau (low), 0.90 and 0.95 (high); cell 1 has one point: none */
    for (size_t k = 0; k < n; ++k) {
        if (out[k] <= 2) assert_int_equal(ends[k], PV_EXTREME_LOW);
        else assert_true((out[k] == 3 || out[k] == 4) && ends[k] == PV_EXTREME_HIGH);
    }
    const double both[2] = {0.5, 0.5}, wide[2] = {0.1, 0.1};
    const uint32_t one_cell[2] = {0, 0};
    n = pv_extreme_candidates(2, both, wide, one_cell, 1, 3.0, 32, out, ends);
    assert_int_equal(n, 2);
    assert_true(ends[0] == (PV_EXTREME_LOW | PV_EXTREME_HIGH) && ends[1] == (PV_EXTREME_LOW | PV_EXTREME_HIGH));
    /* the plateau's keys alone: tied, no shortfall */
    const double plateau[3] = {0.101, 0.099, 0.1}, s3[3] = {0.01, 0.01, 0.01};
    double scratch[8];
    assert_true(pv_selection_shortfall(plateau, s3, 3, 1, 256, 3, scratch) == 0);
}

/* The candidates kept per cell are its `limit` most extreme eligible points
 * (ties by index), as sorting all eligible points would give, however many
 * points a cell has: checked against that sort on cells of 1 to 3000 points,
 * plateaus of exact ties included. */
static int by_key_point(const void *a, const void *b)
{
    const double *x = a, *y = b; /* (key, point) */
    if (x[0] != y[0]) return x[0] < y[0] ? -1 : 1;
    return (x[1] > y[1]) - (x[1] < y[1]);
}

static void candidates_are_the_most_extreme_of_each_cell(void **state)
{
    (void)state;
    enum { C = 6, N = 1 + 2 + 40 + 300 + 3000 + 64 };
    const size_t sizes[C] = {1, 2, 40, 300, 3000, 64};
    static double acc[N], se[N], list[2 * N];
    static uint32_t cells[N];
    static size_t out[N];
    static unsigned char ends[N], want[N];
    size_t i = 0;
    for (uint32_t c = 0; c < C; ++c)
        for (size_t k = 0; k < sizes[c]; ++k, ++i) {
            cells[i] = c;
            const double u = 0.5 + 0.5 * pv_standard_normal(pv_hash3(5, i, 1)) * 0.1;
            acc[i] = c == 5 ? 0.25 : u;                  /* cell 5: an exact plateau (ties) */
            se[i] = 0.002 + 0.01 * fabs(pv_standard_normal(pv_hash3(5, i, 2)));
        }
    /* interleave the cells' points, so a cell's points are not contiguous */
    for (size_t k = 0; k + 1 < N; k += 2) {
        double a = acc[k], s2 = se[k];
        uint32_t c = cells[k];
        size_t j = N - 1 - k;
        acc[k] = acc[j], se[k] = se[j], cells[k] = cells[j];
        acc[j] = a, se[j] = s2, cells[j] = c;
    }
    const double z = 3;
    const uint32_t limit = 32;
    size_t n = pv_extreme_candidates(N, acc, se, cells, C, z, limit, out, ends);
    memset(want, 0, sizeof want);
    size_t expected = 0;
    for (uint32_t c = 0; c < C; ++c) {
        double lowest_upper = INFINITY, highest_lower = -INFINITY;
        size_t members = 0;
        for (size_t j = 0; j < N; ++j)
            if (cells[j] == c)
                members++, lowest_upper = fmin(lowest_upper, acc[j] + z * se[j]),
                           highest_lower = fmax(highest_lower, acc[j] - z * se[j]);
        if (members < 2) continue;
        for (int end = 0; end < 2; ++end) {
            size_t m = 0;
            for (size_t j = 0; j < N; ++j) {
                if (cells[j] != c) continue;
                if (!end && acc[j] - z * se[j] <= lowest_upper) list[2 * m] = acc[j], list[2 * m++ + 1] = (double)j;
                if (end && acc[j] + z * se[j] >= highest_lower) list[2 * m] = -acc[j], list[2 * m++ + 1] = (double)j;
            }
            qsort(list, m, 2 * sizeof(double), by_key_point);
            for (size_t k = 0; k < m && k < limit; ++k)
                want[(size_t)list[2 * k + 1]] |= end ? PV_EXTREME_HIGH : PV_EXTREME_LOW;
        }
    }
    for (size_t j = 0; j < N; ++j) expected += want[j] != 0;
    assert_int_equal(n, expected);
    for (size_t k = 0; k < n; ++k) {
        assert_int_equal(ends[k], want[out[k]]);
        want[out[k]] = 0; /* listed once */
    }
    /* the plateau: its first 32 points by index, for both extremes */
    size_t plateau = 0;
    for (size_t k = 0; k < n; ++k) plateau += cells[out[k]] == 5;
    assert_int_equal(plateau, limit);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(clear_winners_cost_nothing),
        cmocka_unit_test(flat_tops_widen_the_winner_error_bar),
        cmocka_unit_test(candidates_name_their_extreme),
        cmocka_unit_test(candidates_are_the_most_extreme_of_each_cell),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
