/* test_open_sky.c - the occluder bounds (pvacc_scene_set_occluder_bounds).
 *
 * A street: a house with a PV roof at 30 degrees, a chimney, a tall
 * neighbour, a ground plane, a 1 m well and instanced trees (rotated,
 * scaled, one sheared).  Points on the roof, the ground, a wall, the chimney,
 * the well's floor and the neighbour's roof.
 *   - Under a sky that is not piecewise uniform (CIE with a sun beam, a bright
 *     ground), the bounds only decide which rays need not be traced: the
 *     estimates must be bitwise those of tracing every ray (their error bars
 *     no larger: proven-open rays cannot hide a missed occluder).  Any
 *     direction the bounds wrongly left open would have been blocked, and
 *     would show.
 *   - Under the uniform sky, open cells are integrated exactly: the estimate
 *     must agree with a traced reference within its error bar, with smaller
 *     error bars and fewer rays, at fixed samples and in adaptive mode.
 *   - A point with nothing above its plane costs no ray and is exact. */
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

static void add_box(pvacc_scene *scene, const char *name, const double lo[3], const double hi[3])
{
    float v[24];
    for (int i = 0; i < 8; ++i) {
        v[3 * i] = (float)(i & 1 ? hi[0] : lo[0]);
        v[3 * i + 1] = (float)(i & 2 ? hi[1] : lo[1]);
        v[3 * i + 2] = (float)(i & 4 ? hi[2] : lo[2]);
    }
    const uint32_t t[36] = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
                            2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
    uint32_t mesh;
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, name, v, 8, t, 12, &mesh));
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, NULL, NULL));
}

#define ROOF_TILT (30 * M_PI / 180)

static pvacc_scene *street(int bounds)
{
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_set_occluder_bounds(scene, bounds));
    const double house_lo[3] = {0, 0, 0}, house_hi[3] = {10, 8, 5};
    add_box(scene, "house", house_lo, house_hi);
    const double rise = 8 * tan(ROOF_TILT);
    const double roof[4][3] = {{0, 0, 5}, {10, 0, 5}, {10, 8, 5 + rise}, {0, 8, 5 + rise}};
    ref_add_quad(scene, "roof", roof);
    const double chimney_lo[3] = {7, 5, 5}, chimney_hi[3] = {8, 6, 12};
    add_box(scene, "chimney", chimney_lo, chimney_hi);
    const double neighbour_lo[3] = {20, -5, 0}, neighbour_hi[3] = {26, 1, 20};
    add_box(scene, "neighbour", neighbour_lo, neighbour_hi);
    const double ground[4][3] = {{-100, -100, 0}, {100, -100, 0}, {100, 100, 0}, {-100, 100, 0}};
    ref_add_quad(scene, "ground", ground);
    /* a tree: an octahedron, placed 12 times */
    const float v[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    const uint32_t t[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    uint32_t tree;
    /* a 1 x 1 x 1 well at x = 40 (walls all around its floor's points) */
    const float wv[24] = {40, 0, 0, 41, 0, 0, 41, 1, 0, 40, 1, 0, 40, 0, 1, 41, 0, 1, 41, 1, 1, 40, 1, 1};
    const uint32_t wt[30] = {0, 1, 2, 0, 2, 3, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    uint32_t well;
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "well", wv, 8, wt, 10, &well));
    ASSERT_OK(context, pvacc_scene_add_instance(scene, well, NULL, NULL));
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "tree", v, 6, t, 8, &tree));
    for (int k = 0; k < 12; ++k) {
        double a = 0.5 * k, s = 1.5 + 0.25 * k, x = -12 + 3 * k, y = -6 - (k % 3) * 4;
        double m[12] = {s * cos(a), -s * sin(a), k == 5 ? 0.8 : 0, x, s * sin(a), s * cos(a), 0, y,
                        0, 0, 1.3 * s, 1.3 * s + 1};
        ASSERT_OK(context, pvacc_scene_add_instance(scene, tree, m, NULL));
    }
    ASSERT_OK(context, pvacc_scene_commit(scene));
    return scene;
}

