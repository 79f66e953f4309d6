/* test_well.c - the recessed cell (DESIGN.md 5.2): a horizontal 1 x 1 cell at
 * the bottom of a black 1 x 1 x c well under the uniform sky.  The cell mean
 * is compared with the mean of the exact pointwise view factor over the same
 * points (Monte Carlo error only), that mean with Hottel's closed form
 * (discretisation budget, deterministic), and single points with the
 * differential-element formula. */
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

enum { G = 16, N = G * G };

static void cell_mean_against_hottel(double depth, pvacc_sampler sampler)
{
    pvacc_scene *scene = ref_well_scene(context, 1, 1, depth, 1, NULL);
    static double positions[3 * N], normals[3 * N], weights[N], acc[N], se[N];
    double grid_exact = 0;
    for (int i = 0; i < N; ++i) {
        double x = (i % G + 0.5) / G, y = (i / G + 0.5) / G;
        positions[3 * i] = x, positions[3 * i + 1] = y, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        weights[i] = 1.0 / N;
        grid_exact += ref_point_view_factor(1, 1, depth, x, y) / N;
    }
    pvacc_points points = {N, positions, normals, weights, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = sampler;
    settings.samples = 256;
    settings.seed = 11;
    pvacc_cell_result cell;
    ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, acc, se, &cell));
    double hottel = ref_parallel_rectangles(1, 1, depth);
    char label[96];
    snprintf(label, sizeof label, "well c=%.2f %s cell mean vs exact grid mean", depth,
             sampler == PVACC_SAMPLER_COSINE ? "cosine" : "stratified");
    ASSERT_MC(label, cell.acc_mean, cell.acc_mean_stderr, grid_exact, 0.002);
    /* 16 x 16 midpoint rule of a smooth function: budget 2e-3 (printed). */
    snprintf(label, sizeof label, "well c=%.2f 16x16 grid mean vs Hottel", depth);
    ASSERT_NEAR(label, grid_exact, hottel, 2e-3);
    snprintf(label, sizeof label, "well c=%.2f cell mean vs Hottel (4 sigma + budget)", depth);
    ASSERT_NEAR(label, cell.acc_mean, hottel, 4 * cell.acc_mean_stderr + 2e-3);
    assert_true(cell.acc_min < cell.acc_mean && cell.acc_mean < cell.acc_max);
    pvacc_scene_destroy(scene);
}

static void hottel_closed_form(void **state)
{
    (void)state;
    ASSERT_NEAR("Hottel F(1,1,1) (DESIGN.md 5.2)", ref_parallel_rectangles(1, 1, 1), 0.199825, 1e-6);
}

static void well_depth_1(void **state)
{
    (void)state;
    cell_mean_against_hottel(1.0, PVACC_SAMPLER_COSINE);
    cell_mean_against_hottel(1.0, PVACC_SAMPLER_COSINE_STRATIFIED);
}

static void well_depth_half(void **state)
{
    (void)state;
    cell_mean_against_hottel(0.5, PVACC_SAMPLER_COSINE_STRATIFIED);
}

static void well_depth_quarter(void **state)
{
    (void)state;
    cell_mean_against_hottel(0.25, PVACC_SAMPLER_COSINE_STRATIFIED);
}

/* Centre (the maximum) and near-corner (the minimum) points. */
static void centre_and_corner_points(void **state)
{
    (void)state;
    const double depths[] = {1.0, 0.5};
    for (int d = 0; d < 2; ++d) {
        pvacc_scene *scene = ref_well_scene(context, 1, 1, depths[d], 1, NULL);
        const double eps = 1e-3;
        double positions[] = {0.5, 0.5, 0, eps, eps, 0, 1 - eps, 0.5, 0};
        double normals[] = {0, 0, 1, 0, 0, 1, 0, 0, 1};
        pvacc_points points = {3, positions, normals, NULL, NULL, NULL, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.samples = 1 << 16;
        double acc[3], se[3];
        ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, acc, se, NULL));
        const char *names[] = {"centre", "corner (1e-3 inside)", "edge midpoint (1e-3 inside)"};
        for (int i = 0; i < 3; ++i) {
            double exact = ref_point_view_factor(1, 1, depths[d], positions[3 * i], positions[3 * i + 1]);
            char label[96];
            snprintf(label, sizeof label, "well c=%.1f %s", depths[d], names[i]);
            ASSERT_MC(label, acc[i], se[i], exact, 1e-3);
        }
        pvacc_scene_destroy(scene);
    }
}

/* Footprints: a 4 x 4 grid of points, each standing for its quarter-square
 * texel (two triangles), reads the exact area mean - Hottel - with no
 * discretisation budget, where the same points at the texel centres are a
 * midpoint rule off by many sigma. */
