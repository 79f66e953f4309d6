/*
 * pvacc_weather.h - weather files and the sun's position: the inputs of
 * irradiation over a period (shared/DESIGN.md section 6.1).
 *
 * These functions need no Embree; the EPW reader reports its errors on a
 * context (pvacc_context_last_error), naming the line and field at fault.
 */
#ifndef PVACC_WEATHER_H
#define PVACC_WEATHER_H

#include "pvacc.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------ sun position
 *
 * Geometric (no refraction), topocentric position of the sun's centre for a
 * time in UT and a place (latitude +N, longitude +E, degrees): Meeus'
 * low-accuracy solar coordinates (Astronomical Algorithms ch. 25) with the
 * main nutation term, apparent sidereal time and the solar parallax.
 * Measured against NREL SPA (pvlib) every 7th hour of 1976-2030 at five
 * latitudes: within 0.01 degree in altitude and in azimuth x cos(altitude)
 * (tests/reference/test_sun_position.py); on SPA's published test case within
 * 0.006 degree (tests/c/test_sun.c).  Azimuth from north towards east, as
 * everywhere in pvacc.  PVACC_ERROR_INVALID_ARGUMENT for a date outside
 * 1900-2100 or not in the calendar, an hour outside [0, 24], a latitude
 * outside [-90, 90] or a non-finite longitude. */
PVACC_API pvacc_status pvacc_sun_position(int year, int month, int day, double hour_ut,
                                          double latitude_deg, double longitude_deg,
                                          double *out_altitude_deg, double *out_azimuth_deg);

/* ----------------------------------------------------------- weather files
 *
 * An EnergyPlus weather file (EPW): its LOCATION line and its hourly records
 * (DESIGN.md 6.1).  A record's hour (1-24) covers the hour ending at its time
 * stamp, local standard time; irradiation fields, 1-based: 14 global
 * horizontal, 15 direct normal, 16 diffuse horizontal (Wh/m2 over the hour). */
typedef struct pvacc_weather pvacc_weather;

typedef struct pvacc_weather_info {
    char location[128];       /* the LOCATION line's city, state and country */
    double latitude_deg;      /* +N */
    double longitude_deg;     /* +E */
    double time_zone_hours;   /* + east of UTC */
    double elevation_m;
    uint32_t hour_count;
} pvacc_weather_info;

/* Reads an EPW file.  Refuses, naming the line and field: a LOCATION line
 * that is missing or malformed, data that are not hourly (DATA PERIODS with
 * more than one record per hour, or records out of sequence), a record with
 * fewer than 35 fields, a value that is not a number, a missing value (9999)
 * or a negative one in the irradiation fields. */
PVACC_API pvacc_status pvacc_weather_read_epw(pvacc_context *context, const char *path,
                                              pvacc_weather **out_weather);
PVACC_API void pvacc_weather_destroy(pvacc_weather *weather);
PVACC_API pvacc_status pvacc_weather_get_info(const pvacc_weather *weather, pvacc_weather_info *out_info);
/* Copies hour_count values into each non-NULL array: the record's own year
 * (TMY files mix years), month, day and hour (1-24), and its GHI, DNI and DHI. */
PVACC_API pvacc_status pvacc_weather_get_hours(const pvacc_weather *weather, int32_t *year, int32_t *month,
                                               int32_t *day, int32_t *hour, double *ghi, double *dni,
                                               double *dhi);

/* The sun at the middle of each record's hour (its time stamp - 0.5 h, local
 * standard time of the file's time zone, on the record's own date; DESIGN.md
 * 6.1), hour_count values into each array (pvacc_sun_position's model). */
PVACC_API pvacc_status pvacc_weather_get_sun_positions(const pvacc_weather *weather, double *altitude_deg,
                                                       double *azimuth_deg);


/* -------------------------------------------------------------- Perez sky
 *
 * Perez, Seals & Michalsky (1993) all-weather sky of one hour (DESIGN.md
 * 6.1): lv = [1 + a exp(b / cos Z)] [1 + c exp(d gamma) + e cos^2 gamma],
 * clearness epsilon with kappa = 1.041, brightness Delta = DHI m / E0n
 * (Kasten & Young air mass, Spencer's eccentricity with 1367 W/m2), the
 * coefficients of the paper's Table 1 by clearness bin 1..8. */
