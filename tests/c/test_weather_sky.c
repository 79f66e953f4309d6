/* test_weather_sky.c - a weather period as one sky (DESIGN.md 6.1): its
 * totals, the hourly shares of its patches, and jobs on it against
 * quadratures of the same model hour by hour (unobstructed planes, the well's
 * floor through f(w)); cell tallies and the per-hour sun pass. */
#include <unistd.h>

#include "test_common.h"
#include "pvacc_weather.h"

#ifndef PVACC_TEST_DATA
#define PVACC_TEST_DATA "tests/data"
#endif

static pvacc_context *context;
static pvacc_weather *weather;
static int32_t year[8760], month[8760], day[8760], hour[8760];
static double ghi[8760], dni[8760], dhi[8760], altitude[8760], azimuth[8760];
static uint32_t june_first, june_count;
static const int first_day[13] = {0, 0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334};

/* The file's hours of month m (1-12): the first and how many (the variants keep chicago.epw's hours). */
static void month_hours(int m, uint32_t *first, uint32_t *count)
{
    *first = UINT32_MAX, *count = 0;
    for (uint32_t i = 0; i < 8760; ++i)
        if (month[i] == m) {
            if (*first == UINT32_MAX) *first = i;
            ++*count;
        }
}

static int setup(void **state)
{
    (void)state;
    if (pvacc_context_create(&context) != PVACC_OK) return -1;
    if (pvacc_weather_read_epw(context, PVACC_TEST_DATA "/chicago.epw", &weather) != PVACC_OK) return -1;
    pvacc_weather_get_hours(weather, year, month, day, hour, ghi, dni, dhi);
    pvacc_weather_get_sun_positions(weather, altitude, azimuth);
    month_hours(6, &june_first, &june_count);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    pvacc_weather_destroy(weather);
    pvacc_context_destroy(context);
    return 0;
}

/* The sky of hours [first, first + count) of w (default options but the albedo). */
static pvacc_sky *weather_sky_of(const pvacc_weather *w, uint32_t first, uint32_t count, double albedo)
{
    pvacc_weather_sky_options options;
    pvacc_weather_sky_options_init(&options);
    options.albedo = albedo;
    pvacc_sky *sky = NULL;
    ASSERT_OK(context, pvacc_sky_create_weather(context, w, first, count, &options, &sky));
    return sky;
}

static pvacc_sky *weather_sky(uint32_t first, uint32_t count, double albedo)
{
    return weather_sky_of(weather, first, count, albedo);
}

static void totals_and_shares(void **state)
{
    (void)state;
    pvacc_sky *sky = weather_sky(0, 8760, 0.2);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    double dhi_sum = 0, beam = 0;
    uint32_t suns = 0;
    const double h = 0.2665 * M_PI / 180;
    for (int i = 0; i < 8760; ++i) {
        dhi_sum += dhi[i];
        if (altitude[i] > 0 && dni[i] > 0) {
            suns++;
            if (altitude[i] * M_PI / 180 > h) beam += dni[i] * sin(altitude[i] * M_PI / 180) * 0.5 * (1 + cos(h));
        }
    }
    printf("  %u suns, H_ref %.1f kWh/m2 = diffuse %.1f + beam %.1f\n", info.sun_count, info.reference_wh_m2 / 1000,
           info.diffuse_horizontal_wh_m2 / 1000, info.beam_horizontal_wh_m2 / 1000);
    assert_int_equal(info.sun_count, suns);
    assert_int_equal(info.bin_count, PVACC_SKY_PATCHES + 1 + suns);
    ASSERT_NEAR("diffuse horizontal / sum of DHI", info.diffuse_horizontal_wh_m2 / dhi_sum, 1, 1e-9);
    /* suns lower than the disc's radius are cut by the horizon: a few Wh */
    ASSERT_NEAR("beam horizontal / sum of DNI cos Z", info.beam_horizontal_wh_m2 / beam, 1, 1e-5);
    float *shares = malloc(sizeof(float) * (PVACC_SKY_PATCHES + 1) * 8760);
    ASSERT_OK(context, pvacc_sky_get_patch_shares(sky, shares));
    for (int p = 0; p <= PVACC_SKY_PATCHES; ++p) {
        double sum = 0;
        for (int k = 0; k < 8760; ++k) sum += shares[(size_t)p * 8760 + k];
        if (fabs(sum - 1) > 1e-4) fail_msg("patch %d: shares sum to %.6f", p, sum);
    }
    /* the ground's shares are the hours' GHI */
    double ghi_sum = 0;
    for (int k = 0; k < 8760; ++k) ghi_sum += ghi[k];
    ASSERT_NEAR("ground share of hour 4000 / its GHI share", shares[(size_t)PVACC_SKY_PATCHES * 8760 + 4000],
                ghi[4000] / ghi_sum, 1e-7);
    /* night hours have no diffuse share anywhere */
    for (int p = 0; p < PVACC_SKY_PATCHES; ++p) assert_true(shares[(size_t)p * 8760 + 0] == 0);
    /* patches: Tregenza's rows */
    assert_int_equal(pvacc_sky_patch_of_direction(0, 1, 1e-6), 0);
    assert_int_equal(pvacc_sky_patch_of_direction(0, 0, 1), 144);
    assert_int_equal(pvacc_sky_patch_of_direction(1, 0, 1e-6), 7);  /* east: 90 / 12 */
    assert_int_equal(pvacc_sky_patch_of_direction(0, 1, -0.1), -1);
    free(shares);
    pvacc_sky_destroy(sky);
}

