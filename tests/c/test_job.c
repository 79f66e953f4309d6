/* test_job.c - the job machinery: bitwise determinism across thread counts,
 * progress and prompt cancellation that leaves caller buffers untouched,
 * adaptive sampling, ray accounting, and bad input with clear messages. */
#include <time.h>

#include "test_common.h"

static pvacc_context *context;
static pvacc_sky *sky;
static pvacc_scene *well;

static int setup(void **state)
{
    (void)state;
    if (pvacc_context_create(&context) != PVACC_OK) return -1;
    if (pvacc_sky_create_cie(context, 12, 40, 150, &sky) != PVACC_OK) return -1;
    well = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    pvacc_scene_destroy(well);
    pvacc_sky_destroy(sky);
    pvacc_context_destroy(context);
    return 0;
}

/* count points on the well floor, the last few tilted, in 3 cells */
static void make_points(size_t count, double *positions, double *normals, uint32_t *cells)
{
    for (size_t i = 0; i < count; ++i) {
        double u = (i % 97 + 0.5) / 97, v = ((i * 31) % 89 + 0.5) / 89;
        positions[3 * i] = u, positions[3 * i + 1] = v, positions[3 * i + 2] = 0;
        normals[3 * i] = i % 5 == 0 ? 0.3 : 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        cells[i] = (uint32_t)(i % 3);
    }
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* A scene, sky and job released after their context (what Python's garbage
 * collector may do at exit): Embree releases the scene's memory then, and
 * must not report it to the freed context (under ASan, a use after free). */
static void objects_released_after_their_context(void **state)
{
    (void)state;
    pvacc_context *own;
    assert_int_equal(pvacc_context_create(&own), PVACC_OK);
    pvacc_scene *scene = ref_well_scene(own, 1, 1, 0.5, 1, NULL);
    pvacc_sky *dome;
    ASSERT_OK(own, pvacc_sky_create_uniform(own, &dome));
    double position[3] = {0.5, 0.5, 0}, normal[3] = {0, 0, 1};
    pvacc_points points = {1, position, normal, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 64;
    pvacc_job *job;
    ASSERT_OK(own, pvacc_job_create(own, scene, dome, &points, &settings, &job));
    ASSERT_OK(own, pvacc_job_run(job));
    pvacc_context_destroy(own);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(dome);
}

static void bitwise_identical_for_any_thread_count(void **state)
{
    (void)state;
    enum { N = 500 };
    static double positions[3 * N], normals[3 * N], acc[3][N], se[3][N];
    static uint32_t cells[N];
    make_points(N, positions, normals, cells);
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, 3};
    const uint32_t threads[3] = {1, 2, 8};
    const pvacc_sampler samplers[] = {PVACC_SAMPLER_COSINE, PVACC_SAMPLER_COSINE_STRATIFIED,
                                      PVACC_SAMPLER_SKY_IMPORTANCE};
    /* an adaptive run first (a point's run is sized by its neighbour's within
     * a chunk of the job's order), then each sampler at a fixed count */
    for (int s = -1; s < 3; ++s) {
        for (int t = 0; t < 3; ++t) {
            pvacc_settings settings;
            pvacc_settings_init(&settings);
            if (s < 0)
                settings.target_stderr = 0.01, settings.min_samples = 64, settings.max_samples = 2048;
            else
                settings.sampler = samplers[s], settings.samples = 128;
            settings.seed = 42;
            settings.threads = threads[t];
            ASSERT_OK(context, ref_run(context, well, sky, &points, &settings, acc[t], se[t], NULL));
        }
        assert_memory_equal(acc[0], acc[1], sizeof acc[0]);
        assert_memory_equal(acc[0], acc[2], sizeof acc[0]);
        assert_memory_equal(se[0], se[2], sizeof se[0]);
        if (s < 0)
            printf("  adaptive: 1, 2 and 8 threads give bitwise identical Acc and stderr\n");
        else
            printf("  sampler %d: 1, 2 and 8 threads give bitwise identical Acc and stderr\n", s + 1);
    }
    /* ... and another seed gives other numbers */
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 128;
    settings.seed = 43;
    ASSERT_OK(context, ref_run(context, well, sky, &points, &settings, acc[1], se[1], NULL));
    assert_memory_not_equal(acc[0], acc[1], sizeof acc[0]);
}

/* Under the uniform dome a dense floor's chunks choose, each for itself,
 * whether its points share a ball's open-sky classification or classify
 * alone (estimator.c, choose_reuse; test_well.c shows the choice made here):
 * a choice that leaked from one chunk to the next, whichever thread ran it,
 * would show as a difference between thread counts. */
static void bitwise_identical_for_any_thread_count_under_the_dome(void **state)
{
    (void)state;
    enum { S = 64, N = S * S };
    static double positions[3 * N], normals[3 * N], acc[3][N], se[3][N];
    ref_floor_grid(S, positions, normals);
    pvacc_points points = {N, positions, normals, NULL, NULL, NULL, 1};
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    pvacc_scene *deep = ref_well_scene(context, 1, 1, 1, 1, NULL);
    const uint32_t threads[3] = {1, 2, 8};
    for (int adaptive = 0; adaptive < 2; ++adaptive) {
        for (int t = 0; t < 3; ++t) {
            pvacc_settings settings;
            pvacc_settings_init(&settings);
            if (adaptive)
                settings.target_stderr = 0.003, settings.min_samples = 128, settings.max_samples = 8192;
            else
                settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED, settings.samples = 1024;
            settings.seed = 9;
            settings.threads = threads[t];
            ASSERT_OK(context, ref_run(context, deep, dome, &points, &settings, acc[t], se[t], NULL));
        }
        assert_memory_equal(acc[0], acc[1], sizeof acc[0]);
        assert_memory_equal(acc[0], acc[2], sizeof acc[0]);
        assert_memory_equal(se[0], se[1], sizeof se[0]);
        assert_memory_equal(se[0], se[2], sizeof se[0]);
        printf("  dome, %s: 1, 2 and 8 threads give bitwise identical Acc and stderr\n",
               adaptive ? "final's targets" : "1024 samples");
    }
    pvacc_scene_destroy(deep);
    pvacc_sky_destroy(dome);
}

static void cancel_is_prompt_and_leaves_buffers_untouched(void **state)
{
    (void)state;
    enum { N = 20000 };
    static double positions[3 * N], normals[3 * N], acc[N];
    static uint32_t cells[N];
    make_points(N, positions, normals, cells);
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, 3};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 1 << 14; /* ~3e8 rays: tens of seconds if not cancelled */
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, well, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_start(job));
    uint64_t done = 0, total = 0, previous = 0;
    double start = now();
    while (done < 20 && now() - start < 30) {
        pvacc_job_progress(job, &done, &total);
        assert_true(done >= previous); /* monotone */
        previous = done;
    }
    assert_int_equal(total, N);
    assert_true(done >= 20);
    double t0 = now();
    pvacc_job_cancel(job);
    assert_int_equal(pvacc_job_wait(job), PVACC_ERROR_CANCELLED);
    double latency = now() - t0;
    printf("  cancelled after %llu of %d points; wait returned in %.1f ms\n", (unsigned long long)done, N,
           1e3 * latency);
    assert_true(latency < 0.5);
    for (int i = 0; i < N; ++i) acc[i] = -123.0;
    pvacc_cell_result cell_results[3];
    memset(cell_results, 0x5a, sizeof cell_results);
    assert_int_equal(pvacc_job_get_point_results(job, acc, NULL, NULL, NULL, NULL), PVACC_ERROR_CANCELLED);
    assert_int_equal(pvacc_job_get_cell_results(job, cell_results), PVACC_ERROR_CANCELLED);
    for (int i = 0; i < N; ++i) assert_true(acc[i] == -123.0);
    for (size_t i = 0; i < sizeof cell_results; ++i) assert_int_equal(((unsigned char *)cell_results)[i], 0x5a);
    pvacc_job_destroy(job);
}

