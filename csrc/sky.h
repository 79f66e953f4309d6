/* sky.h - internal interface of the sky models used by the estimator. */
#ifndef PVACC_SKY_H
#define PVACC_SKY_H

#include <math.h>
#include <stdint.h>

#include "context.h"
#include "pvacc_weather.h"

/* Coarse radiance table over the sphere (rows uniform in z, columns in azimuth:
 * equal-area cells), used only to shape
 * importance densities (never as the radiance itself). */
#define PV_SKY_TABLE_ROWS 64
#define PV_SKY_TABLE_COLS 128

typedef struct pv_beam {
    int enabled;
    double direction[3];      /* unit, towards the sun */
    double normal_irradiance; /* E_bn in radiance units (L_z = 1) */
} pv_beam;

/* Solar disc of 0.533 degrees diameter. */
#define PV_SUN_HALF_ANGLE (0.2665 * M_PI / 180)

/* The suns of a sky: none, the beam, or one per daylight hour of a weather
 * period, each a 0.533 degree disc of the given normal irradiance. */
typedef struct pv_sun_set {
    uint32_t count;
    const double *directions; /* 3 per sun, unit */
    const double *irradiance; /* normal irradiance (radiance units x sr) */
    const uint32_t *hours;    /* weather: the sun's hour within the period; else NULL */
    double total;             /* sum of irradiance */
    /* Weather: the suns grouped by the hour of the day (hours mod 24), each
     * group in time order, group h ending before entry clock_hour_end[h]:
     * a pair of stratified numbers then picks the clock hour and the day, so
     * that a texel's sun rays spread over the year's sun path in two
     * dimensions (NULL: the suns in their own order). */
    const uint32_t *by_clock_hour;
    uint32_t clock_hour_end[24];
} pv_sun_set;

/* Mean over the solar disc around unit s of max(0, n.d), counting only
 * directions above the horizon (a setting sun is cut by the ground): closed
 * form when the disc is wholly in front and above, else a midpoint rule. */
double pv_sun_disc_cosine(const double s[3], const double n[3]);
/* Sum over the suns of irradiance * pv_sun_disc_cosine: their unobstructed
 * irradiance on a plane with unit normal n. */
double pv_suns_open(const pv_sun_set *suns, const double n[3]);
const pv_sun_set *pv_sky_suns(const pvacc_sky *sky);
/* Integral of the sky radiance (z > 0) times cos Z. */
double pv_sky_diffuse_horizontal(const pvacc_sky *sky);

/* A weather period's sky, taking ownership of every array (freed on failure
 * too): the cumulative radiance map (pvacc_sky_create_tabulated's layout, but
 * with rows between the zenith cosines row_cos[0] = 1 > ... > row_cos[height]
 * = -1, the lower half mirroring the upper), the suns, and per patch (ground
 * last) the share of each hour. */
pvacc_status pv_sky_adopt_cumulative(pvacc_context *context, float *map, uint32_t width, uint32_t height,
                                     uint32_t sun_count, double *sun_directions, double *sun_irradiance,
                                     uint32_t *sun_hours, float *patch_shares, uint32_t patch_count,
                                     uint32_t share_hours, int16_t *pixel_patch, double *row_cos,
                                     pvacc_sky **out_sky);
/* A weather sky's own arrays (for writing it to a file): 0 for other skies. */
typedef struct pv_cumulative_parts {
    const float *map;
    uint32_t width, height;
    const double *row_cos;      /* height + 1 */
    const int16_t *pixel_patch; /* height / 2 x width */
    const pv_sun_set *suns;
    const float *shares;        /* (patch_count + 1) x share_hours */
    uint32_t patch_count, share_hours;
} pv_cumulative_parts;
int pv_sky_cumulative_parts(const pvacc_sky *sky, pv_cumulative_parts *out);
pvacc_context *pv_sky_context(const pvacc_sky *sky);
/* pv_sky_radiance, and the sky patch of d (weather skies; -1 below the
 * horizon or for other skies) from the same map pixel. */
double pv_sky_radiance_and_patch(const pvacc_sky *sky, const double d[3], int *patch);
/* The patch shares of a weather sky (NULL otherwise). */
const float *pv_sky_patch_shares(const pvacc_sky *sky, uint32_t *patch_count, uint32_t *share_hours);

/* Exact model radiance towards unit direction d (ground below the horizon). */
double pv_sky_radiance(const pvacc_sky *sky, const double d[3]);
/* Table value for unit direction d (nearest cell). */
float pv_sky_table_lookup(const pvacc_sky *sky, const double d[3]);
/* The table's brightest local peaks (cells brighter than their eight
 * neighbours, at most PV_SKY_PEAKS): small bright sources such as a sun in a
 * map, which a per-point importance cell's probes can miss.  Returns their
 * count; directions (unit, the cell's centre) and values. */
#define PV_SKY_PEAKS 32
uint32_t pv_sky_peaks(const pvacc_sky *sky, const double (**directions)[3], const float **values);
/* Whether the table's row just above the horizon is brighter than the row
 * above it somewhere (a sky brighter towards the horizon: its band can fall
 * between an importance cell's probes). */
int pv_sky_brightens_at_horizon(const pvacc_sky *sky);
/* E_ref, the normaliser of Acc. */
double pv_sky_reference(const pvacc_sky *sky);
/* Unobstructed diffuse (sky + ground) irradiance on a plane with unit normal n,
 * beam excluded. */
double pv_sky_open_diffuse(const pvacc_sky *sky, const double n[3]);
/* Largest radiance anywhere (sky or ground), for bounds. */
double pv_sky_max_radiance(const pvacc_sky *sky);
/* 1 when the radiance is the same constant over the whole upper hemisphere
 * (and the ground is another constant): cosine sampling is then optimal. */
int pv_sky_is_piecewise_uniform(const pvacc_sky *sky);
/* 1 when the ground below the horizon has zero radiance. */
int pv_sky_ground_is_black(const pvacc_sky *sky);
const pv_beam *pv_sky_beam(const pvacc_sky *sky);

#endif