static void refusals(void **state)
{
    (void)state;
    pvacc_sky *sky = NULL;
    pvacc_weather_sky_options options;
    pvacc_weather_sky_options_init(&options);
    assert_int_equal(pvacc_sky_create_weather(context, weather, 8000, 800, &options, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    printf("  %s\n", pvacc_context_last_error(context));
    assert_non_null(strstr(pvacc_context_last_error(context), "8760"));
    options.albedo = 1.5;
    assert_int_equal(pvacc_sky_create_weather(context, weather, 0, 24, &options, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "albedo 1.5"));
    options.albedo = 0;
    /* the first night of January: no light */
    assert_int_equal(pvacc_sky_create_weather(context, weather, 0, 5, &options, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "no light"));
    assert_null(sky);
    sky = weather_sky(0, 24, 0);
    assert_int_equal(pvacc_sky_set_sun_beam(sky, 30, 180, 2), PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_sky_destroy(sky);
}

/* The well floor's share of direction d through the a = b = 1 opening at
 * depth c (DESIGN.md 6.1); plain cos Z for an open plane (c = 0). */
typedef struct floor_weight {
    double c;
    double n[3];
} floor_weight;

static double weight_of(const double d[3], const void *data)
{
    const floor_weight *w = data;
    double cosine = w->n[0] * d[0] + w->n[1] * d[1] + w->n[2] * d[2];
    if (cosine <= 0) return 0;
    if (w->c == 0) return cosine;
    double t = sqrt(fmax(0.0, 1 - d[2] * d[2])) / d[2], s = sqrt(fmax(0.0, 1 - d[2] * d[2]));
    double cx = s > 0 ? d[0] / s : 0, cy = s > 0 ? d[1] / s : 0;
    return cosine * fmax(0.0, 1 - w->c * fabs(t * cx)) * fmax(0.0, 1 - w->c * fabs(t * cy));
}

static double perez_radiance(const void *sky, const double d[3])
{
    return pvacc_sky_radiance(sky, d[0], d[1], d[2]);
}

/* Sum over the hours of the model's irradiance through the weight: the
 * hour's Perez sky by the adaptive rule, its sun at its centre, the ground.
 * The rule's tolerance, 2e-4 of each hour's DHI, sums to at most 2e-4 of the
 * period's reference: 15 times below the 0.003 the tests allow for the sky's
 * discretisation (a tenth of it made the tests 3 times slower, no truer). */
static double hourly_quadrature(uint32_t first, uint32_t count, const floor_weight *w, double albedo)
{
    double total = 0;
    for (uint32_t k = 0; k < count; ++k) {
        uint32_t i = first + k;
        total += albedo * ghi[i] * 0.5 * (1 - w->n[2]) * (w->c == 0); /* the floor sees no ground */
        pvacc_sky *sky;
        if (pvacc_sky_create_perez(context, altitude[i], azimuth[i], dhi[i], dni[i], first_day[month[i]] + day[i],
                                   &sky) != PVACC_OK)
            continue; /* no light */
        if (dhi[i] > 0) {
            double mu = altitude[i] > 0 ? sin(altitude[i] * M_PI / 180) : 0.5;
            total += ref_sky_integral(perez_radiance, sky, weight_of, w, mu, azimuth[i] * M_PI / 180, 2e-4 * dhi[i]);
        }
        if (altitude[i] > 0 && dni[i] > 0) {
            double a = altitude[i] * M_PI / 180, z = azimuth[i] * M_PI / 180;
            double s[3] = {cos(a) * sin(z), cos(a) * cos(z), sin(a)};
            total += dni[i] * weight_of(s, w) * 0.5 * (1 + cos(0.2665 * M_PI / 180));
        }
        pvacc_sky_destroy(sky);
    }
    return total;
}

static void open_planes_match_the_hourly_quadrature(void **state)
{
    (void)state;
    const double albedo = 0.2;
    pvacc_sky *sky = weather_sky(june_first, june_count, albedo);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    enum { N = 6 };
    const char *names[N] = {"horizontal", "south 30", "south 60", "vertical S", "vertical E", "vertical N"};
    const double tilt[N] = {0, 30, 60, 90, 90, 90}, facing[N] = {180, 180, 180, 180, 90, 0};
    double positions[3 * N] = {0}, normals[3 * N];
    uint32_t cells[N];
    for (int k = 0; k < N; ++k) {
        double b = tilt[k] * M_PI / 180, z = facing[k] * M_PI / 180;
        normals[3 * k] = sin(b) * sin(z), normals[3 * k + 1] = sin(b) * cos(z), normals[3 * k + 2] = cos(b);
        positions[3 * k] = 10.0 * k;
        cells[k] = (uint32_t)k;
    }
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, N};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 1024;
    settings.seed = 11;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_enable_cell_tallies(job));
    ASSERT_OK(context, pvacc_job_run(job));
    double acc[N], err[N];
    ASSERT_OK(context, pvacc_job_get_point_results(job, acc, err, NULL, NULL, NULL));
    pvacc_cell_result cell[N];
    ASSERT_OK(context, pvacc_job_get_cell_results(job, cell));
    double *tallies = malloc(sizeof(double) * N * info.bin_count);
    ASSERT_OK(context, pvacc_job_get_cell_tallies(job, tallies));
    ASSERT_OK(context, pvacc_job_run_cell_suns(job, 16));
    double *sun_mean = malloc(sizeof(double) * N * info.sun_count), *sun_err = malloc(sizeof(double) * N * info.sun_count);
    ASSERT_OK(context, pvacc_job_get_cell_suns(job, sun_mean, sun_err));
    for (int k = 0; k < N; ++k) {
        floor_weight w = {0, {normals[3 * k], normals[3 * k + 1], normals[3 * k + 2]}};
        double q = hourly_quadrature(june_first, june_count, &w, albedo) / info.reference_wh_m2;
        char what[96];
        snprintf(what, sizeof what, "June, %s: H / H_ref", names[k]);
        printf("  %-44s %.5f +- %.5f  quadrature %.5f (%.2f sigma)\n", what, acc[k], err[k], q, (acc[k] - q) / err[k]);
        if (!(fabs(acc[k] - q) <= 4 * err[k] + 0.003 * q)) fail_msg("%s: %.6f vs %.6f", what, acc[k], q);
        double row = 0;
        for (uint32_t b = 0; b < info.bin_count; ++b) row += tallies[(size_t)k * info.bin_count + b];
        ASSERT_NEAR("  its tallies sum to its mean", row, cell[k].acc_mean, 1e-9);
        /* the sun pass on an open plane: every ray reaches its sun */
        double sun_total = 0, sun_exact = 0;
        for (uint32_t s = 0; s < info.sun_count; ++s) sun_total += sun_mean[(size_t)k * info.sun_count + s];
        for (uint32_t h = june_first; h < june_first + june_count; ++h)
            if (altitude[h] > 0 && dni[h] > 0) {
                double a = altitude[h] * M_PI / 180, z = azimuth[h] * M_PI / 180;
                double s[3] = {cos(a) * sin(z), cos(a) * cos(z), sin(a)};
                sun_exact += dni[h] * fmax(0.0, s[0] * w.n[0] + s[1] * w.n[1] + s[2] * w.n[2]);
            }
        ASSERT_NEAR("  sun pass / the suns' cosines", sun_total * info.reference_wh_m2 / sun_exact, 1, 2e-3);
    }
    free(tallies), free(sun_mean), free(sun_err);
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(sky);
}

/* chicago.epw rewritten: its LOCATION line replaced by `location` (if not
 * NULL: another latitude and time zone, the same hours); if beam_only, its
 * DHI (16th field) set to 0 and, if dni >= 0, its DNI (15th) set to dni;
 * read back and the temporary file removed. */
static pvacc_weather *chicago_variant(const char *location, int beam_only, int dni)
{
    FILE *in = fopen(PVACC_TEST_DATA "/chicago.epw", "rb");
    assert_non_null(in);
    char path[] = "/tmp/pvacc_variant_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *out = fdopen(fd, "wb");
    assert_non_null(out);
    char line[4096];
    for (int n = 0; fgets(line, sizeof line, in); ++n) {
        if (n == 0 && location) {
            fputs(location, out);
            continue;
        }
        if (n < 8 || !beam_only) { /* the header, or an hour kept as it is */
            fputs(line, out);
            continue;
        }
        char *field = line; /* the start of the 15th field */
        for (int k = 0; k < 14 && field; ++k) field = strchr(field, ',') ? strchr(field, ',') + 1 : NULL;
        assert_non_null(field);
        const char *dhi_field = strchr(field, ',');
        assert_non_null(dhi_field);
        const char *rest = strchr(dhi_field + 1, ',');
        assert_non_null(rest);
        if (dni >= 0) {
            fwrite(line, 1, (size_t)(field - line), out);
            fprintf(out, "%d,0", dni);
        } else {
            fwrite(line, 1, (size_t)(dhi_field + 1 - line), out);
            fputs("0", out);
        }
        fputs(rest, out);
    }
    fclose(in), fclose(out);
    pvacc_weather *variant;
    ASSERT_OK(context, pvacc_weather_read_epw(context, path, &variant));
    remove(path);
    return variant;
}

/* The file's hours under Sydney's geometry (33.95 S): December's high sun
 * gives hours whose gradation is positive only in a band a few degrees above
 * the horizon (a < -1, b near 0).  The cumulative map, integrated finely (its
 * rows are as thin as 1/8 degree at the horizon), must carry every plane's
 * diffuse irradiation as the hour-by-hour adaptive quadrature does: 1-degree
 * rows put the walls 4 % low. */
static void map_holds_horizon_bands(void **state)
{
    (void)state;
    pvacc_weather *sydney = chicago_variant("LOCATION,Sydney (test),NSW,AUS,TMY3,725300,-33.95,151.18,10.0,6.0\n", 0, -1);
    static double s_alt[8760], s_az[8760];
    pvacc_weather_get_sun_positions(sydney, s_alt, s_az);
    uint32_t first, count;
    month_hours(12, &first, &count);
    pvacc_weather_sky_options options;
    pvacc_weather_sky_options_init(&options);
    pvacc_sky *map;
    ASSERT_OK(context, pvacc_sky_create_weather(context, sydney, first, count, &options, &map));
    enum { N = 4 };
    const char *names[N] = {"horizontal", "vertical N", "vertical S", "vertical E"};
    const double normals[N][3] = {{0, 0, 1}, {0, 1, 0}, {0, -1, 0}, {1, 0, 0}};
    /* the map by the midpoint rule on cells far finer than its rows */
    double on_map[N] = {0};
    const int columns = 1440;
    for (int band = 0; band < 2; ++band) {
        const double z0 = band ? 86 : 0, step = band ? 0.005 : 0.25;
        const int rows = (int)lround((band ? 4 : 86) / step);
        for (int r = 0; r < rows; ++r) {
            double zc = (z0 + (r + 0.5) * step) * M_PI / 180, dz = step * M_PI / 180;
            for (int c = 0; c < columns; ++c) {
                double az = 2 * M_PI * (c + 0.5) / columns;
                double d[3] = {sin(zc) * sin(az), sin(zc) * cos(az), cos(zc)};
                double l = pvacc_sky_radiance(map, d[0], d[1], d[2]) * sin(zc) * dz * 2 * M_PI / columns;
                for (int k = 0; k < N; ++k)
                    on_map[k] += l * fmax(0.0, d[0] * normals[k][0] + d[1] * normals[k][1] + d[2] * normals[k][2]);
            }
        }
    }
    for (int k = 0; k < N; ++k) {
        floor_weight w = {0, {normals[k][0], normals[k][1], normals[k][2]}};
        double exact = 0;
        for (uint32_t i = first; i < first + count; ++i) {
            pvacc_sky *sky;
            if (!(dhi[i] > 0) || pvacc_sky_create_perez(context, s_alt[i], s_az[i], dhi[i], dni[i],
                                                        first_day[month[i]] + day[i], &sky) != PVACC_OK)
                continue;
            double mu = s_alt[i] > 0 ? sin(s_alt[i] * M_PI / 180) : 0.5;
            exact += ref_sky_integral(perez_radiance, sky, weight_of, &w, mu, s_az[i] * M_PI / 180, 2e-4 * dhi[i]);
            pvacc_sky_destroy(sky);
        }
        printf("  Sydney December, %-12s diffuse on the map %.2f, hour by hour %.2f Wh/m2 (%+.3f %%)\n", names[k],
               on_map[k], exact, 100 * (on_map[k] / exact - 1));
        if (!(fabs(on_map[k] / exact - 1) <= 2e-3)) fail_msg("%s: map %.3f vs hourly %.3f", names[k], on_map[k], exact);
    }
    pvacc_sky_destroy(map);
    pvacc_weather_destroy(sydney);
}

/* A weather sky written and read back is the same sky: the same job gives
 * the same bits.  Damaged files are refused, naming the file and the fault. */
static void expect_file_refusal(const char *path, const char *fault)
{
    pvacc_sky *sky = NULL;
    assert_int_equal(pvacc_sky_read_weather(context, path, &sky), PVACC_ERROR_INVALID_ARGUMENT);
    assert_null(sky);
    const char *message = pvacc_context_last_error(context);
    printf("  refused: %s\n", message);
    assert_non_null(strstr(message, path));
    assert_non_null(strstr(message, fault));
}

static void sky_file_round_trip_and_refusals(void **state)
{
    (void)state;
    pvacc_sky *built = weather_sky(june_first, june_count, 0.2), *read = NULL;
    char path[] = "/tmp/pvacc_sky_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    ASSERT_OK(context, pvacc_sky_write_weather(built, path));
    ASSERT_OK(context, pvacc_sky_read_weather(context, path, &read));
    pvacc_weather_sky_info a, b;
    ASSERT_OK(context, pvacc_sky_get_weather_info(built, &a));
    ASSERT_OK(context, pvacc_sky_get_weather_info(read, &b));
    assert_memory_equal(&a, &b, sizeof a);
    pvacc_scene *scene;
    ASSERT_OK(context, pvacc_scene_create(context, &scene));
    ASSERT_OK(context, pvacc_scene_commit(scene));
    enum { N = 3 };
    double positions[3 * N] = {0, 0, 0, 10, 0, 0, 20, 0, 0}, normals[3 * N] = {0, 0, 1, 0, -1, 0, 0.7071, 0, 0.7071};
    uint32_t cells[N] = {0, 1, 2};
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, N};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = 256;
    double acc[2][N], err[2][N];
    pvacc_sky *skies[2] = {built, read};
    for (int k = 0; k < 2; ++k) {
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, skies[k], &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_run(job));
        ASSERT_OK(context, pvacc_job_get_point_results(job, acc[k], err[k], NULL, NULL, NULL));
        pvacc_job_destroy(job);
    }
    assert_memory_equal(acc[0], acc[1], sizeof acc[0]);
    assert_memory_equal(err[0], err[1], sizeof err[0]);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(read);
    /* the file's bytes, damaged in turn */
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *bytes = malloc((size_t)size);
    assert_int_equal(fread(bytes, 1, (size_t)size, f), (size_t)size);
    fclose(f);
    struct { const char *what; long at; unsigned char value; long length; } damage[] = {
        {"not a pvacc weather sky", 0, 'X', size},
        {"of another format version", 24, 99, size},
        {"truncated", -1, 0, size / 2},
        {"longer than its header says", -1, 0, size + 1},
        {"a radiance is negative", 56 + 8 * 209 + 3, 0xbf, size}, /* the first pixel's sign byte */
    };
    for (size_t d = 0; d < sizeof damage / sizeof damage[0]; ++d) {
        unsigned char *copy = calloc((size_t)damage[d].length + 1, 1);
        memcpy(copy, bytes, (size_t)(damage[d].length < size ? damage[d].length : size));
        if (damage[d].at >= 0) copy[damage[d].at] = damage[d].value;
        f = fopen(path, "wb");
        fwrite(copy, 1, (size_t)damage[d].length, f);
        fclose(f);
        free(copy);
        expect_file_refusal(path, damage[d].what);
    }
    free(bytes);
    expect_file_refusal("/nonexistent/pvacc.sky", "cannot be opened");
    /* only a weather sky is written */
    pvacc_sky *uniform;
    ASSERT_OK(context, pvacc_sky_create_uniform(context, &uniform));
    assert_int_equal(pvacc_sky_write_weather(uniform, path), PVACC_ERROR_INVALID_ARGUMENT);
    pvacc_sky_destroy(uniform);
    remove(path);
    pvacc_sky_destroy(built);
}

