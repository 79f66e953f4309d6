/* test_wall.c - a horizontal point beside a long wall rising to elevation
 * alpha (DESIGN.md 5.3).  The infinite wall gives Acc = (1 + cos alpha)/2; we
 * build a finite wall 2L long and check the estimate against the exact finite
 * value (Lambert's contour formula) and state the finite-length budget. */
#include "test_common.h"

static void long_wall(void **state)
{
    (void)state;
    pvacc_context *context;
    pvacc_sky *sky;
    ASSERT_OK(NULL, pvacc_context_create(&context));
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    const double alphas[] = {15, 30, 60};
    const double distance = 1, half_length = 400;
    for (int a = 0; a < 3; ++a) {
        double height = distance * tan(alphas[a] * M_PI / 180);
        double wall[4][3] = {{-half_length, distance, 0}, {half_length, distance, 0},
                             {half_length, distance, height}, {-half_length, distance, height}};
        pvacc_scene *scene;
        ASSERT_OK(context, pvacc_scene_create(context, &scene));
        ref_add_quad(scene, "wall", wall);
        ASSERT_OK(context, pvacc_scene_commit(scene));
        /* The point stands for a 1 m PV face: that, not the 800 m wall, sets
         * the ray-origin offset (the default, the scene's half extent, would
         * lift the origin by 0.8 mm and bias Acc by ~1e-4 here). */
        double position[3] = {0, 0, 0}, normal[3] = {0, 0, 1}, size = 1;
        pvacc_points points = {1, position, normal, NULL, NULL, &size, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.samples = 1 << 18;
        double acc, se;
        ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, &acc, &se, NULL));
        double finite = 1 - ref_polygon_view_factor(position, normal, &wall[0][0], 4);
        double infinite = (1 + cos(alphas[a] * M_PI / 180)) / 2;
        char label[96];
        snprintf(label, sizeof label, "wall alpha %2.0f: estimate vs finite wall", alphas[a]);
        ASSERT_MC(label, acc, se, finite, 5e-4);
        snprintf(label, sizeof label, "wall alpha %2.0f: finite (L = %g D) vs infinite", alphas[a], half_length);
        ASSERT_NEAR(label, finite, infinite, 1e-6);
        snprintf(label, sizeof label, "wall alpha %2.0f: estimate vs infinite, 4 sigma + budget", alphas[a]);
        ASSERT_NEAR(label, acc, infinite, 4 * se + 1e-6);
        pvacc_scene_destroy(scene);
    }
    pvacc_sky_destroy(sky);
    pvacc_context_destroy(context);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(long_wall)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
