/* test_open_grid.c - the open-sky grid's ring query (csrc/occluder_bounds.c,
 * compiled in for its static functions): the sectors of a ring whose centres
 * lie in a half space of directions, found as one run of azimuths, are those
 * a dot product per cell finds, up to LEVEL_SLACK and on the safe side (wide:
 * never fewer, closing cells; narrow: never more, proving cells blocked). */
#include "test_common.h"

#include "../../csrc/occluder_bounds.c"

static double unit_random(uint64_t *state)
{
    *state = *state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*state >> 11) * 0x1.0p-53;
}

/* The sectors of ring i whose centres c have w . c >= level, cell by cell. */
static uint64_t sectors_by_cells(const pv_open_grid *g, int i, const double w[3], double level)
{
    uint64_t bits = 0;
    for (int j = 0; j < PV_OPEN_SECTORS; ++j) {
        const double *c = g->centre[i * PV_OPEN_SECTORS + j];
        if (w[0] * c[0] + w[1] * c[1] + w[2] * c[2] >= level) bits |= 1ull << j;
    }
    return bits;
}

static void ring_runs_match_cell_by_cell_tests(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 5;
    long checked = 0, partial = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        double w[3], length = 0;
        for (int k = 0; k < 3; ++k) w[k] = 2 * unit_random(&rng) - 1, length += w[k] * w[k];
        if (trial % 7 == 0) w[0] = w[1] = 1e-9 * unit_random(&rng); /* nearly along the normal */
        if (trial % 11 == 0) w[2] = 0;                               /* in the tangent plane */
        length = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        for (int k = 0; k < 3; ++k) w[k] /= length;
        const ring_plane p = ring_plane_of(w);
        for (int i = 0; i < PV_OPEN_RINGS; ++i) {
            /* levels spread over the ring's range of w . c, and exactly at a centre */
            const double a = w[2] * g.ring_mid_cos[i], bxy = g.ring_mid_sin[i] * p.xy;
            double level = a + bxy * (2.2 * unit_random(&rng) - 1.1);
            if (trial % 5 == 0) {
                const double *c = g.centre[i * PV_OPEN_SECTORS + (trial / 5) % PV_OPEN_SECTORS];
                level = w[0] * c[0] + w[1] * c[1] + w[2] * c[2];
            }
            uint64_t wide = ring_sectors(&g, i, &p, level, 1), narrow = ring_sectors(&g, i, &p, level, 0);
            uint64_t exact = sectors_by_cells(&g, i, w, level);
            uint64_t widest = sectors_by_cells(&g, i, w, level - 2 * LEVEL_SLACK);
            uint64_t narrowest = sectors_by_cells(&g, i, w, level + 2 * LEVEL_SLACK);
            if ((exact & ~wide) || (wide & ~widest))
                fail_msg("trial %d ring %d: wide %016llx, cells %016llx .. %016llx", trial, i,
                         (unsigned long long)wide, (unsigned long long)exact, (unsigned long long)widest);
            if ((narrow & ~exact) || (narrowest & ~narrow))
                fail_msg("trial %d ring %d: narrow %016llx, cells %016llx .. %016llx", trial, i,
                         (unsigned long long)narrow, (unsigned long long)narrowest, (unsigned long long)exact);
            checked++;
            partial += exact != 0 && exact != ~0ull;
        }
    }
    printf("  %ld rings checked, %ld of them partly in the half space\n", checked, partial);
    assert_true(partial > checked / 4);
}

/* A sun ray's sector (estimator.c's sector_of uses the grid's tangents): the
 * tangents are those of the sector edges in the first quadrant. */
static void sector_tangents_are_the_edges_of_a_quadrant(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    for (int k = 1; k < PV_OPEN_SECTORS / 4; ++k)
        assert_true(fabs(atan(g.sector_tangent[k]) - 2 * M_PI * k / PV_OPEN_SECTORS) < 1e-15);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ring_runs_match_cell_by_cell_tests),
        cmocka_unit_test(sector_tangents_are_the_edges_of_a_quadrant),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
