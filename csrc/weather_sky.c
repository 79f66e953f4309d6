/* weather_sky.c - a weather period as one cumulative sky (DESIGN.md 6.1):
 * the hours' Perez skies summed into a radiance map, each hour's sun kept as
 * its own disc, and per sky patch the share of every hour, so that a single
 * bake gives the period's totals and its cell tallies split them by hour. */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "perez.h"
#include "sky.h"
#include "sun_position.h"

/* Tregenza's rows: patches per 12-degree band of altitude, the cap last. */
static const int patch_row_counts[7] = {30, 30, 24, 24, 18, 12, 6};
static const int patch_row_first[8] = {0, 30, 60, 84, 108, 126, 138, 144};

static int patch_of(double altitude_deg, double azimuth_deg)
{
    if (altitude_deg >= 84) return PVACC_SKY_PATCHES - 1;
    int row = (int)(altitude_deg / 12);
    if (row > 6) row = 6;
    int count = patch_row_counts[row], k = (int)(azimuth_deg * count / 360.0);
    if (k >= count) k = count - 1;
    if (k < 0) k = 0;
    return patch_row_first[row] + k;
}

int pvacc_sky_patch_of_direction(double x, double y, double z)
{
    double length = sqrt(x * x + y * y + z * z);
    if (!(length > 0) || !(z > 0)) return -1;
    double azimuth = atan2(x, y) * 180 / M_PI;
    if (azimuth < 0) azimuth += 360;
    return patch_of(asin(fmin(z / length, 1.0)) * 180 / M_PI, azimuth);
}

/* Zenith angles (degrees) of the map's upper rows' edges, 0 to 90: rows of
 * h = 1 / pixels_per_degree, halved twice and thrice towards the horizon
 * (h/2 below 6h, h/4 below 2h, h/8 below h altitude).  A piecewise-constant
 * row multiplies its value by the row's exact cos Z weight, which varies
 * relatively most near the horizon: there an hour whose gradation is
 * positive only in a band a few degrees high (a < -1, b near 0: TMY3 hours
 * under a high summer sun) would be normalised to DHI on too coarse a row and
 * its light on walls come out up to 25 % low (-4 % on a month's walls with 1
 * degree rows; -0.06 % with these).  Returns the row count, 90 / h + 14. */
static uint32_t graded_row_edges(uint32_t pixels_per_degree, double *zenith_deg)
{
    const double h = 1.0 / pixels_per_degree;
    uint32_t n = 0;
    const uint32_t coarse = 90 * pixels_per_degree - 6;
    for (uint32_t r = 0; r < coarse; ++r) zenith_deg[n++] = r * h;
    for (int r = 0; r < 8; ++r) zenith_deg[n++] = 90 - 6 * h + r * h / 2;
    for (int r = 0; r < 4; ++r) zenith_deg[n++] = 90 - 2 * h + r * h / 4;
    for (int r = 0; r < 8; ++r) zenith_deg[n++] = 90 - h + r * h / 8;
    zenith_deg[n] = 90;
    return n;
}
#define PV_GRADED_EXTRA_ROWS 14

void pvacc_weather_sky_options_init(pvacc_weather_sky_options *options)
{
    if (!options) return;
    options->albedo = 0.2;
    options->pixels_per_degree = 1;
}

typedef struct period_data {
    int32_t *year, *month, *day, *hour;
    double *ghi, *dni, *dhi, *altitude, *azimuth;
} period_data;

static void period_free(period_data *p)
{
    free(p->year), free(p->month), free(p->day), free(p->hour);
    free(p->ghi), free(p->dni), free(p->dhi), free(p->altitude), free(p->azimuth);
}

