/* test_pooling.c - error bars pooled with the neighbours' (stderr_pooling.h,
 * pvacc_job_set_stderr_pooling): the pooled variances carry more degrees of
 * freedom, keep apart what differs (cells, orientations, a noisy outlier, the
 * point that sized a run), and through a job give normal tails. */
#include "test_common.h"

#include "stderr_pooling.c" /* white box: the internal function itself */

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

/* A side x side grid of points 1 apart, normals +z, 16 batches of 64
 * samples, each point's batch variance drawn as a sample variance of 16
 * Gaussian batch means whose per-sample variance is unit[i]. */
enum { SIDE = 40, N = SIDE * SIDE, BATCHES = 16, SAMPLES = 1024 };
static double positions[3 * N], normals[3 * N], variance[N], unit[N], pooled[N];
static uint32_t cells[N], batches[N], samples[N];
static size_t sizer[N];

static uint64_t rng_state;
static double uniform01(void)
{
    rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
    return ((rng_state >> 11) + 0.5) * 0x1p-53;
}
static double gaussian(void)
{
    return sqrt(-2 * log(uniform01())) * cos(2 * M_PI * uniform01());
}

static void make_grid(uint64_t seed)
{
    rng_state = seed;
    for (int i = 0; i < N; ++i) {
        positions[3 * i] = i % SIDE, positions[3 * i + 1] = i / SIDE, positions[3 * i + 2] = 0;
        normals[3 * i] = normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
        cells[i] = 0, batches[i] = BATCHES, samples[i] = SAMPLES, sizer[i] = SIZE_MAX, unit[i] = 1;
    }
}

/* Draws every point's batch variance from its unit variance. */
static void draw_variances(void)
{
    for (int i = 0; i < N; ++i) {
        double sum = 0, square = 0, sigma = sqrt(unit[i] * BATCHES / SAMPLES); /* of one batch mean */
        for (int b = 0; b < BATCHES; ++b) {
            double x = sigma * gaussian();
            sum += x, square += x * x;
        }
        double s2 = (square - sum * sum / BATCHES) / (BATCHES - 1);
        variance[i] = s2 / BATCHES; /* of the point's mean */
    }
}

static pv_pool_summary pool(double radius)
{
    pv_pool_input in = {N, positions, normals, cells, variance, batches, samples, sizer, radius};
    pv_pool_summary summary;
    assert_true(pv_pool_variances(&in, pooled, &summary));
    return summary;
}

/* The spread of log(variance x samples), the mean of variance x samples. */
static void spread(const double *v, int first, int count, double *sd, double *mean)
{
    double m = 0, s = 0, l = 0;
    for (int i = first; i < first + count; ++i) m += v[i] * samples[i], l += log(v[i] * samples[i]);
    m /= count, l /= count;
    for (int i = first; i < first + count; ++i) s += (log(v[i] * samples[i]) - l) * (log(v[i] * samples[i]) - l);
    *sd = sqrt(s / (count - 1)), *mean = m;
}

static void pooled_variances_gain_degrees_of_freedom(void **state)
{
    (void)state;
    make_grid(1);
    draw_variances();
    pv_pool_summary summary = pool(2.5);
    double own_sd, own_mean, sd, mean;
    spread(variance, 0, N, &own_sd, &own_mean);
    spread(pooled, 0, N, &sd, &mean);
    printf("  own: sd of log u %.3f (15 dof: %.3f), mean %.4f; pooled: sd %.3f, mean %.4f; d0 %g, %zu pooled, "
           "%zu kept\n", own_sd, sqrt(trigamma(7.5)), own_mean, sd, mean, summary.prior_dof, summary.pooled,
           summary.kept_own);
    assert_true(sd < 0.6 * own_sd);          /* about 60 degrees of freedom instead of 15 */
    assert_true(fabs(mean - 1) < 0.03);      /* and the variance's level kept */
    assert_true(fabs(own_mean - 1) < 0.03);
    assert_true(summary.prior_dof > 100);    /* one level everywhere: no spread beyond chance */
    assert_true(summary.pooled > N * 0.98);
}

static void far_from_the_origin_and_heaped_up(void **state)
{
    (void)state;
    /* the grid 1e6 units away: the same pooling to rounding */
    make_grid(1);
    draw_variances();
    pool(2.5);
    static double near[N];
    memcpy(near, pooled, sizeof near);
    for (int i = 0; i < N; ++i) positions[3 * i] += 1e6, positions[3 * i + 1] -= 3e6, positions[3 * i + 2] += 5e5;
    pool(2.5);
    double worst = 0;
    for (int i = 0; i < N; ++i) worst = fmax(worst, fabs(pooled[i] / near[i] - 1));
    printf("  1e6 from the origin: pooled variances within %.1e of the same grid at the origin\n", worst);
    assert_true(worst < 1e-12);
    /* every point on one spot: each pools a bounded number of the others */
    for (int i = 0; i < N; ++i) positions[3 * i] = positions[3 * i + 1] = positions[3 * i + 2] = 0;
    pv_pool_summary summary = pool(2.5);
    printf("  %d points on one spot: %zu pooled\n", N, summary.pooled);
    assert_true(summary.pooled + summary.kept_own == N);
}