/* The floor of a 1 x 1 x c well under June's skies and suns: exact by the
 * hourly quadrature through f(w); footprints make the cell mean an area
 * integral at any grid. */
static void well_floor_through_f(void **state)
{
    (void)state;
    pvacc_sky *sky = weather_sky(june_first, june_count, 0);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    const double depths[2] = {0.25, 1.0};
    for (int k = 0; k < 2; ++k) {
        pvacc_scene *scene = ref_well_scene(context, 1, 1, depths[k], 1, NULL);
        enum { G = 8 };
        double positions[3 * G * G], normals[3 * G * G], triangles[2 * 9 * G * G];
        uint64_t first[G * G + 1];
        for (int i = 0; i < G; ++i)
            for (int j = 0; j < G; ++j) {
                int p = i * G + j;
                double x0 = (double)i / G, x1 = (i + 1.0) / G, y0 = (double)j / G, y1 = (j + 1.0) / G;
                positions[3 * p] = 0.5 * (x0 + x1), positions[3 * p + 1] = 0.5 * (y0 + y1), positions[3 * p + 2] = 0;
                normals[3 * p] = 0, normals[3 * p + 1] = 0, normals[3 * p + 2] = 1;
                double t[18] = {x0, y0, 0, x1, y0, 0, x1, y1, 0, x0, y0, 0, x1, y1, 0, x0, y1, 0};
                memcpy(triangles + 18 * p, t, sizeof t);
                first[p] = 2 * (uint64_t)p;
            }
        first[G * G] = 2 * G * G;
        pvacc_points points = {G * G, positions, normals, NULL, NULL, NULL, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = 512;
        settings.seed = 5;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_set_point_footprints(job, first, triangles));
        ASSERT_OK(context, pvacc_job_run(job));
        pvacc_cell_result cell;
        ASSERT_OK(context, pvacc_job_get_cell_results(job, &cell));
        floor_weight w = {depths[k], {0, 0, 1}};
        double q = hourly_quadrature(june_first, june_count, &w, 0) / info.reference_wh_m2;
        printf("  June, well floor c = %.2f: Acc %.5f +- %.5f  f(w) quadrature %.5f (%.2f sigma)\n", depths[k],
               cell.acc_mean, cell.acc_mean_stderr, q, (cell.acc_mean - q) / cell.acc_mean_stderr);
        if (!(fabs(cell.acc_mean - q) <= 4 * cell.acc_mean_stderr + 0.003 * q))
            fail_msg("well c = %g: %.6f vs %.6f", depths[k], cell.acc_mean, q);
        pvacc_job_destroy(job);
        pvacc_scene_destroy(scene);
    }
    pvacc_sky_destroy(sky);
}