static int period_read(const pvacc_weather *weather, uint32_t n, period_data *p)
{
    memset(p, 0, sizeof *p);
    p->year = malloc(n * sizeof(int32_t)), p->month = malloc(n * sizeof(int32_t));
    p->day = malloc(n * sizeof(int32_t)), p->hour = malloc(n * sizeof(int32_t));
    p->ghi = malloc(n * sizeof(double)), p->dni = malloc(n * sizeof(double)), p->dhi = malloc(n * sizeof(double));
    p->altitude = malloc(n * sizeof(double)), p->azimuth = malloc(n * sizeof(double));
    if (!p->year || !p->month || !p->day || !p->hour || !p->ghi || !p->dni || !p->dhi || !p->altitude ||
        !p->azimuth)
        return 0;
    pvacc_weather_get_hours(weather, p->year, p->month, p->day, p->hour, p->ghi, p->dni, p->dhi);
    pvacc_weather_get_sun_positions(weather, p->altitude, p->azimuth);
    return 1;
}

/* The hours are summed in a fixed number of chunks, each into its own map,
 * and the chunks' maps in order: the same sums on any number of threads. */
#define PV_WEATHER_CHUNKS 8
/* Nodes of the per-hour indicatrix table. */
#define PV_INDICATRIX_NODES 2048
/* Runs of one patch in a map row: at most Tregenza's 30 per row. */
#define PV_MAX_RUNS 32

typedef struct sky_build {
    const period_data *all;
    uint32_t first_hour, hour_count, width, height, upper;
    const double *row_cos, *row_band, *row_solid;
    const float *col_sin, *col_cos;
    const int16_t *pixel_patch;
    const float *node_gamma, *node_cos; /* gamma and cos gamma at the indicatrix table's nodes */
    const uint32_t *run_ends; /* per row, PV_MAX_RUNS: where each run of one patch ends (width last) */
    const double *uniform_patch; /* each patch's solid angle in the map: a uniform sky's patch radiances */
    double *chunk_sums;     /* PV_WEATHER_CHUNKS x upper x width */
    float *shares;          /* (patches + 1) x hour_count */
    atomic_int next_chunk;
    atomic_int out_of_memory;
} sky_build;

/* One row of an hour's pixels: the gradation (finite) times the indicatrix,
 * linearly interpolated in its table over q = sin(gamma / 2); negative
 * values are 0.  In float (the map's own precision: gamma to ~1e-5 rad at
 * half a degree from the sun), without branches or libm calls, so that it
 * vectorises eight pixels at a time where the processor has AVX2. */
__attribute__((target_clones("avx2", "default"))) static void
indicatrix_row(uint32_t width, const float *restrict col_sin, const float *restrict col_cos, float sx, float sy,
               float szz, float gradation, const float *restrict table, float *restrict out)
{
    for (uint32_t c = 0; c < width; ++c) {
        float cos_gamma = col_sin[c] * sx + col_cos[c] * sy + szz;
        /* sin^2(gamma / 2), which rounding can push a hair below 0 or above 1 */
        float x = sqrtf(fabsf(0.5f - 0.5f * cos_gamma)) * PV_INDICATRIX_NODES;
        int q = (int)x;
        q = q < PV_INDICATRIX_NODES ? q : PV_INDICATRIX_NODES - 1;
        float f = x - q, t0 = table[q], t1 = table[q + 1];
        float value = gradation * (t0 + f * (t1 - t0));
        out[c] = value > 0 ? value : 0;
    }
}

/* The hour's indicatrix 1 + c exp(d gamma) + e cos^2 gamma at the table's
 * nodes, with exp as 2^t: t rounded to the integer n (the float trick of
 * adding 1.5 * 2^23), 2^(t - n) from Cephes' degree-6 polynomial on [-1/2,
 * 1/2] (relative error 2e-7, the float table's own rounding) and 2^n put in
 * the exponent bits.  libm's exp at 2049 nodes for each of a year's 4000
 * daylight hours was a fifth of the sky's build.  The caller keeps t within
 * [-126, 126] (|d| pi / ln 2 < 120): no clamp, which would keep the loop
 * from vectorising. */