enum { ROOF = 48, GROUND = 24, WALL = 12, CHIMNEY = 4, WELL = 16, TOP = 4,
       N = ROOF + GROUND + WALL + CHIMNEY + WELL + TOP };

static void street_points(double *positions, double *normals, double *sizes)
{
    int i = 0;
    const double rise = 8 * tan(ROOF_TILT), roof_n[3] = {0, -sin(ROOF_TILT), cos(ROOF_TILT)};
    for (int a = 0; a < 8; ++a)
        for (int b = 0; b < 6; ++b, ++i) {
            double f = (b + 0.5) / 6;
            double p[3] = {(a + 0.5) * 10 / 8, 8 * f, 5 + rise * f};
            memcpy(positions + 3 * i, p, sizeof p);
            memcpy(normals + 3 * i, roof_n, sizeof roof_n);
            sizes[i] = 10;
        }
    for (int a = 0; a < GROUND; ++a, ++i) {
        double p[3] = {-20 + 2.5 * a, -3 - (a % 4), 0}, up[3] = {0, 0, 1};
        memcpy(positions + 3 * i, p, sizeof p);
        memcpy(normals + 3 * i, up, sizeof up);
        sizes[i] = 200;
    }
    for (int a = 0; a < WALL; ++a, ++i) {
        double p[3] = {0.4 + 0.8 * a, 0, 0.5 + 0.35 * a}, south[3] = {0, -1, 0};
        memcpy(positions + 3 * i, p, sizeof p);
        memcpy(normals + 3 * i, south, sizeof south);
        sizes[i] = 10;
    }
    for (int a = 0; a < CHIMNEY; ++a, ++i) { /* its south face, above the roof */
        double p[3] = {7.2 + 0.2 * a, 5, 9 + 0.7 * a}, south[3] = {0, -1, 0};
        memcpy(positions + 3 * i, p, sizeof p);
        memcpy(normals + 3 * i, south, sizeof south);
        sizes[i] = 7;
    }
    for (int a = 0; a < WELL; ++a, ++i) { /* the well's floor */
        double p[3] = {40.125 + 0.25 * (a % 4), 0.125 + 0.25 * (a / 4), 0}, up[3] = {0, 0, 1};
        memcpy(positions + 3 * i, p, sizeof p);
        memcpy(normals + 3 * i, up, sizeof up);
        sizes[i] = 1;
    }
    for (int a = 0; a < TOP; ++a, ++i) { /* the neighbour's flat roof: the highest thing around */
        double p[3] = {21 + a, -3 + 0.5 * a, 20}, up[3] = {0, 0, 1};
        memcpy(positions + 3 * i, p, sizeof p);
        memcpy(normals + 3 * i, up, sizeof up);
        sizes[i] = 6;
    }
}

typedef struct run_result {
    double acc[N], se[N], open[N];
    uint32_t samples[N];
    pvacc_job_stats stats;
} run_result;

static void run(const pvacc_scene *scene, const pvacc_sky *sky, const pvacc_settings *settings, run_result *out)
{
    static double positions[3 * N], normals[3 * N], sizes[N];
    street_points(positions, normals, sizes);
    pvacc_points points = {N, positions, normals, NULL, NULL, sizes, 1};
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, settings, &job));
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_point_results(job, out->acc, out->se, NULL, NULL, out->samples));
    ASSERT_OK(context, pvacc_job_get_point_open_accessibility(job, out->open));
    ASSERT_OK(context, pvacc_job_get_stats(job, &out->stats));
    pvacc_job_destroy(job);
}

static uint64_t rays(const pvacc_job_stats *s) { return s->sky_rays + s->ground_rays + s->sun_rays; }