/* Bitwise the same cell tallies for one seed on 1 and 2 threads. */
static void tallies_are_deterministic(void **state)
{
    (void)state;
    pvacc_sky *sky = weather_sky(june_first, 24 * 7, 0.2);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    enum { N = 64 };
    double positions[3 * N], normals[3 * N];
    uint32_t cells[N];
    for (int p = 0; p < N; ++p) {
        positions[3 * p] = (p % 8 + 0.5) / 8, positions[3 * p + 1] = (p / 8 + 0.5) / 8, positions[3 * p + 2] = 0;
        normals[3 * p] = 0, normals[3 * p + 1] = 0, normals[3 * p + 2] = 1;
        cells[p] = (uint32_t)(p % 3);
    }
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, 3};
    double *t[2];
    for (int run = 0; run < 2; ++run) {
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = 128;
        settings.threads = run + 1;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_enable_cell_tallies(job));
        ASSERT_OK(context, pvacc_job_run(job));
        t[run] = malloc(sizeof(double) * 3 * info.bin_count);
        ASSERT_OK(context, pvacc_job_get_cell_tallies(job, t[run]));
        pvacc_job_destroy(job);
    }
    assert_memory_equal(t[0], t[1], sizeof(double) * 3 * info.bin_count);
    free(t[0]), free(t[1]);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(sky);
}

