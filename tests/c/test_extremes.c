/* test_extremes.c - numerics at the extremes: the well scaled by 1e-3 and 1e4
 * and moved 1e6 m from the origin (flattened and instanced), the sun on the
 * horizon and at the zenith, 1 and 10^6 samples per point, degenerate and
 * sliver occluders, and points on an edge shared by two triangles. */
#include "test_common.h"

static pvacc_context *context;
static pvacc_sky *sky;

static int setup(void **state)
{
    (void)state;
    if (pvacc_context_create(&context) != PVACC_OK) return -1;
    return pvacc_sky_create_uniform(context, &sky) == PVACC_OK ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    pvacc_sky_destroy(sky);
    pvacc_context_destroy(context);
    return 0;
}

enum { G = 12, N = G * G };

typedef struct well_result {
    double mean, stderr_mean, acc[N];
} well_result;

/* The 1 x 1 x 1 well under the uniform sky, placed by scale and offset; with
 * copies > 1 the mesh is instanced (further copies 3 m apart along x). */
static void run_well(double scale, const double offset[3], int copies, int pass_sizes, int bounds, well_result *out)
{
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_set_occluder_bounds(scene, bounds));
    const float v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
    const uint32_t tris[] = {0, 1, 2, 0, 2, 3, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    uint32_t mesh;
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "well", v, 8, tris, 10, &mesh));
    for (int c = 0; c < copies; ++c) {
        double m[12] = {scale, 0, 0, offset[0] + 3 * scale * c, 0, scale, 0, offset[1], 0, 0, scale, offset[2]};
        ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, m, NULL));
    }
    ASSERT_OK(context, pvacc_scene_commit(scene));
    pvacc_scene_info info;
    ASSERT_OK(context, pvacc_scene_get_info(scene, &info));
    assert_int_equal(info.embree_instance_count, copies > 1 ? copies : 0);
    static double positions[3 * N], normals[3 * N], sizes[N];
    for (int i = 0; i < N; ++i) {
        positions[3 * i] = offset[0] + scale * (i % G + 0.5) / G;
        positions[3 * i + 1] = offset[1] + scale * (i / G + 0.5) / G;
        positions[3 * i + 2] = offset[2];
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        sizes[i] = scale;
    }
    pvacc_points points = {N, positions, normals, NULL, NULL, pass_sizes ? sizes : NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
    settings.samples = 512;
    settings.seed = 5;
    pvacc_cell_result cell;
    double se[N];
    ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, out->acc, se, &cell));
    out->mean = cell.acc_mean;
    out->stderr_mean = cell.acc_mean_stderr;
    pvacc_scene_destroy(scene);
}

static void scale_and_distance_do_not_change_acc(void **state)
{
    (void)state;
    static well_result unit, other, unit_traced, other_traced;
    const double origin[3] = {0, 0, 0};
    run_well(1, origin, 1, 1, 1, &unit);
    run_well(1, origin, 1, 1, 0, &unit_traced);
    double exact = 0;
    for (int i = 0; i < N; ++i) exact += ref_point_view_factor(1, 1, 1, (i % G + 0.5) / G, (i / G + 0.5) / G) / N;
    ASSERT_MC("unit well, cell mean", unit.mean, unit.stderr_mean, exact, 0.002);
    const struct {
        const char *name;
        double scale, offset[3];
        int copies, sizes;
    } cases[] = {
        {"scale 1e-3", 1e-3, {0, 0, 0}, 1, 1},
        {"scale 1e4", 1e4, {0, 0, 0}, 1, 1},
        {"1e6 m from the origin", 1, {1e6, -1e6, 1e6}, 1, 1},
        {"1e6 m away, instanced x3", 1, {1e6, -1e6, 1e6}, 3, 1},
        {"1e6 m away, default offsets", 1, {1e6, 1e6, 0}, 1, 0},
        {"scale 1e-3, 1e6 m away", 1e-3, {1e6, 2e5, 3e2}, 1, 1},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        run_well(cases[c].scale, cases[c].offset, cases[c].copies, cases[c].sizes, 1, &other);
        run_well(cases[c].scale, cases[c].offset, cases[c].copies, cases[c].sizes, 0, &other_traced);
        double sigma = sqrt(unit.stderr_mean * unit.stderr_mean + other.stderr_mean * other.stderr_mean);
        char label[96];
        snprintf(label, sizeof label, "%s vs unit well", cases[c].name);
        ASSERT_MC(label, other.mean, sigma, unit.mean, 0.003);
        /* Tracing every ray, the same directions see the same scene: at most
         * a few grazing rays differ.  (With the occluder bounds, which cells
         * are known depends on the ray offsets, and so on the placement and
         * the sizes given: the same value, sampled differently.  A pure change
         * of scale or position keeps them.) */
        double worst = 0, worst_bounded = 0;
        for (int i = 0; i < N; ++i) {
            worst = fmax(worst, fabs(other_traced.acc[i] - unit_traced.acc[i]));
            worst_bounded = fmax(worst_bounded, fabs(other.acc[i] - unit.acc[i]));
        }
        printf("    largest per-point difference (same seed, same directions): %.2e traced, %.2e with the "
               "bounds\n", worst, worst_bounded);
        assert_true(worst <= 8.0 / 512);
        if (cases[c].copies == 1 && cases[c].sizes) assert_true(worst_bounded <= 8.0 / 512);
    }
}