__attribute__((target_clones("avx2", "default"))) static void
indicatrix_table(float c, float d_log2e, float e, const float *restrict node_gamma, const float *restrict node_cos,
                 float *restrict table)
{
    for (int q = 0; q <= PV_INDICATRIX_NODES; ++q) {
        float t = d_log2e * node_gamma[q];
        float n = (t + 12582912.0f) - 12582912.0f;
        float f = t - n;
        float power = (((((1.535336188319500e-4f * f + 1.339887440266574e-3f) * f + 9.618437357674640e-3f) * f +
                         5.550332471162809e-2f) * f + 2.402264791363012e-1f) * f + 6.931472028550421e-1f) * f + 1.0f;
        int32_t bits = ((int32_t)n + 127) * (1 << 23);
        float two_n;
        memcpy(&two_n, &bits, sizeof two_n);
        table[q] = 1.0f + c * (power * two_n) + e * (node_cos[q] * node_cos[q]);
    }
}

/* A row's sums over its runs of one patch (ends: where each run ends, the
 * row's width last), each in double from four partial sums (a fixed order),
 * into run_sums; returns the row's total.  One call per row: a call per run
 * through the clone's dispatch cost a tenth of the build. */
__attribute__((target_clones("avx2", "default"))) static double
row_run_sums(const float *restrict v, uint32_t width, const uint32_t *restrict ends, double *restrict run_sums)
{
    double row = 0;
    for (uint32_t c0 = 0, run = 0; c0 < width; c0 = ends[run++]) {
        const uint32_t n = ends[run] - c0;
        const float *x = v + c0;
        double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
        uint32_t i = 0;
        for (; i + 4 <= n; i += 4) s0 += x[i], s1 += x[i + 1], s2 += x[i + 2], s3 += x[i + 3];
        for (; i < n; ++i) s0 += x[i];
        run_sums[run] = (s0 + s1) + (s2 + s3);
        row += run_sums[run];
    }
    return row;
}

/* sum += scale * values, n of them. */
__attribute__((target_clones("avx2", "default"))) static void
add_scaled(double *restrict sum, const float *restrict values, double scale, size_t n)
{
    for (size_t j = 0; j < n; ++j) sum[j] += scale * values[j];
}