static void outlier_keeps_its_own(void **state)
{
    (void)state;
    make_grid(2);
    const int odd = 20 * SIDE + 20;
    unit[odd] = 10;
    draw_variances();
    pv_pool_summary summary = pool(2.5);
    printf("  the point of 10x variance: own %.3e, pooled %.3e (kept apart: %zu)\n", variance[odd] * SAMPLES,
           pooled[odd] * SAMPLES, summary.kept_own);
    assert_true(pooled[odd] == variance[odd]);
    assert_true(summary.kept_own >= 1);
    /* a variance whose per-sample value overflows is nobody's neighbour and keeps its own */
    const double own_spread = summary.prior_dof;
    variance[3] = 1e306;
    summary = pool(2.5);
    int finite = 1;
    for (int i = 0; i < N; ++i) finite &= i == 3 || isfinite(pooled[i]);
    printf("  one variance of 1e306: pooled %g, every other one finite: %d (d0 %g, was %g)\n", pooled[3], finite,
           summary.prior_dof, own_spread);
    assert_true(finite && pooled[3] == variance[3]);
}

static void cells_and_orientations_stay_apart(void **state)
{
    (void)state;
    for (int tilted = 0; tilted < 2; ++tilted) {
        make_grid(3 + tilted);
        for (int i = 0; i < N; ++i)
            if (i % SIDE >= SIDE / 2) {
                unit[i] = 4;
                if (tilted) normals[3 * i + 1] = sin(0.2), normals[3 * i + 2] = cos(0.2); /* 11 degrees */
                else cells[i] = 1;
            }
        draw_variances();
        pool(2.5);
        /* the columns on either side of the boundary */
        double left = 0, right = 0;
        for (int y = 0; y < SIDE; ++y) {
            left += pooled[y * SIDE + SIDE / 2 - 1] * SAMPLES;
            right += pooled[y * SIDE + SIDE / 2] * SAMPLES;
        }
        left /= SIDE, right /= SIDE;
        printf("  %s: pooled u next to the boundary %.3f (true 1) | %.3f (true 4)\n",
               tilted ? "orientations 11 degrees apart" : "two cells", left, right);
        assert_true(fabs(left - 1) < 0.15);
        assert_true(fabs(right - 4) < 0.6);
    }
}

static void the_sizer_is_left_out(void **state)
{
    (void)state;
    /* five points in a row, each seeing the next ones only; point 2's run was
     * sized by point 1's, which is four times as noisy as the others */
    double p[15] = {0}, nn[15] = {0}, v[5] = {1e-3, 4e-3, 1e-3, 1e-3, 1e-3}, out[5];
    uint32_t c[5] = {0}, b[5], s[5];
    size_t by[5] = {SIZE_MAX, SIZE_MAX, 1, SIZE_MAX, SIZE_MAX};
    for (int i = 0; i < 5; ++i) p[3 * i] = i, nn[3 * i + 2] = 1, b[i] = 16, s[i] = 64;
    pv_pool_input in = {5, p, nn, c, v, b, s, by, 1.2};
    pv_pool_summary summary;
    assert_true(pv_pool_variances(&in, out, &summary));
    printf("  pooled: %.4e %.4e %.4e %.4e %.4e (d0 %g)\n", out[0], out[1], out[2], out[3], out[4], summary.prior_dof);
    assert_true(out[0] > 1.0001e-3);            /* its neighbour, point 1, is noisier */
    assert_true(fabs(out[2] - 1e-3) < 1e-15);   /* point 1 left out: only point 3, as quiet as itself */
}

/* Through a job: a 0.5 m deep well's floor, 48 x 48 points, 64 samples, two
 * seeds.  z = (a - b) / sqrt(sa^2 + sb^2) beyond 3: the normal rate with
 * pooled error bars, Student's (several times more) with their own. */
/* A 64-sample job on the well's floor, its error bars pooled or not, in
 * `batches` batches. */