/* Not piecewise uniform: the same numbers, fewer rays. */
static void skipped_rays_change_nothing(pvacc_sampler sampler)
{
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_cie(context, 12, 35, 160, &sky));
    ASSERT_OK(context, pvacc_sky_set_ground_albedo(sky, 0.2));
    ASSERT_OK(context, pvacc_sky_set_sun_beam(sky, 35, 160, 0.8));
    pvacc_scene *with = street(1), *without = street(0);
    uint64_t bytes = 0;
    ASSERT_OK(context, pvacc_scene_get_occluder_bounds_bytes(with, &bytes));
    assert_true(bytes > 0);
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = sampler;
    settings.samples = 512;
    settings.seed = 5;
    settings.extreme_refinement = 0; /* its candidates depend on the error bars, which may differ */
    static run_result a, b;
    run(with, sky, &settings, &a);
    run(without, sky, &settings, &b);
    /* The error bar may only shrink: directions proven open cannot hide a
     * missed occluder, so they add nothing to its rare-event floor. */
    int tighter = 0;
    for (int i = 0; i < N; ++i) {
        if (memcmp(&a.acc[i], &b.acc[i], sizeof(double)) || !(a.se[i] <= b.se[i]))
            fail_msg("point %d: with bounds %.17g +- %.3g, tracing every ray %.17g +- %.3g", i, a.acc[i], a.se[i],
                     b.acc[i], b.se[i]);
        tighter += a.se[i] < b.se[i];
    }
    printf("  sampler %d: the same Acc at all %d points; a smaller error bar at %d\n", (int)sampler, N, tighter);
    printf("  sampler %d: rays %llu with bounds, %llu without (%.2fx fewer); bounds %.1f kB\n", (int)sampler,
           (unsigned long long)rays(&a.stats), (unsigned long long)rays(&b.stats),
           (double)rays(&b.stats) / (double)rays(&a.stats), bytes / 1e3);
    assert_true(rays(&a.stats) < rays(&b.stats) * 0.9); /* a real share of the rays was skipped */
    assert_int_equal(a.stats.hemisphere_samples, b.stats.hemisphere_samples);
    pvacc_scene_destroy(with);
    pvacc_scene_destroy(without);
    pvacc_sky_destroy(sky);
}

static void skipped_rays_stratified(void **state)
{
    (void)state;
    skipped_rays_change_nothing(PVACC_SAMPLER_COSINE_STRATIFIED);
}

static void skipped_rays_importance(void **state)
{
    (void)state;
    skipped_rays_change_nothing(PVACC_SAMPLER_SKY_IMPORTANCE);
}

/* Uniform sky: exact open cells, checked against a traced reference. */
static void exact_open_sky(int adaptive, double albedo)
{
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    ASSERT_OK(context, pvacc_sky_set_ground_albedo(sky, albedo));
    pvacc_scene *with = street(1), *without = street(0);
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.seed = 21;
    static run_result reference, on, off;
    settings.samples = 1 << 16;
    run(without, sky, &settings, &reference);
    settings.seed = 22;
    if (adaptive) {
        settings.target_stderr = 0.003;
        settings.min_samples = 128;
        settings.max_samples = 8192;
    } else {
        settings.samples = 512;
    }
    run(with, sky, &settings, &on);
    run(without, sky, &settings, &off);
    int within2 = 0, compared = 0;
    double worst = 0, se_on = 0, se_off = 0;
    int worst_point = -1;
    for (int i = 0; i < N; ++i) {
        double s = sqrt(on.se[i] * on.se[i] + reference.se[i] * reference.se[i]);
        double z = s > 0 ? fabs(on.acc[i] - reference.acc[i]) / s : 0;
        if (!(fabs(on.acc[i] - reference.acc[i]) <= 4 * s + 1e-12))
            fail_msg("point %d: %.6f +- %.6f against the traced reference %.6f +- %.6f (%.1f sigma)", i, on.acc[i],
                     on.se[i], reference.acc[i], reference.se[i], z);
        if (on.se[i] > 0) {
            compared++;
            within2 += z <= 2;
        }
        if (z > worst) worst = z, worst_point = i;
        se_on += on.se[i] * on.se[i] / N, se_off += off.se[i] * off.se[i] / N;
    }
    printf("  %s, albedo %.1f: RMS sigma %.5f with bounds, %.5f without; rays %llu vs %llu (%.2fx fewer); "
           "%d of %d noisy points within 2 sigma; worst %.2f sigma (point %d)\n",
           adaptive ? "adaptive (0.003)" : "512 samples", albedo, sqrt(se_on), sqrt(se_off),
           (unsigned long long)rays(&on.stats), (unsigned long long)rays(&off.stats),
           (double)rays(&off.stats) / (double)rays(&on.stats), within2, compared, worst, worst_point);
    assert_true(compared >= N / 2);
    assert_true(within2 >= 0.85 * compared); /* 2-sigma coverage, allowing for the few points */
    assert_true(rays(&on.stats) < rays(&off.stats));
    if (!adaptive) assert_true(se_on <= se_off); /* same samples, the open part exact: never noisier */
    /* the neighbour's roof sees nothing above its plane: exact, free */
    for (int i = N - TOP; i < N; ++i) {
        assert_int_equal(on.samples[i], 0);
        assert_true(on.se[i] == 0);
        if (fabs(on.acc[i] - on.open[i]) > 1e-12)
            fail_msg("open point %d: %.15f, its open value %.15f", i, on.acc[i], on.open[i]);
    }
    pvacc_scene_destroy(with);
    pvacc_scene_destroy(without);
    pvacc_sky_destroy(sky);
}