/* Adds the diffuse skies of hours [k0, k1) of the period into sum. */
static int add_hours(const sky_build *b, uint32_t k0, uint32_t k1, double *sum)
{
    const uint32_t upper = b->upper, width = b->width, hour_count = b->hour_count;
    float *lv = malloc((size_t)upper * width * sizeof(float)); /* the hour's pixels, before scaling */
    if (!lv) return 0;
    for (uint32_t k = k0; k < k1; ++k) {
        const uint32_t i = b->first_hour + k;
        const double dhi = b->all->dhi[i], dni = b->all->dni[i], altitude = b->all->altitude[i];
        if (!(dhi > 0)) continue;
        double horizontal = 0, hour_patch[PVACC_SKY_PATCHES] = {0};
        if (altitude > 0) {
            pvacc_perez_parameters p;
            const period_data *all = b->all;
            int day_of_year = (int)(pv_julian_day(all->year[i], all->month[i], all->day[i]) -
                                    pv_julian_day(all->year[i], 1, 1)) + 1;
            pv_perez_parameters((90 - altitude) * M_PI / 180, dhi, dni, day_of_year, &p);
            double alt = altitude * M_PI / 180, az = all->azimuth[i] * M_PI / 180;
            double s[3] = {cos(alt) * sin(az), cos(alt) * cos(az), sin(alt)};
            /* The indicatrix tabulated in q = sin(gamma / 2) = sqrt((1 - cos gamma) / 2), in which it
             * is smooth (exp(d gamma) has a cusp in cos gamma at the sun): no acos and exp per pixel,
             * and linear interpolation errs by ~1e-6 of the pixel value, far below the pixel's own
             * discretisation (docs/annual.md). */
            float table[PV_INDICATRIX_NODES + 1];
            if (fabs(p.d) * M_PI / M_LN2 < 120) {
                indicatrix_table((float)p.c, (float)(p.d / M_LN2), (float)p.e, b->node_gamma, b->node_cos, table);
            } else { /* 2^t beyond float's exponents: overcast hours under a very low sun, d < -27 */
                for (int q = 0; q <= PV_INDICATRIX_NODES; ++q)
                    table[q] = (float)pv_perez_indicatrix(&p, b->node_gamma[q], b->node_cos[q]);
            }
            /* one pass: the pixel values, their horizontal integral and each patch's radiance
             * (a row's patches are runs of columns) */
            for (uint32_t r = 0; r < upper; ++r) {
                double cz = b->row_cos[r], sz = sqrt(fmax(0.0, 1 - cz * cz)), band = b->row_band[r];
                double solid = b->row_solid[r], gradation = pv_perez_gradation(&p, cz), row_sum = 0;
                double sx = sz * s[0], sy = sz * s[1], szz = cz * s[2];
                const int16_t *patch = b->pixel_patch + (size_t)r * width;
                float *out = lv + (size_t)r * width;
                if (fabs(gradation) < 1e30) { /* and the table's values are a few units at most */
                    indicatrix_row(width, b->col_sin, b->col_cos, (float)sx, (float)sy, (float)szz, (float)gradation,
                                   table, out);
                } else { /* exp(b / cos Z) overflowed (b > 0): clamped to 0, like any non-finite value */
                    memset(out, 0, width * sizeof *out);
                }
                const uint32_t *ends = b->run_ends + (size_t)r * PV_MAX_RUNS;
                double run_sums[PV_MAX_RUNS];
                row_sum = row_run_sums(out, width, ends, run_sums);
                for (uint32_t c0 = 0, run = 0; c0 < width; c0 = ends[run++])
                    hour_patch[patch[c0]] += run_sums[run] * solid;
                horizontal += row_sum * band;
            }
        }
        if (!(horizontal > 0) || !isfinite(horizontal)) { /* twilight, or no positive Perez integral: uniform */
            memcpy(hour_patch, b->uniform_patch, sizeof hour_patch);
            for (size_t j = 0; j < (size_t)upper * width; ++j) lv[j] = 1;
            horizontal = M_PI;
        }
        const double scale = dhi / horizontal;
        add_scaled(sum, lv, scale, (size_t)upper * width);
        for (int q = 0; q < PVACC_SKY_PATCHES; ++q)
            b->shares[(size_t)q * hour_count + k] = (float)(scale * hour_patch[q]);
    }
    free(lv);
    return 1;
}

static void *sky_build_worker(void *argument)
{
    sky_build *b = argument;
    const size_t pixels = (size_t)b->upper * b->width;
    for (;;) {
        int chunk = atomic_fetch_add(&b->next_chunk, 1);
        if (chunk >= PV_WEATHER_CHUNKS) return NULL;
        uint32_t k0 = (uint32_t)((uint64_t)b->hour_count * chunk / PV_WEATHER_CHUNKS);
        uint32_t k1 = (uint32_t)((uint64_t)b->hour_count * (chunk + 1) / PV_WEATHER_CHUNKS);
        if (!add_hours(b, k0, k1, b->chunk_sums + pixels * chunk)) atomic_store(&b->out_of_memory, 1);
    }
}

