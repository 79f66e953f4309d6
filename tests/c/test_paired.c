/* test_paired.c - paired tiles (pvacc_job_set_paired_tiles): on the floor of
 * a black well under the uniform sky, whose every point has an exact value
 * (the differential-element view factor), the paired estimates must stay
 * unbiased with honest error bars, texels and cells alike, over seeds, at
 * fixed counts and adaptive; the lever must work (smaller texel errors at
 * the same samples, fewer rays at the same target); cell targets and the
 * caller's flags must keep cells unpaired where they say; and nothing may
 * depend on the thread count. */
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

/* 32 x 32 points in four cells (quadrants) on the floor of a 1 x 1 well of
 * depth 0.25: grid lines a cell's tiles do not follow. */
enum { G = 32, N = G * G, CELLS = 4, SEEDS = 12 };
static const double DEPTH = 0.25;
static double positions[3 * N], normals[3 * N], weights[N], exact[N], cell_exact[CELLS];
static uint32_t cells[N];

static void floor_points(void)
{
    for (int c = 0; c < CELLS; ++c) cell_exact[c] = 0;
    for (int i = 0; i < N; ++i) {
        double x = (i % G + 0.5) / G, y = (i / G + 0.5) / G;
        positions[3 * i] = x, positions[3 * i + 1] = y, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        weights[i] = 1.0 / N;
        cells[i] = (uint32_t)((x > 0.5) + 2 * (y > 0.5));
        exact[i] = ref_point_view_factor(1, 1, DEPTH, x, y);
        cell_exact[cells[i]] += exact[i] * 4 / N;
    }
}

typedef struct run_result {
    double acc[N], se[N];
    pvacc_cell_result cell[CELLS];
    uint32_t samples[N];
    pvacc_job_stats stats;
} run_result;

/* An adaptive run's target per texel (0: 256 samples each), its cells'
 * target (0: none set) and which points may pair (NULL: all). */
static double run_target, run_cell_target;
static const uint8_t *run_may_pair;

static void run(const pvacc_scene *scene, uint32_t factor, uint64_t seed, uint32_t threads, run_result *out)
{
    pvacc_points points = {N, positions, normals, weights, cells, NULL, CELLS};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 256;
    if (run_target > 0) settings.samples = 0, settings.target_stderr = run_target;
    settings.seed = seed;
    settings.threads = threads;
    settings.extreme_refinement = 0;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_set_paired_tiles(job, factor));
    if (run_cell_target > 0) {
        double targets[CELLS];
        for (int c = 0; c < CELLS; ++c) targets[c] = run_cell_target;
        ASSERT_OK(context, pvacc_job_set_cell_targets(job, targets));
    }
    if (run_may_pair) ASSERT_OK(context, pvacc_job_set_point_pairing(job, run_may_pair));
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_point_results(job, out->acc, out->se, NULL, NULL, out->samples));
    ASSERT_OK(context, pvacc_job_get_cell_results(job, out->cell));
    ASSERT_OK(context, pvacc_job_get_stats(job, &out->stats));
    pvacc_job_destroy(job);
}

/* Paired against every point on its own over SEEDS seeds (first_seed on),
 * against the exact values: texel z, texel errors, cell z (each within 4
 * sigma, and within the cell target where one is set), cell errors and rays,
 * with the checks both modes share; the caller checks the lever. */
typedef struct seeds_tally {
    double texel_rms_z, beyond4, plain_beyond4, error_ratio, ray_ratio, cell_rms_z, references, over_target;
} seeds_tally;