static void adaptive_sampling_spends_rays_where_needed(void **state)
{
    (void)state;
    /* An unobstructed horizontal point (beside the well, under the uniform dome,
     * cosine sampling: zero variance) and a point deep in the well's corner. */
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    double positions[] = {3, 3, 0.5, 0.02, 0.02, 0};
    double normals[] = {0, 0, 1, 0, 0, 1};
    pvacc_points points = {2, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
    settings.target_stderr = 0.002;
    settings.min_samples = 128;
    settings.max_samples = 1 << 16;
    pvacc_job *job;
    double acc[2], se[2];
    uint32_t used[2];
    ASSERT_OK(context, pvacc_job_create(context, well, dome, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_point_results(job, acc, se, NULL, NULL, used));
    pvacc_job_destroy(job);
    printf("  open point: %u samples, Acc %.5f +- %.5f; corner point: %u samples, Acc %.5f +- %.5f\n", used[0],
           acc[0], se[0], used[1], acc[1], se[1]);
    assert_true(acc[0] == 1.0);
    /* it needs only the resolution term 1/N below the target: a pilot of 128
     * and 63 fresh batches of 8 (N >= 500) */
    assert_true(used[0] <= 640);
    assert_true(used[1] > 10 * used[0]);
    /* the run is sized for the target; the reported error scatters around it */
    assert_true(se[1] <= 1.5 * 0.002);
    ASSERT_MC("adaptive corner point", acc[1], se[1], ref_point_view_factor(1, 1, 0.5, 0.02, 0.02), 0.002);
    pvacc_sky_destroy(dome);
}

static void per_point_targets(void **state)
{
    (void)state;
    double positions[] = {0.1, 0.1, 0, 0.1, 0.1, 0};
    double normals[] = {0, 0, 1, 0, 0, 1};
    pvacc_points points = {2, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    pvacc_job *job;
    const double targets[2] = {0.01, 0.002}, bad[2] = {0.01, NAN};
    ASSERT_OK(context, pvacc_job_create(context, well, sky, &points, &settings, &job));
    assert_int_equal(pvacc_job_set_point_targets(job, targets), PVACC_ERROR_INVALID_STATE); /* not adaptive */
    pvacc_job_destroy(job);
    settings.target_stderr = 0.005;
    settings.max_samples = 1 << 17;
    ASSERT_OK(context, pvacc_job_create(context, well, sky, &points, &settings, &job));
    assert_int_equal(pvacc_job_set_point_targets(job, bad), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "point 1: target"));
    ASSERT_OK(context, pvacc_job_set_point_targets(job, targets));
    ASSERT_OK(context, pvacc_job_run(job));
    double acc[2], se[2];
    uint32_t used[2];
    ASSERT_OK(context, pvacc_job_get_point_results(job, acc, se, NULL, NULL, used));
    pvacc_job_destroy(job);
    printf("  target 0.01: %u samples, se %.4f; target 0.002: %u samples, se %.4f\n", used[0], se[0], used[1], se[1]);
    assert_true(se[0] <= 1.5 * 0.01 && se[1] <= 1.5 * 0.002);
    assert_true(used[1] > 4 * used[0]);
}

static void rays_are_counted_per_term(void **state)
{
    (void)state;
    double positions[] = {0.5, 0.5, 0, 0.5, 0.5, 0.2};
    double normals[] = {0, 0, 1, 1, 0, 0}; /* floor, and a vertical point in the well */
    pvacc_points points = {2, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE;
    settings.samples = 256;
    settings.extreme_refinement = 0; /* the main pass alone */
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    for (int with_ground = 0; with_ground < 2; ++with_ground) {
        ASSERT_OK(context, pvacc_sky_set_ground_albedo(dome, with_ground ? 0.2 : 0.0));
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, well, dome, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        pvacc_job_stats stats;
        ASSERT_OK(context, pvacc_job_get_stats(job, &stats));
        pvacc_job_destroy(job);
        printf("  albedo %.1f: %llu samples, %llu sky rays, %llu ground rays, %llu skipped, %llu sun rays\n",
               with_ground ? 0.2 : 0.0, (unsigned long long)stats.hemisphere_samples,
               (unsigned long long)stats.sky_rays, (unsigned long long)stats.ground_rays,
               (unsigned long long)stats.skipped_samples, (unsigned long long)stats.sun_rays);
        assert_int_equal(stats.hemisphere_samples, 512);
        assert_int_equal(stats.sun_rays, 0);
        assert_int_equal(stats.sky_rays + stats.ground_rays + stats.skipped_samples, 512);
        if (!with_ground) {
            assert_int_equal(stats.ground_rays, 0); /* a black ground costs no rays */
            assert_true(stats.skipped_samples > 64);
        } else {
            assert_true(stats.ground_rays > 64);
        }
    }
    pvacc_sky_destroy(dome);
}

/* The extremes of a cell: the minimum of 256 noisy texels is biased low by
 * about 2.5 sigma; refined, the extremes agree with the exact corner and
 * centre values within their own (reported) error. */
static void cell_extremes_are_refined(void **state)
{
    (void)state;
    enum { G = 16, N = G * G };
    static double positions[3 * N], normals[3 * N], acc[N];
    double exact_lo = INFINITY, exact_hi = -INFINITY;
    for (int i = 0; i < N; ++i) {
        double x = (i % G + 0.5) / G, y = (i / G + 0.5) / G;
        positions[3 * i] = x, positions[3 * i + 1] = y, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        double f = ref_point_view_factor(1, 1, 0.5, x, y);
        exact_lo = fmin(exact_lo, f), exact_hi = fmax(exact_hi, f);
    }
    pvacc_points points = {N, positions, normals, NULL, NULL, NULL, 1};
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    double raw_lo_err = 0, raw_hi_err = 0, refined_lo_err = 0, refined_hi_err = 0;
    const int seeds = 8;
    for (int seed = 1; seed <= seeds; ++seed) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE;
        settings.samples = 128;
        settings.seed = (uint64_t)seed;
        pvacc_cell_result raw, refined;
        settings.extreme_refinement = 0;
        ASSERT_OK(context, ref_run(context, well, dome, &points, &settings, acc, NULL, &raw));
        settings.extreme_refinement = 16;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, well, dome, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_cell_results(job, &refined));
        pvacc_job_stats stats;
        ASSERT_OK(context, pvacc_job_get_stats(job, &stats));
        pvacc_job_destroy(job);
        /* means are the main pass's, untouched by the refinement */
        assert_true(refined.acc_mean == raw.acc_mean);
        /* at most 2 x 32 candidates and the 2 winners once more, k x 128 samples each */
        assert_true(stats.hemisphere_samples <= (uint64_t)N * 128 + 66ull * settings.extreme_refinement * 128);
        /* a quarter of the main pass's 0.04 (16x samples), widened by what choosing among tied
         * candidates may cost (the four corners are tied; so is the flat centre): below half of it */
        assert_true(refined.acc_min_stderr > 0 && refined.acc_min_stderr < 0.02);
        assert_true(refined.acc_max_stderr > 0 && refined.acc_max_stderr < 0.02);
        assert_true(fabs(refined.acc_min - exact_lo) <= 4 * refined.acc_min_stderr + 1e-3);
        assert_true(fabs(refined.acc_max - exact_hi) <= 4 * refined.acc_max_stderr + 1e-3);
        raw_lo_err += (raw.acc_min - exact_lo) / seeds, raw_hi_err += (raw.acc_max - exact_hi) / seeds;
        refined_lo_err += (refined.acc_min - exact_lo) / seeds, refined_hi_err += (refined.acc_max - exact_hi) / seeds;
    }
    printf("  mean error of the cell minimum: main pass %+.4f, refined %+.4f; of the maximum: %+.4f, refined %+.4f\n",
           raw_lo_err, refined_lo_err, raw_hi_err, refined_hi_err);
    assert_true(raw_lo_err < -0.02 && raw_hi_err > 0.02);            /* the bias that needs fixing */
    assert_true(fabs(refined_lo_err) < 0.4 * fabs(raw_lo_err));
    assert_true(fabs(refined_hi_err) < 0.4 * fabs(raw_hi_err));
    pvacc_sky_destroy(dome);
}

/* One run of the well floor's G x G points in cells of B x B points (B = G:
 * one cell) with an extreme budget; cells, stats and multipliers out. */
static void run_budget(int G, int B, double budget, uint32_t threads, pvacc_cell_result *cells, uint32_t *k,
                       pvacc_job_stats *stats, double *acc)
{
    const size_t n = (size_t)G * G;
    const uint32_t per_side = (uint32_t)(G / B);
    double *positions = malloc(sizeof(double) * 3 * n), *normals = malloc(sizeof(double) * 3 * n);
    uint32_t *cell_of = malloc(sizeof(uint32_t) * n);
    assert_non_null(positions), assert_non_null(normals), assert_non_null(cell_of);
    for (size_t i = 0; i < n; ++i) {
        int x = (int)(i % (size_t)G), y = (int)(i / (size_t)G);
        positions[3 * i] = (x + 0.5) / G, positions[3 * i + 1] = (y + 0.5) / G, positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        cell_of[i] = (uint32_t)(y / B) * per_side + (uint32_t)(x / B);
    }
    pvacc_points points = {n, positions, normals, NULL, cell_of, NULL, per_side * per_side};
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE;
    settings.samples = 128;
    settings.seed = 5;
    settings.threads = threads;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, well, dome, &points, &settings, &job));
    if (budget >= 0) ASSERT_OK(context, pvacc_job_set_extreme_budget(job, budget));
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_cell_results(job, cells));
    ASSERT_OK(context, pvacc_job_get_cell_extreme_refinement(job, k));
    ASSERT_OK(context, pvacc_job_get_stats(job, stats));
    if (acc) ASSERT_OK(context, pvacc_job_get_point_results(job, acc, NULL, NULL, NULL, NULL));
    pvacc_job_destroy(job);
    pvacc_sky_destroy(dome);
    free(positions), free(normals), free(cell_of);
}

