/* test_planes.c - unobstructed planes (the plane itself is the only geometry,
 * so self-intersection would show as a bias): uniform sky with and without
 * ground albedo against (1 + cos b)/2 + rho (1 - cos b)/2, and CIE / Moon &
 * Spencer skies against the reference quadrature (DESIGN.md 5.1, 5.4). */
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

enum { GRID = 8, POINTS = GRID * GRID };

typedef struct plane {
    pvacc_scene *scene;
    double positions[3 * POINTS], normals[3 * POINTS];
    pvacc_points points;
} plane;

/* A 2 x 2 square through the origin with unit normal n, and a grid of points on it. */
static void make_plane(plane *p, const double n[3])
{
    double t[3], b[3];
    if (fabs(n[2]) < 0.9) {
        t[0] = n[1], t[1] = -n[0], t[2] = 0;
    } else {
        t[0] = 0, t[1] = n[2], t[2] = -n[1];
    }
    double l = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    for (int k = 0; k < 3; ++k) t[k] /= l;
    b[0] = n[1] * t[2] - n[2] * t[1], b[1] = n[2] * t[0] - n[0] * t[2], b[2] = n[0] * t[1] - n[1] * t[0];
    double corners[4][3];
    const double su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 3; ++k) corners[i][k] = su[i] * t[k] + sv[i] * b[k];
    /* counter-clockwise seen from the front */
    ASSERT_OK(context, pvacc_scene_create(context, &p->scene));
    ref_add_quad(p->scene, "plane", corners);
    ASSERT_OK(context, pvacc_scene_commit(p->scene));
    for (int i = 0; i < POINTS; ++i) {
        double u = -0.8 + 1.6 * (i % GRID) / (GRID - 1), v = -0.8 + 1.6 * (i / GRID) / (GRID - 1);
        for (int k = 0; k < 3; ++k) {
            p->positions[3 * i + k] = u * t[k] + v * b[k];
            p->normals[3 * i + k] = n[k];
        }
    }
    memset(&p->points, 0, sizeof p->points);
    p->points.count = POINTS;
    p->points.positions = p->positions;
    p->points.normals = p->normals;
}

static void tilted_normal(double tilt_deg, double n[3])
{
    double b = tilt_deg * M_PI / 180;
    n[0] = 0, n[1] = -sin(b), n[2] = cos(b);
    if (tilt_deg == 90) n[1] = -1, n[2] = 0; /* exactly horizontal */
    if (tilt_deg == 180) n[1] = 0, n[2] = -1;
}

static const char *sampler_name(pvacc_sampler s)
{
    return s == PVACC_SAMPLER_COSINE ? "cosine" : s == PVACC_SAMPLER_COSINE_STRATIFIED ? "stratified" : "importance";
}

static void uniform_sky_tilted_planes(double albedo)
{
    const double tilts[] = {0, 30, 60, 90, 120, 180};
    const pvacc_sampler samplers[] = {PVACC_SAMPLER_COSINE, PVACC_SAMPLER_COSINE_STRATIFIED,
                                      PVACC_SAMPLER_SKY_IMPORTANCE};
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &sky));
    ASSERT_OK(context, pvacc_sky_set_ground_albedo(sky, albedo));
    for (size_t i = 0; i < sizeof tilts / sizeof tilts[0]; ++i) {
        double n[3];
        tilted_normal(tilts[i], n);
        plane p;
        make_plane(&p, n);
        double cb = n[2];
        double exact = (1 + cb) / 2 + albedo * (1 - cb) / 2;
        for (int s = 0; s < 3; ++s) {
            pvacc_settings settings;
            pvacc_settings_init(&settings);
            settings.sampler = samplers[s];
            settings.samples = 1024;
            settings.seed = 7 + i;
            pvacc_cell_result cell;
            double acc[POINTS], se[POINTS];
            ASSERT_OK(context, ref_run(context, p.scene, sky, &p.points, &settings, acc, se, &cell));
            char label[96];
            snprintf(label, sizeof label, "tilt %3.0f rho %.1f %-10s mean of %d", tilts[i], albedo,
                     sampler_name(samplers[s]), POINTS);
            /* Bernoulli-like samples: sigma of one point <= 0.5/sqrt(1024) (x1.3
             * for the importance weights); 64 points share the mean. */
            ASSERT_MC(label, cell.acc_mean, cell.acc_mean_stderr, exact, 0.016 * 1.3 / 8);
            /* every point on its own, too */
            for (int k = 0; k < POINTS; ++k)
                if (!(fabs(acc[k] - exact) <= 4.5 * se[k] + 1e-12))
                    fail_msg("%s: point %d %.5f +- %.5f vs %.5f", label, k, acc[k], se[k], exact);
        }
        pvacc_scene_destroy(p.scene);
    }
    pvacc_sky_destroy(sky);
}