pvacc_status pvacc_sky_create_weather(pvacc_context *context, const pvacc_weather *weather, uint32_t first_hour,
                                      uint32_t hour_count, const pvacc_weather_sky_options *options,
                                      pvacc_sky **out_sky)
{
    if (!context || !weather || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_sky = NULL;
    pvacc_weather_sky_options defaults;
    pvacc_weather_sky_options_init(&defaults);
    if (!options) options = &defaults;
    pvacc_weather_info info;
    pvacc_weather_get_info(weather, &info);
    if (hour_count < 1 || first_hour >= info.hour_count || hour_count > info.hour_count - first_hour)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "weather sky: hours %u..%u are not within the file's %u hours", first_hour,
                       first_hour + hour_count - 1, info.hour_count);
    if (!(options->albedo >= 0 && options->albedo <= 1))
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "weather sky: albedo %g is outside [0, 1]",
                       options->albedo);
    if (options->pixels_per_degree < 1 || options->pixels_per_degree > 8)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "weather sky: pixels_per_degree %u is not in 1..8",
                       options->pixels_per_degree);

    const uint32_t ppd = options->pixels_per_degree, width = 360 * ppd;
    const uint32_t upper = 90 * ppd + PV_GRADED_EXTRA_ROWS, height = 2 * upper;
    const uint32_t shares_rows = PVACC_SKY_PATCHES + 1;
    period_data all;
    double *row_cos = malloc(upper * sizeof(double)), *row_band = malloc(upper * sizeof(double));
    double *row_solid = malloc(upper * sizeof(double));
    float *col_sin = malloc(width * sizeof(float)), *col_cos = malloc(width * sizeof(float));
    double *sum = calloc((size_t)upper * width, sizeof(double)), *patch_sum = calloc(shares_rows, sizeof(double));
    int16_t *pixel_patch = malloc((size_t)upper * width * sizeof(int16_t));
    double *chunk_sums = calloc((size_t)PV_WEATHER_CHUNKS * upper * width, sizeof(double));
    float *map = calloc((size_t)width * height, sizeof(float));
    float *shares = calloc((size_t)shares_rows * hour_count, sizeof(float));
    double *edges = malloc((upper + 1) * sizeof(double)), *map_row_cos = malloc((height + 1) * sizeof(double));
    uint32_t *run_ends = malloc((size_t)upper * PV_MAX_RUNS * sizeof(uint32_t));
    double *sun_directions = malloc(3 * (size_t)hour_count * sizeof(double));
    double *sun_irradiance = malloc((size_t)hour_count * sizeof(double));
    uint32_t *sun_hours = malloc((size_t)hour_count * sizeof(uint32_t));
    int ok = period_read(weather, info.hour_count, &all) && row_cos && row_band && row_solid && col_sin && col_cos &&
             sum && patch_sum && pixel_patch && chunk_sums && map && shares && sun_directions && sun_irradiance &&
             sun_hours && edges && map_row_cos && run_ends;
    pvacc_status status = PVACC_OK;
    uint32_t sun_count = 0;
    if (!ok) {
        status = pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "weather sky: out of memory");
        goto done;
    }
    /* Pixel centres, the cos-weighted solid angle of a pixel (exact for a
     * piecewise-constant map: the map's horizontal integral) and its plain
     * solid angle (for the patch shares). */
    const double dphi = 2 * M_PI / width;
    graded_row_edges(ppd, edges); /* upper rows, by construction */
    for (uint32_t r = 0; r < upper; ++r) {
        double z0 = edges[r] * M_PI / 180, z1 = edges[r + 1] * M_PI / 180, zc = 0.5 * (z0 + z1);
        row_cos[r] = cos(zc);
        row_band[r] = 0.5 * (sin(z1) * sin(z1) - sin(z0) * sin(z0)) * dphi;
        row_solid[r] = (cos(z0) - cos(z1)) * dphi;
    }
    for (uint32_t r = 0; r <= upper; ++r) { /* the lower half mirrors the upper */
        map_row_cos[r] = cos(edges[r] * M_PI / 180);
        map_row_cos[height - r] = -map_row_cos[r];
    }
    map_row_cos[upper] = 0;
    for (uint32_t c = 0; c < width; ++c) {
        double az = 2 * M_PI * (c + 0.5) / width;
        col_sin[c] = (float)sin(az), col_cos[c] = (float)cos(az);
    }
    for (uint32_t r = 0; r < upper; ++r)
        for (uint32_t c = 0; c < width; ++c)
            pixel_patch[(size_t)r * width + c] =
                (int16_t)patch_of(90 - 0.5 * (edges[r] + edges[r + 1]), 360.0 * (c + 0.5) / width);

    for (uint32_t r = 0; r < upper; ++r) { /* the runs of one patch along each row */
        const int16_t *patch = pixel_patch + (size_t)r * width;
        uint32_t k = 0;
        for (uint32_t c = 1; c < width; ++c)
            if (patch[c] != patch[c - 1] && k < PV_MAX_RUNS - 1) run_ends[(size_t)r * PV_MAX_RUNS + k++] = c;
        run_ends[(size_t)r * PV_MAX_RUNS + k] = width;
    }

    double ghi_total = 0;
    for (uint32_t k = 0; k < hour_count; ++k) {
        const uint32_t i = first_hour + k;
        if (!(all.ghi[i] <= PVACC_MAX_IRRADIANCE && all.dni[i] <= PVACC_MAX_IRRADIANCE &&
              all.dhi[i] <= PVACC_MAX_IRRADIANCE)) {
            status = pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                             "weather sky: record %u (%04d-%02d-%02d hour %d) has GHI %g, DNI %g, DHI %g Wh/m2: "
                             "more than %g (PVACC_MAX_IRRADIANCE; a wrong unit?)",
                             i + 1, all.year[i], all.month[i], all.day[i], all.hour[i], all.ghi[i], all.dni[i],
                             all.dhi[i], PVACC_MAX_IRRADIANCE);
            goto done;
        }
        const double dni = all.dni[i], altitude = all.altitude[i];
        ghi_total += all.ghi[i];
        shares[(size_t)PVACC_SKY_PATCHES * hour_count + k] = (float)all.ghi[i];
        if (altitude > 0 && dni > 0) { /* DNI of an hour whose sun has set at mid-hour is dropped */
            double alt = altitude * M_PI / 180, az = all.azimuth[i] * M_PI / 180;
            double *d = sun_directions + 3 * (size_t)sun_count;
            d[0] = cos(alt) * sin(az), d[1] = cos(alt) * cos(az), d[2] = sin(alt);
            sun_irradiance[sun_count] = dni;
            sun_hours[sun_count++] = k;
        }
    }
    {
        float node_gamma[PV_INDICATRIX_NODES + 1], node_cos[PV_INDICATRIX_NODES + 1]; /* read by the workers */
        for (int q = 0; q <= PV_INDICATRIX_NODES; ++q) {
            double sin_half = (double)q / PV_INDICATRIX_NODES; /* cos gamma = 1 - 2 sin^2(gamma / 2) */
            node_gamma[q] = (float)(2 * asin(sin_half)), node_cos[q] = (float)(1 - 2 * sin_half * sin_half);
        }
        double uniform_patch[PVACC_SKY_PATCHES] = {0};
        for (uint32_t r = 0; r < upper; ++r)
            for (uint32_t c = 0; c < width; ++c) uniform_patch[pixel_patch[(size_t)r * width + c]] += row_solid[r];
        sky_build b = {&all, first_hour, hour_count, width, height, upper, row_cos, row_band, row_solid,
                       col_sin, col_cos, pixel_patch, node_gamma, node_cos, run_ends, uniform_patch, chunk_sums,
                       shares, 0, 0};
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        int thread_count = cores <= 1 ? 0 : cores > PV_WEATHER_CHUNKS ? PV_WEATHER_CHUNKS - 1 : (int)cores - 1;
        int started = 0;
        pthread_t threads[PV_WEATHER_CHUNKS];
        while (started < thread_count && pthread_create(&threads[started], NULL, sky_build_worker, &b) == 0)
            started++;
        sky_build_worker(&b); /* this thread works too (and alone if none could start) */
        for (int t = 0; t < started; ++t) pthread_join(threads[t], NULL);
        if (atomic_load(&b.out_of_memory)) {
            status = pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "weather sky: out of memory");
            goto done;
        }
        for (int chunk = 0; chunk < PV_WEATHER_CHUNKS; ++chunk)
            for (size_t j = 0; j < (size_t)upper * width; ++j) sum[j] += chunk_sums[(size_t)chunk * upper * width + j];
    }
    /* Shares: each patch's hours divided by its total. */
    for (uint32_t q = 0; q < shares_rows; ++q) {
        double total = 0;
        for (uint32_t k = 0; k < hour_count; ++k) total += shares[(size_t)q * hour_count + k];
        for (uint32_t k = 0; k < hour_count; ++k)
            shares[(size_t)q * hour_count + k] = total > 0 ? (float)(shares[(size_t)q * hour_count + k] / total) : 0;
    }
    for (size_t j = 0; j < (size_t)upper * width; ++j) map[j] = (float)sum[j];
    const float ground = (float)(options->albedo * ghi_total / M_PI);
    for (size_t j = (size_t)upper * width; j < (size_t)width * height; ++j) map[j] = ground;