/* Under a budget, small cells (16 points, nearly all of them candidates)
 * refine their extremes with fewer samples, a cell of 4096 points keeps 16x;
 * the extremes stay within their error bars of the exact ones, results are
 * bitwise the same on 1 and 2 threads, and budget 0 is no cap. */
static void extreme_budget_caps_small_cells(void **state)
{
    (void)state;
    enum { G = 32, B = 4, C = (G / B) * (G / B), BIG = 64 };
    pvacc_cell_result capped[C], full[C], capped_1[C], none[C], big;
    uint32_t k[C], k_full[C], k_1[C], k_none[C], k_big;
    pvacc_job_stats s_capped, s_full, s_1, s_none, s_big;
    static double acc[G * G];
    run_budget(G, B, 0.5, 2, capped, k, &s_capped, acc);
    run_budget(G, B, 0.5, 1, capped_1, k_1, &s_1, NULL);
    run_budget(G, B, -1, 2, full, k_full, &s_full, NULL); /* never set: no cap */
    run_budget(G, B, 0, 2, none, k_none, &s_none, NULL);
    run_budget(BIG, BIG, 0.5, 2, &big, &k_big, &s_big, NULL);
    const uint64_t main_samples = (uint64_t)G * G * 128;
    printf("  hemisphere samples: main pass %llu, extremes capped %llu, uncapped %llu\n",
           (unsigned long long)main_samples, (unsigned long long)(s_capped.hemisphere_samples - main_samples),
           (unsigned long long)(s_full.hemisphere_samples - main_samples));
    assert_int_equal(k_big, 16);
    int exact_hits = 0;
    for (int c = 0; c < C; ++c) {
        assert_true(k[c] >= 1 && k[c] <= 2); /* 0.5 x 16 points' samples over >= 2 candidates and 2 winners */
        assert_int_equal(k_full[c], 16);
        assert_int_equal(k_none[c], 16);
        assert_int_equal(k_1[c], k[c]);
        assert_memory_equal(&capped[c], &capped_1[c], sizeof capped[c]);
        assert_memory_equal(&full[c], &none[c], sizeof full[c]);
        assert_true(capped[c].acc_mean == full[c].acc_mean); /* the main pass is untouched */
        double lo = INFINITY, hi = -INFINITY;
        int x0 = (c % (G / B)) * B, y0 = (c / (G / B)) * B;
        for (int y = y0; y < y0 + B; ++y)
            for (int x = x0; x < x0 + B; ++x) {
                double f = ref_point_view_factor(1, 1, 0.5, (x + 0.5) / G, (y + 0.5) / G);
                lo = fmin(lo, f), hi = fmax(hi, f);
            }
        exact_hits += fabs(capped[c].acc_min - lo) <= 2 * capped[c].acc_min_stderr;
        exact_hits += fabs(capped[c].acc_max - hi) <= 2 * capped[c].acc_max_stderr;
        assert_true(fabs(capped[c].acc_min - lo) <= 4 * capped[c].acc_min_stderr + 1e-9);
        assert_true(fabs(capped[c].acc_max - hi) <= 4 * capped[c].acc_max_stderr + 1e-9);
    }
    printf("  capped extremes within 2 sigma of the exact ones: %d of %d\n", exact_hits, 2 * C);
    assert_true(exact_hits >= (int)(0.85 * 2 * C));
    assert_true(s_capped.hemisphere_samples < s_full.hemisphere_samples / 4);
    assert_true(s_capped.hemisphere_samples - main_samples <= main_samples * 1.2);
    assert_true(s_none.hemisphere_samples == s_full.hemisphere_samples);
    /* bad budgets are refused, naming the value */
    pvacc_job *job;
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    double p[3] = {0.5, 0.5, 0}, nz[3] = {0, 0, 1};
    pvacc_points one = {1, p, nz, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    ASSERT_OK(context, pvacc_job_create(context, well, dome, &one, &settings, &job));
    assert_int_equal(pvacc_job_set_extreme_budget(job, -1), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "-1"));
    assert_int_equal(pvacc_job_set_extreme_budget(job, NAN), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_job_set_extreme_budget(job, INFINITY), PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_job_destroy(job);
    pvacc_sky_destroy(dome);
}

/* In a cell whose points all have the same value, the chosen extreme's
 * independent estimate lands above the cell mean about half the time: the
 * reported extremes must still bracket the mean (the true ones do). */
static void extremes_bracket_the_mean(void **state)
{
    (void)state;
    enum { N = 64 };
    static double positions[3 * N], normals[3 * N], acc[N];
    for (int i = 0; i < N; ++i) { /* 1 mm around the floor's centre: one value */
        positions[3 * i] = 0.4995 + 0.001 * (i % 8) / 8, positions[3 * i + 1] = 0.4995 + 0.001 * (i / 8) / 8;
        positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
    }
    pvacc_points points = {N, positions, normals, NULL, NULL, NULL, 1};
    pvacc_sky *dome;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &dome));
    for (int seed = 1; seed <= 40; ++seed) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = 32;
        settings.seed = (uint64_t)seed;
        pvacc_cell_result cell;
        ASSERT_OK(context, ref_run(context, well, dome, &points, &settings, acc, NULL, &cell));
        assert_true(cell.acc_min <= cell.acc_mean && cell.acc_mean <= cell.acc_max);
        assert_true(cell.acc_min_over_max == cell.acc_min / cell.acc_max);
    }
    pvacc_sky_destroy(dome);
}