/* Paired tiles under a weather sky (an adaptive job): each member's tally
 * adds its tile's shift, so every cell's tally row still sums to its mean
 * Acc; bitwise the same on 1 and 2 threads; the well floor's mean within
 * 4 sigma + 0.3 % of the f(w) quadrature, as without tiles. */
static void paired_tiles_keep_tallies(void **state)
{
    (void)state;
    pvacc_sky *sky = weather_sky(june_first, june_count, 0);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    const double depth = 0.5;
    pvacc_scene *scene = ref_well_scene(context, 1, 1, depth, 1, NULL);
    enum { G = 16, N = G * G };
    static double positions[3 * N], normals[3 * N];
    static uint32_t cells[N];
    for (int p = 0; p < N; ++p) {
        positions[3 * p] = (p % G + 0.5) / G, positions[3 * p + 1] = (p / G + 0.5) / G, positions[3 * p + 2] = 0;
        normals[3 * p] = 0, normals[3 * p + 1] = 0, normals[3 * p + 2] = 1;
        cells[p] = (uint32_t)(p / (N / 2)); /* two halves of the floor */
    }
    pvacc_points points = {N, positions, normals, NULL, cells, NULL, 2};
    double *t[3], mean[3][2], stderr_mean[3][2];
    uint64_t samples[3] = {0, 0, 0};
    for (int run = 0; run < 3; ++run) { /* paired on 1 and 2 threads, then on its own */
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.target_stderr = 0.01;
        settings.min_samples = 64;
        settings.max_samples = 4096;
        settings.seed = 9;
        settings.threads = run == 0 ? 1 : 2;
        pvacc_job *job;
        ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
        ASSERT_OK(context, pvacc_job_enable_cell_tallies(job));
        ASSERT_OK(context, pvacc_job_set_paired_tiles(job, run < 2 ? 4 : 0));
        ASSERT_OK(context, pvacc_job_run(job));
        static double acc[N], acc_stderr[N], sf[N], sf_stderr[N];
        static uint32_t point_samples[N];
        ASSERT_OK(context, pvacc_job_get_point_results(job, acc, acc_stderr, sf, sf_stderr, point_samples));
        for (int p = 0; p < N; ++p) samples[run] += point_samples[p];
        t[run] = malloc(sizeof(double) * 2 * info.bin_count);
        ASSERT_OK(context, pvacc_job_get_cell_tallies(job, t[run]));
        pvacc_cell_result cell[2];
        ASSERT_OK(context, pvacc_job_get_cell_results(job, cell));
        for (int c = 0; c < 2; ++c) {
            double sum = 0;
            for (uint32_t b = 0; b < info.bin_count; ++b) sum += t[run][c * info.bin_count + b];
            if (!(fabs(sum - cell[c].acc_mean) <= 1e-9))
                fail_msg("cell %d: tallies sum to %.12f, its mean is %.12f", c, sum, cell[c].acc_mean);
            mean[run][c] = cell[c].acc_mean, stderr_mean[run][c] = cell[c].acc_mean_stderr;
        }
        pvacc_job_destroy(job);
    }
    assert_memory_equal(t[0], t[1], sizeof(double) * 2 * info.bin_count);
    assert_memory_equal(mean[0], mean[1], sizeof mean[0]);
    printf("  paired tiles: %.0f samples a point, on its own %.0f\n", (double)samples[0] / N, (double)samples[2] / N);
    if (!memcmp(mean[0], mean[2], sizeof mean[0])) fail_msg("the tiles did not pair: the same means as on its own");
    /* the whole floor: the halves' mean (equal weights), its error from theirs (the halves' tiles are apart) */
    floor_weight w = {depth, {0, 0, 1}};
    double q = hourly_quadrature(june_first, june_count, &w, 0) / info.reference_wh_m2;
    double m = 0.5 * (mean[0][0] + mean[0][1]);
    double se = 0.5 * sqrt(stderr_mean[0][0] * stderr_mean[0][0] + stderr_mean[0][1] * stderr_mean[0][1]);
    printf("  June, well floor c = %.2f, paired tiles: Acc %.5f +- %.5f  f(w) quadrature %.5f (%.2f sigma)\n", depth,
           m, se, q, (m - q) / se);
    if (!(fabs(m - q) <= 4 * se + 0.003 * q)) fail_msg("paired well: %.6f vs %.6f", m, q);
    double m0 = 0.5 * (mean[2][0] + mean[2][1]);
    double se0 = 0.5 * sqrt(stderr_mean[2][0] * stderr_mean[2][0] + stderr_mean[2][1] * stderr_mean[2][1]);
    printf("  the same on its own: Acc %.5f +- %.5f (%.2f sigma)\n", m0, se0, (m0 - q) / se0);
    free(t[0]), free(t[1]), free(t[2]);
    pvacc_scene_destroy(scene);
    pvacc_sky_destroy(sky);
}

