/* test_sun.c - the sun's position on NREL SPA's published test case and at
 * the edges (poles, date limits, bad input). */
#include "test_common.h"
#include "pvacc_weather.h"

/* Reda & Andreas (2004), NREL/TP-560-34302, the test case: 2003-10-17
 * 12:30:30 local (UT - 7 h), 39.742476 N, 105.1786 W.  Published: topocentric
 * azimuth 194.34024 deg, refracted zenith 50.11162 deg; without refraction
 * (what pvacc computes) SPA gives 50.12795 deg (pvlib 0.16.1 spa_python, which
 * reproduces both published values). */
static void spa_test_case(void **state)
{
    (void)state;
    double altitude, azimuth;
    assert_int_equal(pvacc_sun_position(2003, 10, 17, 19.0 + 30.5 / 60.0, 39.742476, -105.1786, &altitude, &azimuth),
                     PVACC_OK);
    ASSERT_NEAR("SPA test case: zenith (geometric), deg", 90 - altitude, 50.12795, 0.01);
    ASSERT_NEAR("SPA test case: azimuth, deg", azimuth, 194.34024, 0.01);
}

static void edges_and_bad_input(void **state)
{
    (void)state;
    double altitude, azimuth;
    /* at the north pole near the June solstice the sun stands at about the declination, 23.44 deg */
    ASSERT_OK(NULL, pvacc_sun_position(2020, 6, 20, 12.0, 90.0, 0.0, &altitude, &azimuth));
    ASSERT_NEAR("north pole, June solstice: altitude", altitude, 23.44, 0.02);
    /* equator, March equinox, local noon at 0 E: nearly overhead */
    ASSERT_OK(NULL, pvacc_sun_position(2021, 3, 20, 12.0, 0.0, 0.0, &altitude, &azimuth));
    assert_true(altitude > 88.0);
    assert_int_equal(pvacc_sun_position(2021, 2, 29, 12.0, 0, 0, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
    ASSERT_OK(NULL, pvacc_sun_position(2020, 2, 29, 24.0, 0, 0, &altitude, &azimuth));
    assert_int_equal(pvacc_sun_position(2020, 1, 1, 24.5, 0, 0, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sun_position(2020, 1, 1, 12, 91, 0, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sun_position(2020, 1, 1, 12, 0, NAN, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sun_position(1899, 12, 31, 12, 0, 0, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sun_position(2020, 13, 1, 12, 0, 0, &altitude, &azimuth), PVACC_ERROR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(spa_test_case),
        cmocka_unit_test(edges_and_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