static void over_seeds(const pvacc_scene *scene, uint64_t first_seed, seeds_tally *out)
{
    static run_result paired, plain;
    double z2 = 0, var_paired = 0, var_plain = 0, cell_z2 = 0, cell_sum[CELLS] = {0}, cell_reported[CELLS] = {0};
    uint64_t rays_paired = 0, rays_plain = 0;
    memset(out, 0, sizeof *out);
    for (int seed = 0; seed < SEEDS; ++seed) {
        run(scene, 4, first_seed + seed, 2, &paired);
        run(scene, 0, first_seed + seed, 2, &plain);
        rays_paired += paired.stats.sky_rays + paired.stats.ground_rays;
        rays_plain += plain.stats.sky_rays + plain.stats.ground_rays;
        for (int i = 0; i < N; ++i) {
            double z = (paired.acc[i] - exact[i]) / paired.se[i];
            z2 += z * z, out->beyond4 += fabs(z) > 4;
            out->plain_beyond4 += fabs(plain.acc[i] - exact[i]) > 4 * plain.se[i];
            var_paired += (paired.acc[i] - exact[i]) * (paired.acc[i] - exact[i]);
            var_plain += (plain.acc[i] - exact[i]) * (plain.acc[i] - exact[i]);
            out->references += run_target == 0 && paired.samples[i] > 256;
            out->over_target += run_target > 0 && paired.se[i] > 1.5 * run_target;
        }
        for (int c = 0; c < CELLS; ++c) {
            double d = paired.cell[c].acc_mean - cell_exact[c], z = d / paired.cell[c].acc_mean_stderr;
            if (fabs(z) > 4)
                fail_msg("seed %d cell %d: %.6f +- %.6f against the exact %.6f (%.1f sigma)", seed, c,
                         paired.cell[c].acc_mean, paired.cell[c].acc_mean_stderr, cell_exact[c], z);
            if (run_cell_target > 0 && paired.cell[c].acc_mean_stderr > run_cell_target)
                fail_msg("seed %d cell %d: sigma %.5f above its target %.5f", seed, c,
                         paired.cell[c].acc_mean_stderr, run_cell_target);
            cell_z2 += z * z, cell_sum[c] += d;
            cell_reported[c] += paired.cell[c].acc_mean_stderr * paired.cell[c].acc_mean_stderr;
        }
    }
    out->texel_rms_z = sqrt(z2 / (SEEDS * N)), out->cell_rms_z = sqrt(cell_z2 / (SEEDS * CELLS));
    out->error_ratio = sqrt(var_paired / var_plain), out->ray_ratio = (double)rays_paired / rays_plain;
    printf("  %d seeds: texels RMS z %.3f, %.0f beyond 4 sigma of %d (each on its own: %.0f); cells RMS z %.3f (%d)\n",
           SEEDS, out->texel_rms_z, out->beyond4, SEEDS * N, out->plain_beyond4, out->cell_rms_z, SEEDS * CELLS);
    printf("  RMS texel error paired / plain %.3f at %.2fx the rays: %.2fx the rays at equal error\n", out->error_ratio,
           out->ray_ratio, out->ray_ratio * out->error_ratio * out->error_ratio);
    /* error bars that cover the error, neither far too small nor far too large: from 16 batches they are
     * t-distributed with 15 degrees of freedom, RMS z 1.074 and 14 of 12288 beyond 4 expected */
    assert_true(out->texel_rms_z > 0.8 && out->texel_rms_z < 1.15);
    assert_true(out->beyond4 <= 2 * 14.3);
    assert_true(out->cell_rms_z > 0.6 && out->cell_rms_z < 1.4);
    /* unbiased: each cell's mean error over the seeds within 4 of its standard errors */
    for (int c = 0; c < CELLS; ++c) {
        double mean = cell_sum[c] / SEEDS, spread = sqrt(cell_reported[c] / SEEDS / SEEDS);
        if (fabs(mean) > 4 * spread)
            fail_msg("cell %d: mean error %.2g over %d seeds, sigma %.2g", c, mean, SEEDS, spread);
    }
}

static void unbiased_and_honest_over_seeds(void **state)
{
    (void)state;
    floor_points();
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    seeds_tally t;
    over_seeds(scene, 100, &t);
    printf("  references %.1f %%\n", 100.0 * t.references / (SEEDS * N));
    /* the lever: texel errors well below those of every point on its own, for few more rays */
    assert_true(t.error_ratio < 0.85);
    assert_true(t.ray_ratio < 1.6);
    pvacc_scene_destroy(scene);
}

/* Adaptive tiles: each reference's run sized for its members' paired
 * variance, as the tiles before measured it.  Over seeds, against exact
 * values: unbiased, honest, each cell within its target, and fewer rays
 * than every point on its own at the same target for errors about as small. */
static void adaptive_tiles_unbiased_and_honest(void **state)
{
    (void)state;
    floor_points();
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    run_target = 0.01, run_cell_target = 0.004;
    seeds_tally t;
    over_seeds(scene, 300, &t);
    printf("  target 0.01: %.1f %% of the texels above 1.5x the target\n", 100 * t.over_target / (SEEDS * N));
    /* the lever: the errors at the same target are smaller (0.64x at 0.80x
     * the rays: 0.33x the rays at equal error; 0.61x when each point chose its
     * own classification, whose table of its own left pairing little to share,
     * before the tile's ball reached 8 spacings and counted the points it
     * serves, choose_reuse); on roofs (docs/performance.md) the members also
     * save rays */
    assert_true(t.ray_ratio < 1.3);
    assert_true(t.ray_ratio * t.error_ratio * t.error_ratio < 0.85);
    assert_true(t.over_target < 0.1 * SEEDS * N);
    run_target = run_cell_target = 0;
    pvacc_scene_destroy(scene);
}

/* The error bar of a cell from its points' alone, as when no tile adds covariance. */
static double independent_cell_stderr(const run_result *r, int c)
{
    double w = 0, v = 0;
    for (int i = 0; i < N; ++i)
        if ((int)cells[i] == c) w += weights[i], v += weights[i] * weights[i] * r->se[i] * r->se[i];
    return sqrt(v) / w;
}

/* A cell target that the points' own errors already use up leaves the cell
 * unpaired, and so does a caller's "on its own": no covariance in any cell's
 * error bar.  A looser target lets the tiles pair (their covariance shows),
 * within it. */