/* Two points in two cells, above or in the 1 x 1 well of depth 0.5, under
 * sky at a fixed count, with cell tallies: their values, error bars, cells,
 * tallies (cell by cell, bins each; the caller frees them) and the counts. */
typedef struct two_points {
    double acc[2], err[2];
    pvacc_cell_result cell[2];
    double *tallies;
    uint32_t bins;
    pvacc_job_stats stats;
} two_points;

static void run_two_points(const pvacc_sky *sky, const double positions[6], const double normals[6],
                           uint32_t samples, uint64_t seed, two_points *out)
{
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    pvacc_scene *scene = ref_well_scene(context, 1, 1, 0.5, 1, NULL);
    uint32_t cells[2] = {0, 1};
    pvacc_points points = {2, positions, normals, NULL, cells, NULL, 2};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.samples = samples;
    settings.seed = seed;
    pvacc_job *job;
    ASSERT_OK(context, pvacc_job_create(context, scene, sky, &points, &settings, &job));
    ASSERT_OK(context, pvacc_job_enable_cell_tallies(job));
    ASSERT_OK(context, pvacc_job_run(job));
    ASSERT_OK(context, pvacc_job_get_point_results(job, out->acc, out->err, NULL, NULL, NULL));
    ASSERT_OK(context, pvacc_job_get_cell_results(job, out->cell));
    out->bins = info.bin_count;
    out->tallies = malloc(sizeof(double) * 2 * info.bin_count);
    assert_non_null(out->tallies);
    ASSERT_OK(context, pvacc_job_get_cell_tallies(job, out->tallies));
    ASSERT_OK(context, pvacc_job_get_stats(job, &out->stats));
    pvacc_job_destroy(job);
    pvacc_scene_destroy(scene);
}