static void sun_at_horizon_and_zenith(void **state)
{
    (void)state;
    const double altitudes[] = {0, 90};
    for (int a = 0; a < 2; ++a) {
        pvacc_sky *beam_sky;
        ASSERT_OK(context, pvacc_sky_create_cie(context, 12, altitudes[a], 180, &beam_sky));
        ASSERT_OK(context, pvacc_sky_set_sun_beam(beam_sky, altitudes[a], 180, 4.0));
        pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
        /* floor centre, and a vertical point facing the sun on the rim */
        double positions[] = {0.5, 0.5, 0, 0.5, -0.1, 0.5};
        double normals[] = {0, 0, 1, 0, -1, 0};
        pvacc_points points = {2, positions, normals, NULL, NULL, NULL, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = 4096;
        double acc[2], se[2];
        ASSERT_OK(context, ref_run(context, scene, beam_sky, &points, &settings, acc, se, NULL));
        for (int i = 0; i < 2; ++i)
            if (!isfinite(acc[i]) || !isfinite(se[i]) || acc[i] < 0)
                fail_msg("sun at %g deg: point %d gives %g +- %g", altitudes[a], i, acc[i], se[i]);
        char label[96];
        double open = pvacc_sky_open_accessibility(beam_sky, 0, -1, 0);
        snprintf(label, sizeof label, "sun %2.0f deg: vertical point facing it, open", altitudes[a]);
        ASSERT_MC(label, acc[1], se[1], open, 0.01);
        printf("  sun %2.0f deg: well floor centre Acc %.5f +- %.5f\n", altitudes[a], acc[0], se[0]);
        if (altitudes[a] == 90) { /* the beam reaches the floor: diffuse via the opening + all of the beam */
            double e_ref = pvacc_sky_reference_irradiance(beam_sky);
            assert_true(acc[0] > (e_ref - pvacc_sky_reference_irradiance(beam_sky) / 5) / e_ref);
        }
        pvacc_scene_destroy(scene);
        pvacc_sky_destroy(beam_sky);
    }
}

static void one_and_a_million_samples(void **state)
{
    (void)state;
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
    double position[3] = {0.5, 0.5, 0}, normal[3] = {0, 0, 1};
    pvacc_points points = {1, position, normal, NULL, NULL, NULL, 1};
    const pvacc_sampler samplers[] = {PVACC_SAMPLER_COSINE, PVACC_SAMPLER_COSINE_STRATIFIED,
                                      PVACC_SAMPLER_SKY_IMPORTANCE};
    double exact = ref_point_view_factor(1, 1, 1, 0.5, 0.5);
    for (int s = 0; s < 3; ++s) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = samplers[s];
        settings.samples = 1;
        double acc, se;
        ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, &acc, &se, NULL));
        printf("  sampler %d, 1 sample: %.4f +- %.4f (bound)\n", s + 1, acc, se);
        assert_true(isfinite(acc) && isfinite(se) && se > 0 && acc >= 0);
        settings.samples = 1000000;
        uint32_t used;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, &acc, &se, NULL, NULL, &used));
        pvacc_job_destroy(job);
        assert_true(used >= 1000000);
        char label[64];
        snprintf(label, sizeof label, "sampler %d, %u samples, well centre", s + 1, used);
        ASSERT_MC(label, acc, se, exact, 5e-4);
    }
    pvacc_scene_destroy(scene);
}