/* A sunlit patch under a bar that passes just above the sun, so that the
 * occluder bounds cannot prove the sun's disc clear (a bar 1.5 degrees above
 * it is proven clear, pv_occluder_bounds_cone_clear): every sun ray is traced
 * and the rare-event floor of the sun's light is large.  Each run is sized by its
 * neighbour's; the split between hemisphere and sun rays must then keep the
 * run within max_samples.  (A split that needed more directions than
 * max_samples was once preferred to feasible ones that lean on the floor:
 * such runs took max_samples.) */
static void sun_behind_uncertain_bounds_stays_within_budget(void **state)
{
    (void)state;
    const double altitude = 40 * M_PI / 180, azimuth = 150 * M_PI / 180, distance = 3;
    const double sun[3] = {cos(altitude) * sin(azimuth), cos(altitude) * cos(azimuth), sin(altitude)};
    const double across[3] = {cos(azimuth), -sin(azimuth), 0}; /* horizontal, normal to the sun */
    const double up[3] = {-sin(altitude) * sin(azimuth), -sin(altitude) * cos(azimuth), cos(altitude)};
    double bar[4][3];
    for (int k = 0; k < 3; ++k) { /* 0.5 to 4 degrees above the sun, 2 m wide */
        double low = distance * tan(0.5 * M_PI / 180), high = distance * tan(4 * M_PI / 180);
        bar[0][k] = distance * sun[k] + low * up[k] - across[k];
        bar[1][k] = distance * sun[k] + low * up[k] + across[k];
        bar[2][k] = distance * sun[k] + high * up[k] + across[k];
        bar[3][k] = distance * sun[k] + high * up[k] - across[k];
    }
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ref_add_quad(scene, "bar", (const double(*)[3])bar);
    ASSERT_OK(context, pvacc_scene_commit(scene));
    pvacc_sky *beam;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 40, 150, &beam));
    ASSERT_OK(context, pvacc_sky_set_sun_beam(beam, 40, 150, 4.0));
    enum { SIDE = 16 };
    double positions[3 * SIDE * SIDE], normals[3 * SIDE * SIDE];
    for (int i = 0; i < SIDE * SIDE; ++i) { /* 3 cm square: seen from its corners the bar moves 0.4 degrees */
        positions[3 * i] = 0.03 * (i % SIDE + 0.5) / SIDE;
        positions[3 * i + 1] = 0.03 * (i / SIDE + 0.5) / SIDE;
        positions[3 * i + 2] = 0;
        normals[3 * i] = normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
    }
    pvacc_points points = {SIDE * SIDE, positions, normals, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.target_stderr = 0.003; /* the final preset's */
    settings.min_samples = 128;
    settings.max_samples = 8192;
    settings.extreme_refinement = 0;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, beam, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_run(job));
    static double acc[SIDE * SIDE], se[SIDE * SIDE];
    static uint32_t used[SIDE * SIDE];
    ASSERT_OK(context, pvacc_job_get_point_results(job, acc, se, NULL, NULL, used));
    pvacc_job_stats stats;
    ASSERT_OK(context, pvacc_job_get_stats(job, &stats));
    pvacc_job_destroy(job);
    int capped = 0;
    double total = 0;
    for (int i = 0; i < SIDE * SIDE; ++i) capped += used[i] >= settings.max_samples, total += used[i];
    printf("  %d points: %.0f samples per point, %d at max_samples, %.0f sun rays per point\n", SIDE * SIDE,
           total / (SIDE * SIDE), capped, (double)stats.sun_rays / (SIDE * SIDE));
    assert_true(stats.sun_rays > 0);
    assert_true(capped == 0);
    pvacc_sky_destroy(beam);
    pvacc_scene_destroy(scene);
}

