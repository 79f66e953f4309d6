/* test_perez.c - the Perez all-weather sky (DESIGN.md 6.1): its clearness bins
 * at their edges, the coefficients of bin 1's special forms, and for every
 * daylight hour of a real TMY3 file the normalisation to DHI checked by an
 * adaptive quadrature of the test's own (not the library's fixed rule). */
#include "test_common.h"
#include "pvacc_weather.h"

#ifndef PVACC_TEST_DATA
#define PVACC_TEST_DATA "tests/data"
#endif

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

static double sky_radiance(const void *sky, const double d[3])
{
    return pvacc_sky_radiance(sky, d[0], d[1], d[2]);
}

static double cos_zenith(const double d[3], const void *data)
{
    (void)data;
    return d[2];
}

/* Integral of the sky's radiance times cos Z over z > 0 (the test's own
 * adaptive rule, not the library's). */
static double horizontal_integral(const pvacc_sky *sky, double sun_cos_z, double sun_azimuth, double tolerance)
{
    return ref_sky_integral(sky_radiance, sky, cos_zenith, NULL, sun_cos_z, sun_azimuth, tolerance);
}

/* DNI that puts an hour's clearness exactly at epsilon. */
static double dni_for_epsilon(double epsilon, double altitude_deg, double dhi)
{
    double z = (90 - altitude_deg) * M_PI / 180, k = 1.041 * z * z * z;
    return dhi * (epsilon * (1 + k) - k - 1);
}

static void clearness_bins_switch_at_their_edges(void **state)
{
    (void)state;
    const double edges[7] = {1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200};
    for (int k = 0; k < 7; ++k) {
        pvacc_perez_parameters below, at;
        ASSERT_OK(context, pvacc_perez_get_parameters(40, 100, dni_for_epsilon(edges[k] * (1 - 1e-9), 40, 100), 172,
                                                      &below));
        ASSERT_OK(context, pvacc_perez_get_parameters(40, 100, dni_for_epsilon(edges[k] * (1 + 1e-9), 40, 100), 172,
                                                      &at));
        printf("  edge %.3f: epsilon %.9f -> bin %d, %.9f -> bin %d\n", edges[k], below.epsilon, below.bin,
               at.epsilon, at.bin);
        assert_int_equal(below.bin, k + 1);
        assert_int_equal(at.bin, k + 2);
    }
    pvacc_perez_parameters overcast;
    ASSERT_OK(context, pvacc_perez_get_parameters(30, 200, 0, 1, &overcast));
    assert_true(overcast.epsilon == 1 && overcast.bin == 1);
}

static void parameters_follow_the_papers_formulas(void **state)
{
    (void)state;
    /* Recomputed here from DESIGN.md 6.1 with Table 1's bin 1 and bin 6 rows. */
    const double altitude = 35, dhi = 150, dni = 10;
    const int day = 100;
    pvacc_perez_parameters p;
    ASSERT_OK(context, pvacc_perez_get_parameters(altitude, dhi, dni, day, &p));
    double z = (90 - altitude) * M_PI / 180, zd = 90 - altitude;
    double m = 1 / (cos(z) + 0.50572 * pow(96.07995 - zd, -1.6364));
    double g = 2 * M_PI * (day - 1) / 365.0;
    double e0 = 1367 * (1.000110 + 0.034221 * cos(g) + 0.001280 * sin(g) + 0.000719 * cos(2 * g) +
                        0.000077 * sin(2 * g));
    double delta = dhi * m / e0, k = 1.041 * z * z * z, epsilon = ((dhi + dni) / dhi + k) / (1 + k);
    assert_int_equal(p.bin, 1);
    ASSERT_NEAR("epsilon", p.epsilon, epsilon, 1e-12);
    ASSERT_NEAR("Delta", p.delta, delta, 1e-12);
    ASSERT_NEAR("a (bin 1)", p.a, 1.3525 - 0.2576 * z + delta * (-0.2690 - 1.4366 * z), 1e-12);
    ASSERT_NEAR("c (bin 1: exp form)", p.c, exp(pow(delta * (2.8000 + 0.6004 * z), 1.2375)) - 1.0000, 1e-12);
    ASSERT_NEAR("d (bin 1: exp form)", p.d, -exp(delta * (1.8734 + 0.6297 * z)) + 0.9738 + delta * 0.2809, 1e-12);
    ASSERT_OK(context, pvacc_perez_get_parameters(altitude, dhi, dni_for_epsilon(5.0, altitude, dhi), day, &p));
    assert_int_equal(p.bin, 7);
    ASSERT_NEAR("c (bin 7: linear form)", p.c, 19.0000 - 5.0000 * z + p.delta * (1.2438 - 1.9094 * z), 1e-12);
}