static void footprints_give_the_area_mean(void **state)
{
    (void)state;
    enum { S = 4, M = S * S };
    const double depth = 0.5;
    pvacc_scene *scene = ref_well_scene(context, 1, 1, depth, 1, NULL);
    double positions[3 * M], normals[3 * M], weights[M], triangles[9 * 2 * M];
    uint64_t first[M + 1];
    double midpoint = 0;
    for (int i = 0; i < M; ++i) {
        double x0 = (double)(i % S) / S, y0 = (double)(i / S) / S, t = 1.0 / S;
        positions[3 * i] = x0 + t / 2, positions[3 * i + 1] = y0 + t / 2, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        weights[i] = t * t;
        midpoint += ref_point_view_factor(1, 1, depth, x0 + t / 2, y0 + t / 2) / M;
        const double quad[2][9] = {{x0, y0, 0, x0 + t, y0, 0, x0 + t, y0 + t, 0},
                                   {x0, y0, 0, x0 + t, y0 + t, 0, x0, y0 + t, 0}};
        memcpy(triangles + 18 * i, quad, sizeof quad);
        first[i] = 2 * (uint64_t)i;
    }
    first[M] = 2 * M;
    pvacc_points points = {M, positions, normals, weights, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 4096;
    settings.seed = 5;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_set_point_footprints(job, first, triangles));
    ASSERT_OK(context, pvacc_job_run(job));
    pvacc_cell_result cell;
    ASSERT_OK(context, pvacc_job_get_cell_results(job, &cell));
    pvacc_job_destroy(job);
    double hottel = ref_parallel_rectangles(1, 1, depth);
    ASSERT_MC("well c=0.5, 4x4 footprints, cell mean vs Hottel (no budget)", cell.acc_mean, cell.acc_mean_stderr,
              hottel, 2e-3);
    printf("  the same 16 points as centres: midpoint rule %.5f, %.1f sigma from Hottel %.5f\n", midpoint,
           (midpoint - hottel) / cell.acc_mean_stderr, hottel);
    assert_true(fabs(midpoint - hottel) > 5 * cell.acc_mean_stderr); /* the test can tell the two apart */
    /* bad footprints are refused, naming the point */
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    first[3] = first[2];
    assert_int_equal(pvacc_job_set_point_footprints(job, first, triangles), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "point 2"));
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
}

/* The occluder bounds integrate the well's opening exactly and sample only
 * the rest, mostly walls.  At draft effort every sample of a point can hit a
 * wall while the cells along the rim still see some sky: such a point must not
 * report sigma 0 (certainty) with an error of 0.06; its error bar must be at
 * least that of a rare event missed.  Before this was mended, 30 of the 3200
 * points here reported sigma 0 (bench/calibration.py's draft well). */
static void no_false_certainty_when_every_sample_is_blocked(void **state)
{
    (void)state;
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
    enum { S = 8, M = S * S, SEEDS = 50 };
    double positions[3 * M], normals[3 * M], acc[M], se[M], exact[M];
    for (int i = 0; i < M; ++i) {
        positions[3 * i] = (i % S + 0.5) / S, positions[3 * i + 1] = (i / S + 0.5) / S, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        exact[i] = ref_point_view_factor(1, 1, 1, positions[3 * i], positions[3 * i + 1]);
    }
    pvacc_points points = {M, positions, normals, NULL, NULL, NULL, 1};
    int certain = 0, far = 0, total = 0;
    double worst = 0;
    for (int seed = 1; seed <= SEEDS; ++seed) {
        pvacc_settings settings; /* the draft preset */
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.target_stderr = 0.02, settings.min_samples = 32, settings.max_samples = 512;
        settings.seed = (uint64_t)seed;
        ASSERT_OK(context, ref_run(context, scene, sky, &points, &settings, acc, se, NULL));
        for (int i = 0; i < M; ++i, ++total) {
            certain += !(se[i] > 0);
            double z = se[i] > 0 ? fabs(acc[i] - exact[i]) / se[i] : INFINITY;
            far += z > 4;
            if (z > worst) worst = z;
        }
    }
    printf("  draft, %d points: %d with sigma 0, %d beyond 4 sigma (worst %.1f sigma)\n", total, certain, far, worst);
    assert_int_equal(certain, 0);
    assert_true(far <= total / 200); /* a Gaussian would put about 0.2 of them there */
    pvacc_scene_destroy(scene);
}

/* The well's walls, seen from the floor, hold cells in which every ray from
 * every origin of a point hits one wall triangle: the occluder bounds solve
 * them (exact 0) under the uniform sky, as they solve the open opening, and
 * sample only the band between.  Over 4096 floor points at the preview target
 * the estimates stay unbiased against the closed form (a cell wrongly taken as
 * blocked along the rim would pull them low by many sigma) and their 2-sigma
 * coverage holds, for fewer samples than tracing every ray. */