static void bad_input_gives_clear_errors(void **state)
{
    (void)state;
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    const float good[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    float bad[] = {0, 0, 0, 1, NAN, 0, 0, 1, 0};
    const uint32_t tri[] = {0, 1, 2}, out_of_range[] = {0, 1, 3};
    uint32_t mesh;
    assert_int_equal(pvacc_scene_add_mesh(scene, "Roof", bad, 3, tri, 1, &mesh), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "mesh 'Roof': vertex 1"));
    bad[4] = INFINITY;
    assert_int_equal(pvacc_scene_add_mesh(scene, "Roof", bad, 3, tri, 1, &mesh), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_scene_add_mesh(scene, "Wall", good, 3, out_of_range, 1, &mesh),
                     PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "triangle 0 uses vertex index 3"));
    assert_int_equal(pvacc_scene_add_instance(scene, 7, NULL, NULL), PVACC_ERROR_INVALID_ARGUMENT);
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "Wall", good, 3, tri, 1, &mesh));
    double m[12] = {1, 0, 0, NAN, 0, 1, 0, 0, 0, 0, 1, 0};
    assert_int_equal(pvacc_scene_add_instance(scene, mesh, m, NULL), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "'Wall'"));

    /* a job on an uncommitted scene */
    double p[3] = {0, 0, 0}, n[3] = {0, 0, 1};
    pvacc_points points = {1, p, n, NULL, NULL, NULL, 1};
    pvacc_job *job = NULL;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, NULL, &job), PVACC_ERROR_INVALID_STATE);
    assert_null(job);
    ASSERT_OK(context, pvacc_scene_commit(scene));
    assert_int_equal(pvacc_scene_add_mesh(scene, "Late", good, 3, tri, 1, &mesh), PVACC_ERROR_INVALID_STATE);

    double zero[3] = {0, 0, 0}, nan_point[3] = {0, NAN, 0};
    points.normals = zero;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, NULL, &job), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "point 0: zero-length normal"));
    points.normals = n;
    points.positions = nan_point;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, NULL, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "point 0: position y"));
    points.positions = p;
    uint32_t cell = 5;
    points.cells = &cell;
    points.cell_count = 2;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, NULL, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "cell 5 is out of range"));
    points.cells = NULL;
    points.cell_count = 1;
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = (pvacc_sampler)9;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "unknown sampler 9"));
    pvacc_settings_init(&settings);
    settings.samples = 0;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job), PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_settings_init(&settings);
    settings.target_stderr = -1;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_null(job);
    /* counts the batch arithmetic would wrap are refused, with the bound */
    const uint32_t too_many[] = {PVACC_MAX_SAMPLES + 1, UINT32_MAX};
    for (int k = 0; k < 2; ++k) {
        pvacc_settings_init(&settings);
        settings.samples = too_many[k];
        assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job),
                         PVACC_ERROR_INVALID_ARGUMENT);
        assert_non_null(strstr(pvacc_context_last_error(context), "PVACC_MAX_SAMPLES"));
        pvacc_settings_init(&settings);
        settings.target_stderr = 0.01;
        settings.max_samples = too_many[k];
        assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job),
                         PVACC_ERROR_INVALID_ARGUMENT);
    }
    printf("  %s\n", pvacc_context_last_error(context));
    pvacc_settings_init(&settings);
    settings.threads = PVACC_MAX_THREADS + 1;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "threads 1025"));
    pvacc_settings_init(&settings);
    settings.sun_samples_per_batch = UINT32_MAX;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, &settings, &job), PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_points huge = points;
    huge.count = (size_t)PVACC_MAX_POINTS + 1;  /* refused before any array is read */
    assert_int_equal(pvacc_job_create(context, scene, sky, &huge, NULL, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "PVACC_MAX_POINTS"));
    assert_null(job);
    /* coordinates beyond the float range of the rays are refused; tiny and huge
     * normal components are fine (normalised after scaling) */
    double far_point[3] = {0, 1e17, 0}, tiny_normal[3] = {1e-200, 0, 1e-200}, huge_normal[3] = {0, 0, 1e300};
    points.positions = far_point;
    assert_int_equal(pvacc_job_create(context, scene, sky, &points, NULL, &job), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "PVACC_MAX_COORDINATE"));
    points.positions = p;
    const double *normals_ok[2] = {tiny_normal, huge_normal};
    for (int k = 0; k < 2; ++k) {
        points.normals = normals_ok[k];
        double acc_k = -1;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, NULL, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, &acc_k, NULL, NULL, NULL, NULL));
        assert_true(acc_k >= 0 && acc_k <= 2);
        pvacc_job_destroy(job);
        job = NULL;
    }
    points.normals = n;
    pvacc_scene *far_scene;
    ASSERT_OK(context, pvacc_scene_create(context, &far_scene));
    ASSERT_OK(context, pvacc_scene_add_mesh(far_scene, "Far", good, 3, tri, 1, &mesh));
    const double beyond[12] = {1, 0, 0, 2e16, 0, 1, 0, 0, 0, 0, 1, 0};
    ASSERT_OK(context, pvacc_scene_add_instance(far_scene, mesh, beyond, NULL));
    assert_int_equal(pvacc_scene_commit(far_scene), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "instance 0 of mesh 'Far' places vertices beyond"));
    pvacc_scene_destroy(far_scene);
    /* the largest sample count is accepted (and not run here) */
    pvacc_settings_init(&settings);
    settings.samples = PVACC_MAX_SAMPLES;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    pvacc_job_destroy(job);
    job = NULL;
    /* results before running */
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, NULL, &job));
    double acc = -1;
    assert_int_equal(pvacc_job_get_point_results(job, &acc, NULL, NULL, NULL, NULL), PVACC_ERROR_INVALID_STATE);
    assert_true(acc == -1);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
}

