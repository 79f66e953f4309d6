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

#ifdef __cplusplus
}
#endif

#endif /* PVACC_WEATHER_H */