static void uniform_black_ground(void **state)
{
    (void)state;
    uniform_sky_tilted_planes(0);
}

static void uniform_with_albedo(void **state)
{
    (void)state;
    uniform_sky_tilted_planes(0.3);
}

/* Horizontal and vertical planes facing four azimuths under CIE 1, 12, 15 and
 * Moon & Spencer, against the reference quadrature. */
static void anisotropic_skies_open_planes(void **state)
{
    (void)state;
    const int types[] = {1, 12, 15, 0 /* Moon & Spencer */};
    const double normals[][3] = {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}, {0, -1, 0}, {-1, 0, 0}};
    const double sun_alt = 30, sun_az = 160;
    for (int t = 0; t < 4; ++t) {
        pvacc_sky *sky;
        ref_cie_sky reference = {types[t], {0, 0, 0}};
        ref_sun_direction(sun_alt, sun_az, reference.sun);
        ref_radiance_fn fn = types[t] ? ref_cie_radiance : ref_moon_spencer_radiance;
        if (types[t])
            ASSERT_OK(context, pvacc_sky_create_cie(context, types[t], sun_alt, sun_az, &sky));
        else
            ASSERT_OK(context, pvacc_sky_create_moon_spencer(context, &sky));
        const double up[3] = {0, 0, 1};
        double e_ref = ref_open_irradiance(fn, &reference, up, 8);
        for (int k = 0; k < 5; ++k) {
            plane p;
            make_plane(&p, normals[k]);
            double exact = ref_open_irradiance(fn, &reference, normals[k], 8) / e_ref;
            const pvacc_sampler samplers[] = {PVACC_SAMPLER_COSINE_STRATIFIED, PVACC_SAMPLER_SKY_IMPORTANCE};
            for (int s = 0; s < 2; ++s) {
                pvacc_settings settings;
                pvacc_settings_init(&settings);
                settings.sampler = samplers[s];
                settings.samples = 512;
                settings.seed = 100 + k;
                pvacc_cell_result cell;
                double acc[POINTS], se[POINTS];
                ASSERT_OK(context, ref_run(context, p.scene, sky, &p.points, &settings, acc, se, &cell));
                char label[96];
                snprintf(label, sizeof label, "%s n=(%+.0f,%+.0f,%+.0f) %s", types[t] ? "CIE" : "M&S", normals[k][0],
                         normals[k][1], normals[k][2], sampler_name(samplers[s]));
                if (types[t]) snprintf(label + strlen(label), sizeof label - strlen(label), " type %d", types[t]);
                ASSERT_MC(label, cell.acc_mean, cell.acc_mean_stderr, exact, 0.004);
            }
            pvacc_scene_destroy(p.scene);
        }
        pvacc_sky_destroy(sky);
    }
}

/* A measured-sky-like map: dim sky, grey ground, and a 2 x 2 pixel "sun"
 * 2000 times brighter than the sky.  For a piecewise-constant map the exact
 * irradiance on a plane is a sum of per-pixel closed forms when no pixel
 * straddles the plane's horizon (true here for n = up and n = north). */
enum { MW = 256, MH = 128 };