/* A mesh placed twice, once squashed flat (scale z = 0, an object "hidden" by
 * zero scale or a cube pressed into a plate): Embree cannot instance a
 * singular transform, so that placement is flattened and still occludes. */
static void singular_instances_are_flattened(void **state)
{
    (void)state;
    static const float cube_v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
    static const uint32_t cube_t[] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                      1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    pvacc_scene *scene;
    pvacc_sky *uniform;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &uniform));
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    uint32_t mesh;
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "cube", cube_v, 8, cube_t, 12, &mesh));
    const double plate[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1};     /* z scale 0, at z = 1 */
    const double buried[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, -10};  /* below the point: never hit */
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, plate, NULL));
    const double deeper[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, -20};
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, buried, NULL));
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, deeper, NULL));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    pvacc_scene_info info;
    ASSERT_OK(context, pvacc_scene_get_info(scene, &info));
    assert_int_equal(info.flattened_instance_count, 1);
    assert_int_equal(info.embree_instance_count, 2);
    double p[3] = {0.3, 0.6, 0}, n[3] = {0, 0, 1}, acc, se;
    pvacc_points points = {1, p, n, NULL, NULL, NULL, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 16384;
    ASSERT_OK(context, ref_run(context, scene, uniform, &points, &settings, &acc, &se, NULL));
    ASSERT_MC("point under a squashed instance", acc, se, 1 - ref_point_view_factor(1, 1, 1, 0.3, 0.6), 0.01);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(uniform);
}