static void exact_open_fixed(void **state)
{
    (void)state;
    exact_open_sky(0, 0);
}

static void exact_open_fixed_bright_ground(void **state)
{
    (void)state;
    exact_open_sky(0, 0.3);
}

static void exact_open_adaptive(void **state)
{
    (void)state;
    exact_open_sky(1, 0);
}

/* Same seed, same numbers, for one thread or two. */
static void thread_count_does_not_matter(void **state)
{
    (void)state;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    pvacc_scene *scene = street(1);
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.target_stderr = 0.005;
    static run_result one, two;
    settings.threads = 1;
    run(scene, sky, &settings, &one);
    settings.threads = 2;
    run(scene, sky, &settings, &two);
    assert_memory_equal(one.acc, two.acc, sizeof one.acc);
    assert_memory_equal(one.se, two.se, sizeof one.se);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(sky);
}

/* A rough height field (0.2 m triangles, ridges of 0.3 m and 0.1 m) and
 * points on it, each with its own normal: every cluster near a point reaches
 * above its plane, so classifying a point costs far more work than 64 rays
 * are worth.  Whichever path a point takes (at 64 samples: nothing proven,
 * sampled as without bounds; at 4096: classified, its open cells exact),
 * the estimate must agree with tracing every ray. */
enum { ROUGH_SIDE = 100, ROUGH_POINTS = 48 };

static void rough_height(double x, double y, double *z)
{
    *z = 0.3 * sin(3.1 * x) * cos(2.3 * y) + 0.1 * sin(7.0 * x + 5.0 * y);
}

static pvacc_scene *rough_field(int bounds, double *positions, double *normals, double *sizes)
{
    static float v[3 * ROUGH_SIDE * ROUGH_SIDE];
    static uint32_t t[6 * (ROUGH_SIDE - 1) * (ROUGH_SIDE - 1)];
    for (int j = 0; j < ROUGH_SIDE; ++j)
        for (int i = 0; i < ROUGH_SIDE; ++i) {
            double x = 0.2 * (i - ROUGH_SIDE / 2), y = 0.2 * (j - ROUGH_SIDE / 2), z;
            rough_height(x, y, &z);
            float *p = v + 3 * (j * ROUGH_SIDE + i);
            p[0] = (float)x, p[1] = (float)y, p[2] = (float)z;
        }
    uint32_t k = 0;
    for (int j = 0; j + 1 < ROUGH_SIDE; ++j)
        for (int i = 0; i + 1 < ROUGH_SIDE; ++i) {
            uint32_t a = (uint32_t)(j * ROUGH_SIDE + i), b = a + 1, c = a + ROUGH_SIDE, d = c + 1;
            uint32_t *q = t + 3 * k;
            q[0] = a, q[1] = b, q[2] = d, q[3] = a, q[4] = d, q[5] = c;
            k += 2;
        }
    pvacc_scene *scene;
    uint32_t mesh;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_set_occluder_bounds(scene, bounds));
    ASSERT_OK(context, pvacc_scene_add_mesh(scene, "rough", v, ROUGH_SIDE * ROUGH_SIDE, t, k, &mesh));
    ASSERT_OK(context, pvacc_scene_add_instance(scene, mesh, NULL, NULL));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    /* centroids of triangles near the middle, with their face normals */
    for (int p = 0; p < ROUGH_POINTS; ++p) {
        const uint32_t tri = (uint32_t)((40 + p % 7 * 3) * (ROUGH_SIDE - 1) + 40 + p / 7 * 3) * 2 + (uint32_t)(p & 1);
        double c[3][3], e1[3], e2[3];
        for (int m = 0; m < 3; ++m)
            for (int q = 0; q < 3; ++q) c[m][q] = v[3 * t[3 * tri + m] + q];
        for (int q = 0; q < 3; ++q) {
            positions[3 * p + q] = (c[0][q] + c[1][q] + c[2][q]) / 3;
            e1[q] = c[1][q] - c[0][q], e2[q] = c[2][q] - c[0][q];
        }
        double *n = normals + 3 * p;
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        sizes[p] = 0.2;
    }
    return scene;
}