static void cell_targets_and_pairing_flags(void **state)
{
    (void)state;
    floor_points();
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    static run_result r;
    static uint8_t none[N];
    static run_result plain;
    run_target = 0.01;
    run(scene, 0, 5, 2, &plain);
    /* the cells' means from 256 points each at 0.01: 0.000625; a target of 0.0007 leaves no room: the job
     * runs as without tiles, bitwise */
    run_cell_target = 0.0007;
    run(scene, 4, 5, 2, &r);
    for (int c = 0; c < CELLS; ++c)
        assert_float_equal(r.cell[c].acc_mean_stderr, independent_cell_stderr(&r, c), 1e-12);
    assert_memory_equal(r.acc, plain.acc, sizeof r.acc);
    assert_memory_equal(r.se, plain.se, sizeof r.se);
    run_cell_target = 0.004;
    run_may_pair = none;
    run(scene, 4, 5, 2, &r);
    for (int c = 0; c < CELLS; ++c)
        assert_float_equal(r.cell[c].acc_mean_stderr, independent_cell_stderr(&r, c), 1e-12);
    run_may_pair = NULL;
    run(scene, 4, 5, 2, &r);
    double excess = 0;
    for (int c = 0; c < CELLS; ++c) {
        excess += r.cell[c].acc_mean_stderr - independent_cell_stderr(&r, c);
        assert_true(r.cell[c].acc_mean_stderr <= run_cell_target);
    }
    printf("  cells' error bars with the tiles' covariance: %.2g more on average\n", excess / CELLS);
    assert_true(excess > 0);
    run_target = run_cell_target = 0;
    pvacc_scene_destroy(scene);
}

static void thread_count_does_not_matter(void **state)
{
    (void)state;
    floor_points();
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    static run_result one, two;
    for (int adaptive = 0; adaptive < 2; ++adaptive) {
        run_target = adaptive ? 0.01 : 0, run_cell_target = adaptive ? 0.004 : 0;
        run(scene, adaptive ? 4 : 8, 7, 1, &one);
        run(scene, adaptive ? 4 : 8, 7, 2, &two);
        assert_memory_equal(one.acc, two.acc, sizeof one.acc);
        assert_memory_equal(one.se, two.se, sizeof one.se);
        assert_memory_equal(one.samples, two.samples, sizeof one.samples);
        for (int c = 0; c < CELLS; ++c) {
            assert_memory_equal(&one.cell[c].acc_mean, &two.cell[c].acc_mean, sizeof(double));
            assert_memory_equal(&one.cell[c].acc_mean_stderr, &two.cell[c].acc_mean_stderr, sizeof(double));
        }
    }
    run_target = run_cell_target = 0;
    pvacc_scene_destroy(scene);
}

/* Points that share their normal with no neighbour (a curved surface) have
 * nothing to pair with: each is estimated as without tiles, bitwise, at no
 * extra cost. */
static void points_alone_cost_nothing_extra(void **state)
{
    (void)state;
    floor_points();
    for (int i = 0; i < N; ++i) { /* a dome's normals: each its own */
        double x = positions[3 * i] - 0.5, y = positions[3 * i + 1] - 0.5;
        normals[3 * i] = 0.3 * x, normals[3 * i + 1] = 0.3 * y, normals[3 * i + 2] = 1;
    }
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    static run_result paired, plain;
    run(scene, 8, 3, 2, &paired);
    run(scene, 0, 3, 2, &plain);
    assert_memory_equal(paired.acc, plain.acc, sizeof plain.acc);
    assert_memory_equal(paired.se, plain.se, sizeof plain.se);
    assert_int_equal(paired.stats.sky_rays + paired.stats.ground_rays, plain.stats.sky_rays + plain.stats.ground_rays);
    floor_points(); /* the flat floor again for the other tests */
    pvacc_scene_destroy(scene);
}

static void only_where_it_holds(void **state)
{
    (void)state;
    floor_points();
    pvacc_scene *scene = ref_well_scene(context, 1, 1, DEPTH, 1, NULL);
    pvacc_points points = {N, positions, normals, weights, cells, NULL, CELLS};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    pvacc_job *job;
    settings.samples = 64;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    assert_int_equal(pvacc_job_set_paired_tiles(job, PVACC_MAX_PAIR_FACTOR + 1), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    pvacc_job_destroy(job);
    settings.target_stderr = 0.01; /* adaptive: its tiles sized by their references */
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_set_paired_tiles(job, 4));
    double bad[CELLS] = {0.001, -0.001, 0.001, 0.001};
    assert_int_equal(pvacc_job_set_cell_targets(job, bad), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "cell 1"));
    bad[1] = NAN;
    assert_int_equal(pvacc_job_set_cell_targets(job, bad), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_job_set_cell_targets(job, NULL), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_job_set_point_pairing(job, NULL), PVACC_ERROR_INVALID_ARGUMENT);
    ASSERT_OK(context, pvacc_job_set_paired_tiles(job, 0));
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(unbiased_and_honest_over_seeds),
        cmocka_unit_test(adaptive_tiles_unbiased_and_honest),
        cmocka_unit_test(cell_targets_and_pairing_flags),
        cmocka_unit_test(thread_count_does_not_matter),
        cmocka_unit_test(points_alone_cost_nothing_extra),
        cmocka_unit_test(only_where_it_holds),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