static pvacc_job *floor_job(const pvacc_scene *well, const pvacc_sky *sky, const pvacc_points *points, uint64_t seed,
                            uint32_t threads, int pooled, uint32_t batches)
{
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 64, settings.seed = seed, settings.threads = threads;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, well, sky, points, &settings, &job));
    ASSERT_OK(context, pvacc_job_set_stderr_pooling(job, pooled));
    ASSERT_OK(context, pvacc_job_set_batches(job, batches));
    return job;
}

/* Two seeds of a 64-sample job on the well's floor under a CIE sky, in
 * `batches` batches, with and without pooling: returns the RMS difference
 * of the two seeds' estimates (their noise) and checks the tails. */
static double job_tails(uint32_t batches)
{
    enum { S = 48, M = S * S };
    static double pos[3 * M], nrm[3 * M], acc[2][2][M], se[2][2][M], se_threads[M];
    ref_floor_grid(S, pos, nrm);
    pvacc_points points = {M, pos, nrm, NULL, NULL, NULL, 1};
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 30, 180, &sky));
    pvacc_scene *well = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    for (int pooled_on = 0; pooled_on < 2; ++pooled_on)
        for (int seed = 0; seed < 2; ++seed) {
            pvacc_job *job = floor_job(well, sky, &points, 21 + seed, 2, pooled_on, batches);
            ASSERT_OK(context, pvacc_job_run(job));
            ASSERT_OK(context, pvacc_job_get_point_results(job, acc[pooled_on][seed], se[pooled_on][seed], NULL, NULL,
                                                           NULL));
            uint64_t count = 0, kept = 0;
            double d0 = 0;
            ASSERT_OK(context, pvacc_job_get_stderr_pooling(job, &count, &kept, &d0));
            if (pooled_on) assert_true(count > M / 2);
            else assert_true(count == 0);
            pvacc_job_destroy(job);
        }
    const double normal = M * erfc(3 / sqrt(2.0));
    int beyond[2] = {0, 0};
    double z2[2] = {0, 0}, d2 = 0;
    for (int p = 0; p < 2; ++p)
        for (int i = 0; i < M; ++i) {
            double z = (acc[p][0][i] - acc[p][1][i]) / sqrt(se[p][0][i] * se[p][0][i] + se[p][1][i] * se[p][1][i]);
            beyond[p] += fabs(z) > 3;
            z2[p] += z * z;
            d2 += p ? 0 : (acc[p][0][i] - acc[p][1][i]) * (acc[p][0][i] - acc[p][1][i]);
        }
    assert_memory_equal(acc[0], acc[1], sizeof acc[0]); /* pooling changes error bars, not estimates */
    printf("  %u batches: |z| > 3: %d with their own error bars, %d pooled (normal %.1f); RMS z %.3f, %.3f; "
           "RMS difference %.5f\n", batches, beyond[0], beyond[1], normal, sqrt(z2[0] / M), sqrt(z2[1] / M),
           sqrt(d2 / M));
    assert_true(beyond[1] <= 2 * normal);
    assert_true(sqrt(z2[1] / M) > 0.85 && sqrt(z2[1] / M) < 1.1);
    /* bitwise the same on one thread */
    pvacc_job *job = floor_job(well, sky, &points, 21, 1, 1, batches);
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_point_results(job, NULL, se_threads, NULL, NULL, NULL));
    pvacc_job_destroy(job);
    assert_memory_equal(se_threads, se[1][0], sizeof se_threads);
    pvacc_scene_destroy(well);
    pvacc_sky_destroy(sky);
    return sqrt(d2 / M);
}

/* The pooling's per-point parts are freed once pooled (they are not kept
 * while the extremes are refined): a second run of the same job allocates
 * them again and gives the same results, bitwise. */
static void a_second_run_pools_again(void **state)
{
    (void)state;
    enum { S = 24, M = S * S };
    static double pos[3 * M], nrm[3 * M], acc[2][M], se[2][M];
    ref_floor_grid(S, pos, nrm);
    pvacc_points points = {M, pos, nrm, NULL, NULL, NULL, 1};
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 30, 180, &sky));
    pvacc_scene *well = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    pvacc_job *job = floor_job(well, sky, &points, 3, 2, 1, 16);
    pvacc_cell_result cell[2];
    for (int run = 0; run < 2; ++run) {
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, acc[run], se[run], NULL, NULL, NULL));
        ASSERT_OK(context, pvacc_job_get_cell_results(job, &cell[run]));
        uint64_t pooled = 0;
        ASSERT_OK(context, pvacc_job_get_stderr_pooling(job, &pooled, NULL, NULL));
        assert_true(pooled > M / 2);
    }
    assert_memory_equal(acc[0], acc[1], sizeof acc[0]);
    assert_memory_equal(se[0], se[1], sizeof se[0]);
    assert_memory_equal(&cell[0], &cell[1], sizeof cell[0]);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(well);
    pvacc_sky_destroy(sky);
}