static void rough_surface_agrees_whichever_path(void **state)
{
    (void)state;
    static double positions[3 * ROUGH_POINTS], normals[3 * ROUGH_POINTS], sizes[ROUGH_POINTS];
    pvacc_scene *with = rough_field(1, positions, normals, sizes), *without = rough_field(0, positions, normals, sizes);
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    pvacc_points points = {ROUGH_POINTS, positions, normals, NULL, NULL, sizes, 1};
    const uint32_t counts[2] = {64, 4096};
    for (int c = 0; c < 2; ++c) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
        settings.samples = counts[c];
        settings.seed = 9;
        settings.extreme_refinement = 0;
        double acc[2][ROUGH_POINTS], se[2][ROUGH_POINTS];
        for (int b = 0; b < 2; ++b) {
            pvacc_job *job;
            ASSERT_OK(context, pvacc_job_create(context, b ? without : with, sky, &points, &settings, &job));
            ASSERT_OK(context, pvacc_job_run(job));
            ASSERT_OK(context, pvacc_job_get_point_results(job, acc[b], se[b], NULL, NULL, NULL));
            pvacc_job_destroy(job);
        }
        int same = 0;
        double worst = 0, mean_se[2] = {0, 0}, z2 = 0;
        for (int p = 0; p < ROUGH_POINTS; ++p) {
            const int equal =
                !memcmp(&acc[0][p], &acc[1][p], sizeof(double)) && !memcmp(&se[0][p], &se[1][p], sizeof(double));
            same += equal;
            const double z = fabs(acc[0][p] - acc[1][p]) / hypot(se[0][p], se[1][p]);
            worst = z > worst ? z : worst;
            z2 += equal ? 0 : z * z;
            mean_se[0] += se[0][p] / ROUGH_POINTS, mean_se[1] += se[1][p] / ROUGH_POINTS;
        }
        printf("  %u samples: %d of %d points bitwise as without bounds; worst |z| %.2f, RMS z of the others %.2f; "
               "mean sigma %.4f with bounds, %.4f without\n",
               counts[c], same, ROUGH_POINTS, worst, same < ROUGH_POINTS ? sqrt(z2 / (ROUGH_POINTS - same)) : 0.0,
               mean_se[0], mean_se[1]);
        /* 48 points: |z| > 4.5 has odds of 3e-4 (over 22 seeds of this case: mean z -0.03, RMS 1.00) */
        assert_true(worst < 4.5);
        if (c == 0) /* nothing proven on such a surface at 64 samples: the estimate is the one without bounds */
            assert_true(same >= ROUGH_POINTS * 3 / 4);
        else /* classified: much of each hemisphere exact, the error bars well below */
            assert_true(same == 0 && mean_se[0] < 0.7 * mean_se[1]);
    }
    pvacc_scene_destroy(with);
    pvacc_scene_destroy(without);
    pvacc_sky_destroy(sky);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(skipped_rays_stratified), cmocka_unit_test(skipped_rays_importance),
        cmocka_unit_test(exact_open_fixed),        cmocka_unit_test(exact_open_fixed_bright_ground),
        cmocka_unit_test(exact_open_adaptive),     cmocka_unit_test(thread_count_does_not_matter),
        cmocka_unit_test(rough_surface_agrees_whichever_path),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
