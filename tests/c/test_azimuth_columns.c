/* test_azimuth_columns.c - the map column without atan2 (csrc/azimuth_columns.c,
 * compiled in) is the column the atan2 formula gives, for random directions,
 * for directions on and a hair off every column edge, near the pole, and on the
 * axes with signed zeros; and it decides without atan2 nearly always. */
#include "test_common.h"

#include "../../csrc/azimuth_columns.c"

static uint32_t column_by_atan2(double x, double y, uint32_t width)
{
    double az = atan2(x, y);
    if (az < 0) az += 2 * M_PI;
    uint32_t col = (uint32_t)(az / (2 * M_PI) * width);
    return col >= width ? width - 1 : col;
}

static double unit_random(uint64_t *state)
{
    *state = *state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*state >> 11) * 0x1.0p-53;
}

/* The column of (x, y) as map_pixel takes it: the table, else atan2. */
static uint32_t column_of(const pv_azimuth_columns *columns, double x, double y, size_t *fallbacks)
{
    uint32_t col = pv_azimuth_column(columns, x, y);
    if (col != UINT32_MAX) return col;
    ++*fallbacks;
    return column_by_atan2(x, y, columns->columns);
}

static void check_width(uint32_t width)
{
    pv_azimuth_columns columns;
    assert_true(pv_azimuth_columns_init(&columns, width));
    size_t mismatches = 0, fallbacks = 0, tried = 0;
    uint64_t state = 12345 + width;
    /* random directions over the sphere */
    for (int i = 0; i < 2000000; ++i, ++tried) {
        double z = 2 * unit_random(&state) - 1, phi = 2 * M_PI * unit_random(&state), r = sqrt(1 - z * z);
        double x = r * sin(phi), y = r * cos(phi);
        if (column_of(&columns, x, y, &fallbacks) != column_by_atan2(x, y, width)) mismatches++;
    }
    size_t random_fallbacks = fallbacks;
    /* every edge, and 1, 2 and 1000 ulps of angle either side, at several radii */
    const double radii[] = {1, 0.5, 1e-3, 1e-6, 1e-8};
    for (uint32_t c = 0; c <= width; ++c)
        for (size_t k = 0; k < sizeof radii / sizeof radii[0]; ++k)
            for (int step = -3; step <= 3; ++step) {
                const double offsets[] = {-1e-9, -1e-13, -4e-16, 0, 4e-16, 1e-13, 1e-9};
                double phi = 2 * M_PI * c / width + offsets[step + 3];
                double x = radii[k] * sin(phi), y = radii[k] * cos(phi);
                ++tried;
                uint32_t a = column_of(&columns, x, y, &fallbacks), b = column_by_atan2(x, y, width);
                if (a != b) mismatches++, printf("c %u r %g off %g: %u vs %u\n", c, radii[k], offsets[step + 3], a, b);
            }
    /* the axes with signed zeros, and the pole */
    const double axis[][2] = {{0.0, 1}, {-0.0, 1}, {1, 0.0}, {1, -0.0}, {0.0, -1}, {-0.0, -1},
                              {-1, 0.0}, {-1, -0.0}, {0.0, 0.0}, {-0.0, 0.0}, {0.0, -0.0}, {-0.0, -0.0}};
    for (size_t k = 0; k < sizeof axis / sizeof axis[0]; ++k, ++tried)
        if (column_of(&columns, axis[k][0], axis[k][1], &fallbacks) != column_by_atan2(axis[k][0], axis[k][1], width))
            mismatches++;
    printf("width %u: %zu directions, %zu mismatches, %zu atan2 fallbacks (%zu of the 2e6 random)\n", width, tried,
           mismatches, fallbacks, random_fallbacks);
    assert_int_equal(mismatches, 0);
    /* the table decides: atan2 stays off the per-ray path */
    assert_true(random_fallbacks < 100);
    pv_azimuth_columns_free(&columns);
}

static void same_column_as_atan2(void **state)
{
    (void)state;
    /* the weather map at 1, 4 and 10 pixels a degree, a tabulated HDRI's width, and odd widths */
    const uint32_t widths[] = {360, 1440, 3600, 1024, 7, 1, 2};
    for (size_t k = 0; k < sizeof widths / sizeof widths[0]; ++k) check_width(widths[k]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(same_column_as_atan2)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