done:
    period_free(&all);
    free(row_cos), free(row_band), free(row_solid), free(col_sin), free(col_cos), free(sum);
    free(patch_sum), free(chunk_sums), free(edges), free(run_ends);
    if (status != PVACC_OK) {
        free(map), free(shares), free(sun_directions), free(sun_irradiance), free(sun_hours), free(pixel_patch);
        free(map_row_cos);
        return status;
    }
    return pv_sky_adopt_cumulative(context, map, width, height, sun_count, sun_directions, sun_irradiance, sun_hours,
                                   shares, PVACC_SKY_PATCHES, hour_count, pixel_patch, map_row_cos, out_sky);
}

pvacc_status pvacc_sky_get_weather_info(const pvacc_sky *sky, pvacc_weather_sky_info *out_info)
{
    if (!sky || !out_info) return PVACC_ERROR_INVALID_ARGUMENT;
    uint32_t patches, hours;
    if (!pv_sky_patch_shares(sky, &patches, &hours)) return PVACC_ERROR_INVALID_ARGUMENT;
    const pv_sun_set *suns = pv_sky_suns(sky);
    const double up[3] = {0, 0, 1};
    memset(out_info, 0, sizeof *out_info);
    out_info->hour_count = hours;
    out_info->sun_count = suns->count;
    out_info->patch_count = patches;
    out_info->bin_count = patches + 1 + suns->count;
    out_info->diffuse_horizontal_wh_m2 = pv_sky_diffuse_horizontal(sky);
    out_info->beam_horizontal_wh_m2 = pv_suns_open(suns, up);
    out_info->reference_wh_m2 = pv_sky_reference(sky);
    return PVACC_OK;
}

pvacc_status pvacc_sky_get_patch_shares(const pvacc_sky *sky, float *out_shares)
{
    if (!sky || !out_shares) return PVACC_ERROR_INVALID_ARGUMENT;
    uint32_t patches, hours;
    const float *shares = pv_sky_patch_shares(sky, &patches, &hours);
    if (!shares) return PVACC_ERROR_INVALID_ARGUMENT;
    memcpy(out_shares, shares, sizeof(float) * (size_t)(patches + 1) * hours);
    return PVACC_OK;
}

pvacc_status pvacc_sky_get_sun_hours(const pvacc_sky *sky, uint32_t *out_hours)
{
    if (!sky || !out_hours) return PVACC_ERROR_INVALID_ARGUMENT;
    uint32_t patches, hours;
    if (!pv_sky_patch_shares(sky, &patches, &hours)) return PVACC_ERROR_INVALID_ARGUMENT;
    const pv_sun_set *suns = pv_sky_suns(sky);
    if (suns->count) memcpy(out_hours, suns->hours, sizeof(uint32_t) * suns->count);
    return PVACC_OK;
}