/* Each cell's tallies (the exact suns' gathered per cell among them) sum to its mean. */
static void expect_tallies_sum_to_means(const two_points *r)
{
    for (int c = 0; c < 2; ++c) {
        double row = 0;
        for (uint32_t b = 0; b < r->bins; ++b) row += r->tallies[(size_t)c * r->bins + b];
        ASSERT_NEAR("  its tallies sum to its mean", row, r->cell[c].acc_mean, 1e-9);
    }
}

/* A sky of suns alone (chicago.epw with DHI set to 0, no ground light):
 * above a well's rim no occluder can reach any direction, so every sun whose
 * disc lies wholly above the horizon and in front of the face is integrated
 * exactly (estimator.c, split_suns): no sun ray, sigma 0 where all are, the
 * value the suns' closed form; on the floor the suns the walls may block are
 * sampled, within 4 sigma of f(w)'s quadrature; the cells' tallies (the exact
 * suns' gathered per cell) still sum to their means. */
static void open_suns_are_exact(void **state)
{
    (void)state;
    pvacc_weather *beam = chicago_variant(NULL, 1, -1);
    pvacc_sky *sky = weather_sky_of(beam, june_first, june_count, 0);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    assert_true(info.diffuse_horizontal_wh_m2 == 0);
    const double positions[6] = {0.5, 0.5, 2.0, 0.5, 0.5, 0}, normals[6] = {0, 0, 1, 0, 0, 1};
    two_points r;
    run_two_points(sky, positions, normals, 256, 3, &r);
    /* the suns' closed form: DNI times the disc's mean cosine, the disc wholly above the horizon */
    double open = 0, cut = 0;
    for (uint32_t i = june_first; i < june_first + june_count; ++i) {
        if (!(altitude[i] > 0 && dni[i] > 0)) continue;
        double a = altitude[i] * M_PI / 180;
        if (a > 0.2665 * M_PI / 180) open += dni[i] * sin(a) * 0.5 * (1 + cos(0.2665 * M_PI / 180));
        else cut++;
    }
    open /= info.reference_wh_m2;
    printf("  suns alone, above the rim: Acc %.7f +- %.2g, closed form %.7f (%.0f suns cut by the horizon)\n", r.acc[0],
           r.err[0], open, cut);
    if (cut == 0) {
        assert_true(r.err[0] == 0);
        ASSERT_NEAR("  above the rim against the closed form", r.acc[0], open, 1e-9 * open);
    }
    printf("  suns alone, the floor's centre: Acc %.5f +- %.5f; %llu sun rays traced\n", r.acc[1], r.err[1],
           (unsigned long long)r.stats.sun_rays);
    assert_true(r.err[1] > 0 && r.acc[1] < r.acc[0]); /* the walls shade it in part: sampled */
    expect_tallies_sum_to_means(&r);
    free(r.tallies);
    pvacc_sky_destroy(sky);
    pvacc_weather_destroy(beam);
}

/* The mean over the sun's disc (uniform in solid angle, half angle
 * PV_SUN_HALF_ANGLE) of max(0, n . d) for the directions d above the horizon:
 * what a sun cut by the horizon or by the face's plane gives, by the midpoint
 * rule over rings (uniform in cos) and azimuths; a sun wholly above both has
 * the closed form n . s (1 + cos alpha) / 2. */
