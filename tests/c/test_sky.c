/* test_sky.c - sky models and their deterministic integrals against the check
 * values of shared/cie-general-sky.md and an independent quadrature. */
#include "test_common.h"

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

static void check_values_type12(void **state)
{
    (void)state;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 30, 180, &sky));
    ASSERT_NEAR("type 12 E_ref/Lz (sun 30 deg)", pvacc_sky_reference_irradiance(sky), 6.39411, 5e-5);
    /* vertical planes facing the sun's azimuth (south) and away */
    ASSERT_NEAR("type 12 vertical towards sun / E_ref", pvacc_sky_open_accessibility(sky, 0, -1, 0), 1.23457, 2e-4);
    ASSERT_NEAR("type 12 vertical away / E_ref", pvacc_sky_open_accessibility(sky, 0, 1, 0), 0.39661, 2e-4);
    pvacc_sky_destroy(sky);
}

static void check_values_type1_and_moon_spencer(void **state)
{
    (void)state;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 1, 30, 0, &sky));
    ASSERT_NEAR("type 1 E_ref/Lz", pvacc_sky_reference_irradiance(sky), 2.44954, 5e-5);
    ASSERT_NEAR("type 1 vertical / horizontal", pvacc_sky_open_accessibility(sky, 1, 0, 0), 0.37918, 2e-4);
    pvacc_sky_destroy(sky);
    ASSERT_OK(context, pvacc_sky_create_moon_spencer(context, &sky));
    ASSERT_NEAR("Moon-Spencer E_ref/Lz = 7 pi / 9", pvacc_sky_reference_irradiance(sky), 7 * M_PI / 9, 1e-9);
    ASSERT_NEAR("Moon-Spencer vertical / horizontal", pvacc_sky_open_accessibility(sky, 0, 1, 0),
                (M_PI / 6 + 4.0 / 9) / (7 * M_PI / 9), 2e-4);
    pvacc_sky_destroy(sky);
}

/* The library's open-plane integral against the reference quadrature in the
 * frame of the normal, for every CIE type and several orientations. */
static void open_planes_match_reference_quadrature(void **state)
{
    (void)state;
    const double normals[][3] = {{0, 0, 1}, {1, 0, 0}, {0, -1, 0}, {0.5, -0.5, 0.7071}, {0.3, 0.2, -0.93}};
    double worst = 0;
    for (int type = 1; type <= 15; ++type) {
        ref_cie_sky reference = {type, {0, 0, 0}};
        ref_sun_direction(35, 200, reference.sun);
        pvacc_sky *sky;
        ASSERT_OK(context, pvacc_sky_create_cie(context, type, 35, 200, &sky));
        double up[3] = {0, 0, 1};
        double e_ref = ref_open_irradiance(ref_cie_radiance, &reference, up, 8);
        if (fabs(e_ref - pvacc_sky_reference_irradiance(sky)) > 2e-5 * e_ref)
            fail_msg("type %d: E_ref %.7f vs reference %.7f", type, pvacc_sky_reference_irradiance(sky), e_ref);
        for (size_t i = 0; i < sizeof normals / sizeof normals[0]; ++i) {
            double n[3], l = sqrt(normals[i][0] * normals[i][0] + normals[i][1] * normals[i][1] +
                                  normals[i][2] * normals[i][2]);
            for (int k = 0; k < 3; ++k) n[k] = normals[i][k] / l;
            double exact = ref_open_irradiance(ref_cie_radiance, &reference, n, 8) / e_ref;
            double got = pvacc_sky_open_accessibility(sky, n[0], n[1], n[2]);
            double err = fabs(got - exact);
            if (err > worst) worst = err;
            if (err > 5e-4) fail_msg("type %d normal %zu: open Acc %.6f vs reference %.6f", type, i, got, exact);
        }
        pvacc_sky_destroy(sky);
    }
    printf("  worst |E_open/E_ref - reference| over 15 types x 5 normals: %.2e\n", worst);
}