/* One sample per texel: each point's error is a mere bound, but a cell mean
 * over 256 texels still gets a usable error bar (from the texels' spread). */
static void one_sample_per_texel_cell_mean(void **state)
{
    (void)state;
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
    enum { M = 16, K = M * M };
    static double positions[3 * K], normals[3 * K];
    double exact = 0;
    for (int i = 0; i < K; ++i) {
        double x = (i % M + 0.5) / M, y = (i / M + 0.5) / M;
        positions[3 * i] = x, positions[3 * i + 1] = y, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        exact += ref_point_view_factor(1, 1, 1, x, y) / K;
    }
    pvacc_points points = {K, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 1;
    pvacc_cell_result cell;
    double acc[K], se[K];
    ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, acc, se, &cell));
    for (int i = 0; i < K; ++i) assert_true(isfinite(acc[i]) && se[i] > 0);
    /* a Bernoulli mean of 256 draws at p = 0.2: sigma = 0.025 */
    ASSERT_MC("1 sample per texel, cell mean of 256", cell.acc_mean, cell.acc_mean_stderr, exact, 0.04);
    pvacc_scene_destroy(scene);
}

static void degenerate_and_sliver_occluders(void **state)
{
    (void)state;
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    /* zero-area triangles (repeated and collinear vertices) right above the point,
     * and a sliver 1e-7 m wide and 2 m long 0.5 m above it */
    const float v[] = {0, 0, 0.3f, 0, 0, 0.3f, 0, 0, 0.3f, -1, 0, 0.4f, 0, 0, 0.4f, 1, 0, 0.4f,
                       -1, 0, 0.5f, 1, 0, 0.5f, 1, 1e-7f, 0.5f};
    const uint32_t t[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    uint32_t mesh;
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "junk", v, 9, t, 3, &mesh));
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, NULL, NULL));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    double position[3] = {0, 0, 0}, normal[3] = {0, 0, 1}, size = 1;
    pvacc_points points = {1, position, normal, NULL, NULL, &size, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE;
    settings.samples = 1 << 16;
    double acc, se;
    ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, &acc, &se, NULL));
    /* The sliver subtends < 1e-6 of the projected hemisphere. */
    ASSERT_NEAR("degenerate + sliver triangles overhead", acc, 1.0, 4 * se + 1e-6);
    pvacc_scene_destroy(scene);
}

static void points_on_a_shared_edge(void **state)
{
    (void)state;
    /* the floor's two triangles share the diagonal (0,0)-(1,1) */
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
    double positions[] = {0.25, 0.25, 0, 0.5, 0.5, 0, 0.8, 0.8, 0};
    double normals[] = {0, 0, 1, 0, 0, 1, 0, 0, 1};
    pvacc_points points = {3, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 1 << 15;
    double acc[3], se[3];
    ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, acc, se, NULL));
    for (int i = 0; i < 3; ++i) {
        char label[64];
        snprintf(label, sizeof label, "point on the shared diagonal (%.2f, %.2f)", positions[3 * i], positions[3 * i + 1]);
        ASSERT_MC(label, acc[i], se[i], ref_point_view_factor(1, 1, 1, positions[3 * i], positions[3 * i + 1]), 2e-3);
    }
    pvacc_scene_destroy(scene);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scale_and_distance_do_not_change_acc), cmocka_unit_test(sun_at_horizon_and_zenith),
        cmocka_unit_test(one_and_a_million_samples),            cmocka_unit_test(one_sample_per_texel_cell_mean),
        cmocka_unit_test(degenerate_and_sliver_occluders),
        cmocka_unit_test(points_on_a_shared_edge),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