/* Every daylight hour of the file: the sky integrates to its DHI. */
static void every_hour_integrates_to_dhi(void **state)
{
    (void)state;
    pvacc_weather *w;
    ASSERT_OK(context, pvacc_weather_read_epw(context, PVACC_TEST_DATA "/chicago.epw", &w));
    static int32_t year[8760], month[8760], day[8760], hour[8760];
    static double ghi[8760], dni[8760], dhi[8760], altitude[8760], azimuth[8760];
    ASSERT_OK(context, pvacc_weather_get_hours(w, year, month, day, hour, ghi, dni, dhi));
    ASSERT_OK(context, pvacc_weather_get_sun_positions(w, altitude, azimuth));
    static const int first_day[13] = {0, 0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334};
    int bins[9] = {0}, hours = 0, clamped = 0, worst_hour = -1;
    double worst = 0;
    for (int i = 0; i < 8760; ++i) {
        if (!(altitude[i] > 0 && dhi[i] > 0)) continue;
        int doy = first_day[month[i]] + day[i];
        pvacc_perez_parameters p;
        ASSERT_OK(context, pvacc_perez_get_parameters(altitude[i], dhi[i], dni[i], doy, &p));
        bins[p.bin]++;
        if (p.a < 0 && p.b / log(-1 / p.a) > 0 && p.b / log(-1 / p.a) < 1) clamped++; /* 1 + a exp(b/cos Z) < 0 somewhere */
        pvacc_sky *sky;
        ASSERT_OK(context, pvacc_sky_create_perez(context, altitude[i], azimuth[i], dhi[i], dni[i], doy, &sky));
        double integral = horizontal_integral(sky, sin(altitude[i] * M_PI / 180), azimuth[i] * M_PI / 180,
                                              1e-7 * dhi[i]);
        double error = fabs(integral / dhi[i] - 1);
        if (error > worst) worst = error, worst_hour = i;
        hours++;
        pvacc_sky_destroy(sky);
    }
    printf("  %d daylight hours, bins 1..8:", hours);
    for (int b = 1; b <= 8; ++b) printf(" %d", bins[b]);
    printf("; gradation clamped in %d; worst |integral / DHI - 1| %.2e (record %d)\n", clamped, worst, worst_hour + 1);
    for (int b = 1; b <= 8; ++b) assert_true(bins[b] > 0); /* every bin exercised */
    assert_true(worst <= 1e-6);
    pvacc_weather_destroy(w);
}

/* Literal parameters that would diverge at the horizon (a > 0, b > 0: a sun
 * 3 degrees high behind bright haze): the gradation is held below 6 degrees,
 * the sky stays finite and is still scaled to DHI. */
static void diverging_gradation_is_held_near_the_horizon(void **state)
{
    (void)state;
    pvacc_perez_parameters p;
    ASSERT_OK(context, pvacc_perez_get_parameters(3, 50, 700, 172, &p));
    printf("  epsilon %.3f Delta %.3f bin %d a %.3f b %.3f\n", p.epsilon, p.delta, p.bin, p.a, p.b);
    assert_true(p.a > 0 && p.b > 0);
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_perez(context, 3, 180, 50, 700, 172, &sky));
    double low = pvacc_sky_radiance(sky, 0, -cos(1 * M_PI / 180), sin(1 * M_PI / 180));
    double held = pvacc_sky_radiance(sky, 0, -cos(6 * M_PI / 180), sin(6 * M_PI / 180));
    assert_true(isfinite(low) && low > 0);
    ASSERT_NEAR("radiance at 1 deg / at 6 deg (same gradation)", low / held,
                /* only the indicatrix differs: the angle to the sun */
                (1 + p.c * exp(p.d * 2 * M_PI / 180) + p.e * pow(cos(2 * M_PI / 180), 2)) /
                    (1 + p.c * exp(p.d * 3 * M_PI / 180) + p.e * pow(cos(3 * M_PI / 180), 2)),
                1e-9);
    ASSERT_NEAR("horizontal integral / DHI", horizontal_integral(sky, sin(3 * M_PI / 180), M_PI, 1e-8 * 50) / 50, 1,
                1e-6);
    ASSERT_NEAR("E_ref = DHI + DNI cos Z (disc mean)", pvacc_sky_reference_irradiance(sky),
                50 + 700 * sin(3 * M_PI / 180) * 0.5 * (1 + cos(0.2665 * M_PI / 180)), 1e-9);
    pvacc_sky_destroy(sky);
}

static void refusals_name_the_value(void **state)
{
    (void)state;
    pvacc_sky *sky = NULL;
    assert_int_equal(pvacc_sky_create_perez(context, -5, 0, 0, 300, 10, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "no light"));
    assert_int_equal(pvacc_sky_create_perez(context, 30, 0, -1, 300, 10, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "DHI -1"));
    assert_int_equal(pvacc_sky_create_perez(context, 30, 0, 10, 300, 367, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "367"));
    assert_null(sky);
    /* twilight: DNI dropped, DHI uniform */
    ASSERT_OK(context, pvacc_sky_create_perez(context, -2, 0, 12, 80, 10, &sky));
    ASSERT_NEAR("twilight E_ref = DHI", pvacc_sky_reference_irradiance(sky), 12, 1e-12);
    ASSERT_NEAR("twilight radiance = DHI / pi", pvacc_sky_radiance(sky, 0.3, 0.2, 0.5), 12 / M_PI, 1e-12);
    pvacc_sky_destroy(sky);
    /* the sun alone (DHI 0) */
    ASSERT_OK(context, pvacc_sky_create_perez(context, 30, 0, 0, 500, 10, &sky));
    ASSERT_NEAR("sun alone: E_ref", pvacc_sky_reference_irradiance(sky), 500 * 0.5 * 0.5 * (1 + cos(0.2665 * M_PI / 180)),
                1e-9);
    pvacc_sky_destroy(sky);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(clearness_bins_switch_at_their_edges),
        cmocka_unit_test(parameters_follow_the_papers_formulas),
        cmocka_unit_test(every_hour_integrates_to_dhi),
        cmocka_unit_test(diverging_gradation_is_held_near_the_horizon),
        cmocka_unit_test(refusals_name_the_value),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