static void sun_at_horizon_and_zenith_are_ordinary(void **state)
{
    (void)state;
    for (int type = 1; type <= 15; ++type) {
        const double altitudes[] = {0, 1, 45, 89, 90};
        for (int a = 0; a < 5; ++a) {
            pvacc_sky *sky;
            ASSERT_OK(context, pvacc_sky_create_cie(context, type, altitudes[a], 123, &sky));
            double e = pvacc_sky_reference_irradiance(sky);
            if (!(isfinite(e) && e > 0)) fail_msg("type %d altitude %g: E_ref %g", type, altitudes[a], e);
            double l = pvacc_sky_radiance(sky, 0, 1, 1e-9);
            if (!(isfinite(l) && l > 0)) fail_msg("type %d altitude %g: horizon radiance %g", type, altitudes[a], l);
            pvacc_sky_destroy(sky);
        }
    }
}

static void bad_sky_input_is_refused_with_a_message(void **state)
{
    (void)state;
    pvacc_sky *sky = (pvacc_sky *)0x1;
    assert_int_equal(pvacc_sky_create_cie(context, 16, 30, 0, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_null(sky);
    assert_non_null(strstr(pvacc_context_last_error(context), "unknown sky type 16"));
    assert_int_equal(pvacc_sky_create_cie(context, 0, 30, 0, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sky_create_cie(context, 12, -0.5, 0, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "below the horizon"));
    assert_int_equal(pvacc_sky_create_cie(context, 12, NAN, 0, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    assert_int_equal(pvacc_sky_set_ground_albedo(sky, 1.5), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sky_set_ground_albedo(sky, NAN), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_sky_set_sun_beam(sky, -3, 0, 1), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "below the horizon"));
    pvacc_sky_destroy(sky);
    const float map[4] = {1, -1, 1, 1};
    assert_int_equal(pvacc_sky_create_tabulated(context, map, 2, 2, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "row 0, column 1"));
}

static void tabulated_uniform_map_is_the_uniform_dome(void **state)
{
    (void)state;
    enum { W = 64, H = 32 };
    float map[W * H];
    for (int i = 0; i < W * H; ++i) map[i] = i < W * H / 2 ? 1.0f : 0.0f;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_tabulated(context, map, W, H, &sky));
    ASSERT_NEAR("tabulated dome E_ref = pi", pvacc_sky_reference_irradiance(sky), M_PI, 1e-9);
    ASSERT_NEAR("tabulated dome, 60 deg tilt", pvacc_sky_open_accessibility(sky, sin(M_PI / 3), 0, cos(M_PI / 3)),
                0.75, 2e-3);
    pvacc_sky_destroy(sky);
}

static void albedo_and_beam_change_the_reference(void **state)
{
    (void)state;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    ASSERT_OK(context, pvacc_sky_set_ground_albedo(sky, 0.2));
    /* A vertical plane: half the sky plus half of the ground (rho E_h / pi * pi / 2). */
    ASSERT_NEAR("uniform + albedo 0.2, vertical", pvacc_sky_open_accessibility(sky, 1, 0, 0), 0.5 + 0.2 * 0.5, 1e-12);
    ASSERT_OK(context, pvacc_sky_set_sun_beam(sky, 30, 180, 2.0));
    /* E_ref = pi + 2 pi sin 30 <cos theta> over the 0.533 deg disc, whose mean
     * cosine about its centre is (1 + cos 0.2665 deg) / 2. */
    double disc = (1 + cos(0.2665 * M_PI / 180)) / 2;
    ASSERT_NEAR("beam ratio 2 at 30 deg: E_ref", pvacc_sky_reference_irradiance(sky), M_PI + 2 * M_PI * 0.5 * disc,
                1e-9);
    pvacc_sky_destroy(sky);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(check_values_type12),
        cmocka_unit_test(check_values_type1_and_moon_spencer),
        cmocka_unit_test(open_planes_match_reference_quadrature),
        cmocka_unit_test(sun_at_horizon_and_zenith_are_ordinary),
        cmocka_unit_test(bad_sky_input_is_refused_with_a_message),
        cmocka_unit_test(tabulated_uniform_map_is_the_uniform_dome),
        cmocka_unit_test(albedo_and_beam_change_the_reference),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