static void walls_solved_as_blocked_stay_unbiased(void **state)
{
    (void)state;
    enum { S = 64, M = S * S };
    static double positions[3 * M], normals[3 * M], acc[M], se[M], exact[M];
    ref_floor_grid(S, positions, normals);
    for (int i = 0; i < M; ++i) exact[i] = ref_point_view_factor(1, 1, 1, positions[3 * i], positions[3 * i + 1]);
    pvacc_points points = {M, positions, normals, NULL, NULL, NULL, 1};
    const float v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
    const uint32_t tris[] = {0, 1, 2, 0, 2, 3, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    uint64_t samples[2];
    for (int bounds = 1; bounds >= 0; --bounds) {
        pvacc_scene *scene;
        uint32_t mesh;
        ASSERT_OK(context, pvacc_scene_create(context, &scene));
        ASSERT_OK(context, pvacc_scene_set_occluder_bounds(scene, bounds));
        ASSERT_OK(context, pvacc_scene_add_mesh(scene, "well", v, 8, tris, 10, &mesh));
        ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, NULL, NULL));
        ASSERT_OK(context, pvacc_scene_commit(scene));
        pvacc_settings settings; /* the preview preset */
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.target_stderr = 0.01, settings.min_samples = 64, settings.max_samples = 2048;
        settings.extreme_refinement = 0;
        settings.seed = 21;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, acc, se, NULL, NULL, NULL));
        pvacc_job_stats stats;
        ASSERT_OK(context, pvacc_job_get_stats(job, &stats));
        pvacc_job_destroy(job);
        samples[bounds] = stats.hemisphere_samples;
        double error = 0, variance = 0;
        int covered = 0;
        for (int i = 0; i < M; ++i) {
            error += acc[i] - exact[i], variance += se[i] * se[i];
            covered += fabs(acc[i] - exact[i]) <= 2 * se[i];
        }
        double z = error / sqrt(variance);
        printf("  bounds %s: %.0f samples per point, summed error %.2f sigma, 2-sigma coverage %.3f\n",
               bounds ? "on " : "off", (double)stats.hemisphere_samples / M, z, (double)covered / M);
        assert_true(fabs(z) < 4);
        assert_true(covered >= 0.93 * M && covered <= 0.975 * M);
        pvacc_scene_destroy(scene);
    }
    assert_true(samples[1] < samples[0]);
}

/* Under the uniform sky a flat, densely sampled floor's classification is
 * cheap against its 1024 rays, and a ball shared by its neighbours would
 * widen every wall's cone: its points get their own (estimator.c,
 * choose_reuse), nearly as tight as points that share no normal (which never
 * share a classification; the ball alone gave 1.66x their RMS sigma). */
static void dense_floor_classified_point_by_point(void **state)
{
    (void)state;
    enum { S = 64, M = S * S };
    static double positions[3 * M], normals[3 * M], acc[M], se[M], exact[M];
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 1, 1, NULL);
    double rms[2];
    for (int tilted = 0; tilted < 2; ++tilted) {
        ref_floor_grid(S, positions, normals);
        for (int i = 0; i < M; ++i) {
            /* tilted: each normal off by its own 1e-7 rad, so that no two points share one */
            if (tilted) normals[3 * i] = 1e-7 * sin(1.0 + i), normals[3 * i + 1] = 1e-7 * cos(3.0 * i);
            exact[i] = ref_point_view_factor(1, 1, 1, positions[3 * i], positions[3 * i + 1]);
        }
        pvacc_points points = {M, positions, normals, NULL, NULL, NULL, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.samples = 1024;
        settings.extreme_refinement = 0;
        settings.seed = 5;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, acc, se, NULL, NULL, NULL));
        pvacc_job_destroy(job);
        double error = 0, variance = 0;
        int covered = 0;
        for (int i = 0; i < M; ++i) {
            error += acc[i] - exact[i], variance += se[i] * se[i];
            covered += fabs(acc[i] - exact[i]) <= 2 * se[i];
        }
        rms[tilted] = sqrt(variance / M);
        double z = error / sqrt(variance);
        printf("  %s: RMS sigma %.5f, summed error %.2f sigma, 2-sigma coverage %.3f\n",
               tilted ? "no two normals alike" : "one normal         ", rms[tilted], z, (double)covered / M);
        assert_true(fabs(z) < 4);
        assert_true(covered >= 0.93 * M && covered <= 0.975 * M);
    }
    assert_true(rms[0] < 1.15 * rms[1]);
    pvacc_scene_destroy(scene);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(hottel_closed_form), cmocka_unit_test(well_depth_1),          cmocka_unit_test(well_depth_half),
        cmocka_unit_test(well_depth_quarter), cmocka_unit_test(centre_and_corner_points),
        cmocka_unit_test(footprints_give_the_area_mean), cmocka_unit_test(no_false_certainty_when_every_sample_is_blocked),
        cmocka_unit_test(walls_solved_as_blocked_stay_unbiased),
        cmocka_unit_test(dense_floor_classified_point_by_point),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