static double cut_disc_cosine(const double s[3], const double n[3])
{
    const double alpha = 0.2665 * M_PI / 180, cos_max = cos(alpha);
    const double ns = n[0] * s[0] + n[1] * s[1] + n[2] * s[2];
    if (s[2] > sin(alpha) && ns > sin(alpha)) return ns * 0.5 * (1 + cos_max);
    if (s[2] < -sin(alpha) || ns < -sin(alpha)) return 0; /* wholly below or behind */
    double t[3], b[3]; /* a basis around s */
    const double helper[3] = {fabs(s[0]) < 0.9 ? 1 : 0, fabs(s[0]) < 0.9 ? 0 : 1, 0};
    t[0] = helper[1] * s[2] - helper[2] * s[1], t[1] = helper[2] * s[0] - helper[0] * s[2];
    t[2] = helper[0] * s[1] - helper[1] * s[0];
    const double tl = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    for (int k = 0; k < 3; ++k) t[k] /= tl;
    b[0] = s[1] * t[2] - s[2] * t[1], b[1] = s[2] * t[0] - s[0] * t[2], b[2] = s[0] * t[1] - s[1] * t[0];
    enum { RINGS = 256, AZIMUTHS = 1024 };
    double sum = 0;
    for (int r = 0; r < RINGS; ++r) {
        const double ct = 1 - (r + 0.5) / RINGS * (1 - cos_max), st = sqrt(1 - ct * ct);
        for (int a = 0; a < AZIMUTHS; ++a) {
            const double phi = 2 * M_PI * (a + 0.5) / AZIMUTHS, x = st * cos(phi), y = st * sin(phi);
            double d[3];
            for (int k = 0; k < 3; ++k) d[k] = x * t[k] + y * b[k] + ct * s[k];
            const double c = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            if (d[2] > 0 && c > 0) sum += c;
        }
    }
    return sum / (RINGS * AZIMUTHS);
}

/* A month of suns at the horizon: chicago.epw's March beam (DHI set to 0, no
 * ground light) at latitude 89 N, where the sun circles within a few degrees
 * of the horizon and, around the equinox, for days within its own radius of
 * it.  Above the well's rim no occluder reaches the sky, so the suns wholly
 * above the horizon and in front of the face are exact (split_suns) and the
 * discs the horizon or the face's plane cuts are sampled: the two parts
 * together must give the quadrature of the cut discs, within 4 sigma, on a
 * horizontal and on a vertical face; the tallies still sum to the means. */
static void suns_cut_by_the_horizon(void **state)
{
    (void)state;
    pvacc_weather *polar = chicago_variant("LOCATION,Polar (test),,,TMY3,725300,89.5,-87.92,-6.0,0.0\n", 1, 800);
    static double p_alt[8760], p_az[8760];
    pvacc_weather_get_sun_positions(polar, p_alt, p_az);
    uint32_t first, count;
    month_hours(3, &first, &count);
    pvacc_sky *sky = weather_sky_of(polar, first, count, 0);
    pvacc_weather_sky_info info;
    ASSERT_OK(context, pvacc_sky_get_weather_info(sky, &info));
    const double positions[6] = {0.5, 0.5, 2.0, 0.5, 0.5, 2.0}, normals[6] = {0, 0, 1, 1, 0, 0};
    two_points r;
    run_two_points(sky, positions, normals, 1024, 5, &r);
    const double alpha = 0.2665 * M_PI / 180;
    for (int p = 0; p < 2; ++p) {
        const double *n = normals + 3 * p;
        double whole = 0, cut_part = 0;
        int suns = 0, cut = 0;
        for (uint32_t i = first; i < first + count; ++i) {
            if (!(p_alt[i] > 0)) continue;
            const double a = p_alt[i] * M_PI / 180, z = p_az[i] * M_PI / 180;
            const double s[3] = {cos(a) * sin(z), cos(a) * cos(z), sin(a)};
            const double e = 800 * cut_disc_cosine(s, n);
            suns++;
            const double ns = n[0] * s[0] + n[1] * s[1] + n[2] * s[2];
            if (e > 0 && (s[2] <= sin(alpha) || ns <= sin(alpha))) cut++, cut_part += e;
            whole += e;
        }
        whole /= info.reference_wh_m2, cut_part /= info.reference_wh_m2;
        printf("  latitude 89.5 N, March, suns alone, normal (%g, %g, %g): Acc %.6f +- %.6f, quadrature %.6f "
               "(%.1f sigma); %d suns, %d cut (%.1f %% of the light)\n",
               n[0], n[1], n[2], r.acc[p], r.err[p], whole, fabs(r.acc[p] - whole) / r.err[p], suns, cut,
               100 * cut_part / whole);
        assert_true(cut > 0); /* the cut branch runs; on the wall it carries real weight */
        assert_true(n[2] > 0 || cut_part > 0.01 * whole);
        assert_true(r.err[p] > 0);
        if (!(fabs(r.acc[p] - whole) <= 4 * r.err[p]))
            fail_msg("normal %d: %.6f vs %.6f +- %.6f", p, r.acc[p], whole, r.err[p]);
    }
    expect_tallies_sum_to_means(&r);
    printf("  %llu sun rays traced\n", (unsigned long long)r.stats.sun_rays);
    free(r.tallies);
    pvacc_sky_destroy(sky);
    pvacc_weather_destroy(polar);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(totals_and_shares),
        cmocka_unit_test(refusals),
        cmocka_unit_test(open_planes_match_the_hourly_quadrature),
        cmocka_unit_test(map_holds_horizon_bands),
        cmocka_unit_test(sky_file_round_trip_and_refusals),
        cmocka_unit_test(well_floor_through_f),
        cmocka_unit_test(tallies_are_deterministic),
        cmocka_unit_test(paired_tiles_keep_tallies),
        cmocka_unit_test(open_suns_are_exact),
        cmocka_unit_test(suns_cut_by_the_horizon),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