static double pixel_integral(int row, int col, const double n[3])
{
    double z0 = M_PI * row / MH, z1 = M_PI * (row + 1) / MH, a0 = 2 * M_PI * col / MW, a1 = 2 * M_PI * (col + 1) / MW;
    if (n[2] == 1) /* int cos z sin z dz da */
        return z1 <= M_PI / 2 ? 0.5 * (sin(z1) * sin(z1) - sin(z0) * sin(z0)) * (a1 - a0) : 0;
    /* north-facing: int sin^2 z dz * int cos a da, where cos a > 0 */
    double front = (sin(a1) - sin(a0));
    double polar = (z1 - z0) / 2 - (sin(2 * z1) - sin(2 * z0)) / 4;
    return front > 0 && cos(0.5 * (a0 + a1)) > 0 ? front * polar : 0;
}

/* A map with a sun of 2 x 2 pixels at (sun_row, sun_col). */
static void small_bright_sun(int sun_row, int sun_col)
{
    static float map[MW * MH];
    for (int r = 0; r < MH; ++r)
        for (int c = 0; c < MW; ++c) map[r * MW + c] = r < MH / 2 ? 1.0f : 0.2f;
    for (int r = sun_row; r < sun_row + 2; ++r)
        for (int c = sun_col; c < sun_col + 2; ++c) map[r * MW + c] = 2000.0f;
    pvacc_sky *sky;
    ASSERT_OK(context, pvacc_sky_create_tabulated(context, map, MW, MH, &sky));
    const double up[3] = {0, 0, 1}, north[3] = {0, 1, 0};
    double e_ref = 0, e_north = 0;
    for (int r = 0; r < MH; ++r)
        for (int c = 0; c < MW; ++c) {
            e_ref += map[r * MW + c] * pixel_integral(r, c, up);
            e_north += map[r * MW + c] * pixel_integral(r, c, north);
        }
    ASSERT_NEAR("tabulated: E_ref vs per-pixel closed form", pvacc_sky_reference_irradiance(sky), e_ref, 1e-9 * e_ref);
    const double *normals[2] = {up, north};
    const double exact[2] = {1.0, e_north / e_ref};
    for (int k = 0; k < 2; ++k) {
        plane p;
        make_plane(&p, normals[k]);
        const pvacc_sampler samplers[] = {PVACC_SAMPLER_COSINE_STRATIFIED, PVACC_SAMPLER_SKY_IMPORTANCE};
        for (int s = 0; s < 2; ++s) {
            pvacc_settings settings;
            pvacc_settings_init(&settings);
            settings.sampler = samplers[s];
            settings.samples = 2048;
            pvacc_cell_result cell;
            double acc[POINTS], se[POINTS];
            ASSERT_OK(context, ref_run(context, p.scene, sky, &p.points, &settings, acc, se, &cell));
            char label[96];
            snprintf(label, sizeof label, "tabulated sun map (%d, %d), %s plane, %s", sun_row, sun_col,
                     k ? "north" : "horizontal", sampler_name(samplers[s]));
            /* The sun carries 43 % of E_ref through 4 of 32768 pixels: cosine
             * sampling rarely finds it (sigma ~0.05 at 2048 samples, asserted
             * unbiased only); sky importance must be an order of magnitude better. */
            ASSERT_MC(label, cell.acc_mean, cell.acc_mean_stderr, exact[k], s ? 0.005 : 0.1);
        }
        pvacc_scene_destroy(p.scene);
    }
    pvacc_sky_destroy(sky);
}

/* Wherever the sun falls against the importance cells' probes: the probes
 * of a horizontal plane's cell that holds the first sun sit exactly on a
 * table column's edge (its sampling once hung on the rounding of a cosine);
 * the second lies off every edge, nearer the north plane's horizon. */
static void tabulated_sky_with_a_small_bright_sun(void **state)
{
    (void)state;
    small_bright_sun(28, 20); /* about 40 deg altitude, 29 deg east of north */
    small_bright_sun(49, 109); /* about 20 deg altitude, 154 deg */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(uniform_black_ground),
        cmocka_unit_test(uniform_with_albedo),
        cmocka_unit_test(anisotropic_skies_open_planes),
        cmocka_unit_test(tabulated_sky_with_a_small_bright_sun),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
