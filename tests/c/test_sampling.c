/* test_sampling.c - the fast forms of the Sobol and Owen-scrambling code in
 * csrc/sampling.h give exactly the numbers of their textbook definitions
 * (the estimator's results depend on every bit). */
#include "test_common.h"

#include "sampling.h"

static uint32_t reverse_by_loop(uint32_t x)
{
    uint32_t r = 0;
    for (int k = 0; k < 32; ++k) r |= ((x >> k) & 1u) << (31 - k);
    return r;
}

/* The second Sobol dimension from its direction numbers, bit by bit. */
static uint32_t sobol1_by_loop(uint32_t i)
{
    uint32_t r = 0;
    for (uint32_t v = 1u << 31; i; i >>= 1, v ^= v >> 1)
        if (i & 1) r ^= v;
    return r;
}

static void bit_reversal_matches_its_definition(void **state)
{
    (void)state;
    uint64_t x = 1;
    for (int k = 0; k < 200000; ++k) {
        x = pv_mix64(x);
        uint32_t v = (uint32_t)x;
        if (pv_reverse_bits(v) != reverse_by_loop(v)) fail_msg("reverse(%08x)", v);
    }
    assert_int_equal(pv_reverse_bits(1u), 1u << 31);
}

static void sobol_second_dimension_matches_its_direction_numbers(void **state)
{
    (void)state;
    for (uint32_t i = 0; i < (1u << 20); ++i)
        if (pv_sobol1(i) != sobol1_by_loop(i)) fail_msg("sobol1(%u): %08x vs %08x", i, pv_sobol1(i), sobol1_by_loop(i));
    uint64_t x = 7;
    for (int k = 0; k < 200000; ++k) {
        x = pv_mix64(x);
        uint32_t i = (uint32_t)x;
        if (pv_sobol1(i) != sobol1_by_loop(i)) fail_msg("sobol1(%u)", i);
    }
    /* the net property of the first 2^m points: one per dyadic interval */
    for (int m = 1; m <= 10; ++m) {
        uint32_t n = 1u << m, seen[1024] = {0};
        for (uint32_t i = 0; i < n; ++i) seen[pv_sobol1(i) >> (32 - m)]++;
        for (uint32_t c = 0; c < n; ++c) assert_int_equal(seen[c], 1);
    }
}

static void owen_sobol_net_matches_scrambling_each_dimension(void **state)
{
    (void)state;
    uint64_t seed = 11;
    for (int s = 0; s < 64; ++s) {
        seed = pv_mix64(seed);
        for (uint32_t i = 0; i < 4096; ++i) {
            double u, v;
            pv_owen_sobol2(i, seed, &u, &v);
            uint32_t s0 = (uint32_t)seed, s1 = (uint32_t)(seed >> 32);
            double u0 = pv_owen_scramble(reverse_by_loop(i), s0) * 0x1.0p-32;
            double v0 = pv_owen_scramble(sobol1_by_loop(i), s1) * 0x1.0p-32;
            if (u != u0 || v != v0) fail_msg("seed %d point %u: (%.17g, %.17g) vs (%.17g, %.17g)", s, i, u, v, u0, v0);
        }
    }
}

/* The turn's cos and sin against libm's at every quarter and eighth turn,
 * at both sides of each, and at 2^20 + 1 evenly spread v: within 1e-11. */
static void turn_cos_sin_matches_libm(void **state)
{
    (void)state;
    double worst = 0;
    const uint32_t n = (1u << 20) + 1;
    for (uint32_t i = 0; i <= n + 16; ++i) {
        double v = i < n ? (double)i / n : (double)(i - n) / 8; /* eighths, 1 included */
        for (int side = -1; side <= 1; ++side) {
            double w = side < 0 ? nextafter(v, 0) : side > 0 ? nextafter(v, 1) : v;
            if (w < 0 || w > 1) continue;
            double c, s;
            pv_turn_cos_sin(w, &c, &s);
            double dc = fabs(c - cos(2 * M_PI * w)), ds = fabs(s - sin(2 * M_PI * w));
            worst = dc > worst ? dc : worst;
            worst = ds > worst ? ds : worst;
        }
    }
    printf("  worst error %.2e\n", worst);
    assert_true(worst < 1e-11);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bit_reversal_matches_its_definition),
        cmocka_unit_test(sobol_second_dimension_matches_its_direction_numbers),
        cmocka_unit_test(owen_sobol_net_matches_scrambling_each_dimension),
        cmocka_unit_test(turn_cos_sin_matches_libm),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