static void empty_scene_and_empty_job(void **state)
{
    (void)state;
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    pvacc_points none = {0, NULL, NULL, NULL, NULL, NULL, 1};
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &none, NULL, &job));
    ASSERT_OK(context, pvacc_job_run(job));
    pvacc_cell_result cell;
    ASSERT_OK(context, pvacc_job_get_cell_results(job, &cell));
    assert_int_equal(cell.point_count, 0);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bitwise_identical_for_any_thread_count),
        cmocka_unit_test(bitwise_identical_for_any_thread_count_under_the_dome),
        cmocka_unit_test(extremes_bracket_the_mean),
        cmocka_unit_test(extreme_budget_caps_small_cells),
        cmocka_unit_test(objects_released_after_their_context),
        cmocka_unit_test(cancel_is_prompt_and_leaves_buffers_untouched),
        cmocka_unit_test(adaptive_sampling_spends_rays_where_needed),
        cmocka_unit_test(per_point_targets),
        cmocka_unit_test(rays_are_counted_per_term),
        cmocka_unit_test(cell_extremes_are_refined),
        cmocka_unit_test(sun_behind_uncertain_bounds_stays_within_budget),
        cmocka_unit_test(bad_input_gives_clear_errors),
        cmocka_unit_test(singular_instances_are_flattened),
        cmocka_unit_test(empty_scene_and_empty_job),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