static void a_job_gets_normal_tails(void **state)
{
    (void)state;
    job_tails(16);
}

/* Fewer, larger batches (pvacc_job_set_batches): the same rays give less
 * noise where visibility has edges (the well's rim), and the pooled error
 * bars still have normal tails. */
static void fewer_larger_batches_stratify_better(void **state)
{
    (void)state;
    const double d16 = job_tails(16), d8 = job_tails(8);
    printf("  RMS difference of two seeds: 16 batches %.5f, 8 batches %.5f (variance ratio %.2f)\n", d16, d8,
           d16 * d16 / (d8 * d8));
    assert_true(d8 < 0.95 * d16);
}

static void batches_are_checked(void **state)
{
    (void)state;
    pvacc_points points = {1, (const double[]){0, 0, 0}, (const double[]){0, 0, 1}, NULL, NULL, NULL, 1};
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    pvacc_scene *well = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, well, sky, &points, &settings, &job));
    uint32_t b = 0;
    ASSERT_OK(context, pvacc_job_get_batches(job, &b));
    assert_int_equal(b, 16);
    assert_int_equal(pvacc_job_set_batches(job, PVACC_MIN_BATCHES - 1), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "batches: 3 is not in 4..16"));
    assert_int_equal(pvacc_job_set_batches(job, 17), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_job_set_batches(NULL, 8), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_job_get_batches(job, NULL), PVACC_ERROR_INVALID_ARGUMENT);
    ASSERT_OK(context, pvacc_job_set_batches(job, 8));
    ASSERT_OK(context, pvacc_job_get_batches(job, &b));
    assert_int_equal(b, 8);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(well);
    pvacc_sky_destroy(sky);
}

/* Adaptive runs sized by their neighbours' (points 1/64 apart): the sizer
 * is left out of each prior, tails stay normal, bitwise on 1 and 2 threads. */
static void adaptive_runs_sized_by_neighbours(void **state)
{
    (void)state;
    enum { S = 64, M = S * S };
    static double pos[3 * M], nrm[3 * M], acc[2][M], se[2][M], se_one[M];
    ref_floor_grid(S, pos, nrm);
    pvacc_points points = {M, pos, nrm, NULL, NULL, NULL, 1};
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 30, 180, &sky));
    pvacc_scene *well = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    uint64_t pooled = 0, kept = 0;
    for (int run = 0; run < 3; ++run) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.target_stderr = 0.02, settings.min_samples = 32, settings.max_samples = 512;
        settings.seed = run < 2 ? 31 + run : 31, settings.threads = run < 2 ? 2 : 1;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, well, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_set_stderr_pooling(job, 1));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, run < 2 ? acc[run] : NULL, run < 2 ? se[run] : se_one,
                                                       NULL, NULL, NULL));
        if (run == 0) ASSERT_OK(context, pvacc_job_get_stderr_pooling(job, &pooled, &kept, NULL));
        pvacc_job_destroy(job);
    }
    int beyond = 0;
    double z2 = 0;
    for (int i = 0; i < M; ++i) {
        double z = (acc[0][i] - acc[1][i]) / sqrt(se[0][i] * se[0][i] + se[1][i] * se[1][i]);
        beyond += fabs(z) > 3, z2 += z * z;
    }
    const double normal = M * erfc(3 / sqrt(2.0));
    printf("  adaptive, sized by neighbours: %llu pooled, %llu kept; |z| > 3 at %d (normal %.1f), RMS z %.3f\n",
           (unsigned long long)pooled, (unsigned long long)kept, beyond, normal, sqrt(z2 / M));
    assert_true(pooled > M / 2);
    assert_true(beyond <= 2 * normal);
    assert_true(sqrt(z2 / M) > 0.8 && sqrt(z2 / M) < 1.1);
    assert_memory_equal(se_one, se[0], sizeof se_one);
    pvacc_scene_destroy(well);
    pvacc_sky_destroy(sky);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(pooled_variances_gain_degrees_of_freedom),
        cmocka_unit_test(far_from_the_origin_and_heaped_up),
        cmocka_unit_test(outlier_keeps_its_own),
        cmocka_unit_test(cells_and_orientations_stay_apart),
        cmocka_unit_test(the_sizer_is_left_out),
        cmocka_unit_test(a_second_run_pools_again),
        cmocka_unit_test(a_job_gets_normal_tails),
        cmocka_unit_test(fewer_larger_batches_stratify_better),
        cmocka_unit_test(batches_are_checked),
        cmocka_unit_test(adaptive_runs_sized_by_neighbours),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