/* The largest DHI, DNI or GHI taken (W/m2, or Wh/m2 over an hour): forty
 * times the solar constant, so a value in the wrong unit is refused rather
 * than baked. */
#define PVACC_MAX_IRRADIANCE 1e5

typedef struct pvacc_perez_parameters {
    double epsilon, delta;
    int32_t bin;             /* 1..8: epsilon edges 1.065 1.230 1.500 1.950 2.800 4.500 6.200 */
    double a, b, c, d, e;
    double air_mass;         /* relative optical air mass */
    double extraterrestrial_normal; /* E0n, W/m2 */
} pvacc_perez_parameters;

/* The parameters of an hour: sun altitude in (0, 90] degrees, DHI in
 * (0, PVACC_MAX_IRRADIANCE] and DNI in [0, PVACC_MAX_IRRADIANCE] (W/m2, or
 * Wh/m2 over one hour), day of the year 1..366. */
PVACC_API pvacc_status pvacc_perez_get_parameters(double sun_altitude_deg, double dhi, double dni, int day_of_year,
                                                  pvacc_perez_parameters *out);

/* The sky of one hour in absolute units (radiance in W/m2/sr for DHI and DNI
 * in W/m2): with the sun above the horizon and DHI > 0, the Perez
 * distribution, negative radiance set to 0, scaled so that its horizontal
 * irradiance is DHI (a distribution with no positive integral becomes
 * uniform), and the sun as DNI over the 0.533 degree disc.  With the sun at or
 * below the horizon, DNI is dropped and DHI is a uniform sky.  Refused, naming
 * the value, if it gives no light at all (E_ref = 0). */
PVACC_API pvacc_status pvacc_sky_create_perez(pvacc_context *context, double sun_altitude_deg,
                                              double sun_azimuth_deg, double dhi, double dni, int day_of_year,
                                              pvacc_sky **out_sky);

/* ---------------------------------------------------- a weather period's sky
 *
 * The hours first_hour .. first_hour + hour_count - 1 of a weather file as one
 * cumulative sky (radiance in Wh/m2/sr, irradiance in Wh/m2): each hour's
 * diffuse sky (pvacc_sky_create_perez's rule, its sun at mid-hour) summed
 * into a map of pixels_per_degree columns per degree of azimuth and rows of
 * 1 / pixels_per_degree degree, graded to 1/8 of that towards the horizon
 * (90 * pixels_per_degree + 14 rows over the upper half; each hour scaled so that the map's own horizontal integral is its DHI), the
 * ground rho * GHI / pi of every hour, and each daylight hour's sun as its own
 * 0.533 degree disc of DNI (not smeared over pixels).  A job on this sky
 * gives Acc = H / H_ref: multiply by pvacc_weather_sky_info.reference_wh_m2
 * for the period's irradiation H in Wh/m2. */
typedef struct pvacc_weather_sky_options {
    double albedo;               /* ground reflectance 0..1 (default 0.2) */
    uint32_t pixels_per_degree;  /* map resolution 1..8 (default 1: 360 columns, 104 rows above the horizon) */
} pvacc_weather_sky_options;

PVACC_API void pvacc_weather_sky_options_init(pvacc_weather_sky_options *options);

PVACC_API pvacc_status pvacc_sky_create_weather(pvacc_context *context, const pvacc_weather *weather,
                                                uint32_t first_hour, uint32_t hour_count,
                                                const pvacc_weather_sky_options *options, pvacc_sky **out_sky);

/* Sky patches for the hourly split of cell results: Tregenza's 145 (rows of
 * 12 degrees altitude with 30 30 24 24 18 12 6 patches from north towards
 * east, and a zenith cap above 84 degrees), index 0..144. */
#define PVACC_SKY_PATCHES 145

typedef struct pvacc_weather_sky_info {
    uint32_t hour_count;       /* hours of the period */
    uint32_t sun_count;        /* daylight hours with a sun (DNI > 0, sun above the horizon) */
    uint32_t patch_count;      /* PVACC_SKY_PATCHES */
    uint32_t bin_count;        /* tally bins: patches, the ground, then one per sun */
    double reference_wh_m2;    /* H_ref: unobstructed horizontal irradiation of the model */
    double diffuse_horizontal_wh_m2; /* its diffuse part (sum of DHI) */
    double beam_horizontal_wh_m2;    /* its sun part */
} pvacc_weather_sky_info;

PVACC_API pvacc_status pvacc_sky_get_weather_info(const pvacc_sky *sky, pvacc_weather_sky_info *out_info);

/* A weather sky written to a file and read back, so that a later bake on the
 * same period need not build it again (the add-on keeps such files in its
 * cache).  The file holds the sky's arrays in this machine's byte order with
 * a format version; pvacc_sky_read_weather refuses, naming the file and what
 * is wrong, a file that is not such a sky, of another version or byte order,
 * truncated, or with a value out of range.  The sky read is the sky written:
 * the same results bit for bit.  Writing a sky that is not a weather sky is
 * refused. */
PVACC_API pvacc_status pvacc_sky_write_weather(const pvacc_sky *sky, const char *path);
PVACC_API pvacc_status pvacc_sky_read_weather(pvacc_context *context, const char *path, pvacc_sky **out_sky);

/* The patch (0..144) of a direction above the horizon, -1 below it. */
PVACC_API int pvacc_sky_patch_of_direction(double x, double y, double z);

/* (patch_count + 1) x hour_count floats, row-major: for each patch, then the
 * ground, the share of each hour in its cumulative radiance (rows sum to 1,
 * or are 0 where the period gives that patch no light). */
PVACC_API pvacc_status pvacc_sky_get_patch_shares(const pvacc_sky *sky, float *out_shares);
/* sun_count values: the hour within the period (0-based) of each sun. */
PVACC_API pvacc_status pvacc_sky_get_sun_hours(const pvacc_sky *sky, uint32_t *out_hours);

/* Cell tallies, the daylight-coefficient split of a job's cell means: call
 * before running a job on a weather sky.  Afterwards cell_count x bin_count
 * doubles: tally[c][b] is the part of cell c's mean Acc (main pass) that came
 * through bin b (a sky patch, the ground or one sun); each row sums to the
 * cell's acc_mean up to 1e-12.  Hour h's share of cell c is then
 * sum_p tally[c][p] share[p][h] + tally[c][ground] share[ground][h] + the
 * tallies of the suns of hour h.  Deterministic for a seed, any thread count. */
PVACC_API pvacc_status pvacc_job_enable_cell_tallies(pvacc_job *job);
PVACC_API pvacc_status pvacc_job_get_cell_tallies(const pvacc_job *job, double *out_tallies);

/* The per-hour sun pass, for cell series that hold hour by hour: after a job
 * on a weather sky has run, each cell's mean irradiance from each sun (one per
 * daylight hour), relative to E_ref (times reference_wh_m2: Wh/m2 in that
 * hour), by rays_per_cell_and_sun rays from positions spread over the cell's
 * area (points chosen by weight, stratified; uniform within their footprints)
 * towards the solar disc.  Synchronous, on settings.threads threads;
 * pvacc_job_cancel() from another thread stops it (PVACC_ERROR_CANCELLED),
 * within one cell and sun's rays; so does a cancel made after the job
 * finished and before this call (until the job runs again). */
PVACC_API pvacc_status pvacc_job_run_cell_suns(pvacc_job *job, uint32_t rays_per_cell_and_sun);
/* cell_count x sun_count values each: the mean and its standard error (the
 * plain sample error, which the stratification only makes conservative). */
PVACC_API pvacc_status pvacc_job_get_cell_suns(const pvacc_job *job, double *mean, double *stderr_out);

#ifdef __cplusplus
}
#endif

#endif /* PVACC_WEATHER_H */
