/* sun_position.c - the sun's geometric position: Meeus' low-accuracy solar
 * coordinates with the main nutation term, apparent sidereal time and the
 * solar parallax (within 0.01 degree of NREL SPA over 1976-2030: the accuracy
 * class DESIGN.md 6.1 asks for). */
#include <math.h>

#include "pvacc_weather.h"
#include "sun_position.h"

static const double DEG = M_PI / 180.0;
static const double DELTA_T_SECONDS = 67.0;
static const double SOLAR_PARALLAX_DEG = 0.00244; /* 8.794 arcseconds at 1 au */

/* Julian day at 0h UT of a Gregorian date (Meeus, Astronomical Algorithms 7.1). */
double pv_julian_day(int year, int month, int day)
{
    if (month <= 2) year -= 1, month += 12;
    int a = year / 100, b = 2 - a + a / 4;
    return floor(365.25 * (year + 4716)) + floor(30.6001 * (month + 1)) + day + b - 1524.5;
}

int pv_days_in_month(int year, int month)
{
    static const int days[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    int leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    return month == 2 ? 28 + leap : days[month - 1];
}

void pv_sun_at_julian_day(double jd, double latitude_deg, double longitude_deg, double *out_altitude_deg,
                          double *out_azimuth_deg)
{
    /* dynamical time for the sun's motion (Delta T, as SPA's test case and
     * pvlib's default: 67 s; its drift of about a minute moves the sun 0.001 deg) */
    const double T = (jd + DELTA_T_SECONDS / 86400.0 - 2451545.0) / 36525.0;
    /* Meeus, Astronomical Algorithms ch. 25 (low accuracy): apparent longitude */
    double mean_longitude = 280.46646 + 36000.76983 * T + 0.0003032 * T * T;
    double anomaly = (357.52911 + 35999.05029 * T - 0.0001537 * T * T) * DEG;
    double centre = (1.914602 - 0.004817 * T - 0.000014 * T * T) * sin(anomaly) +
                    (0.019993 - 0.000101 * T) * sin(2 * anomaly) + 0.000289 * sin(3 * anomaly);
    double node = (125.04 - 1934.136 * T) * DEG;
    double nutation = -0.00478 * sin(node); /* in longitude, degrees (its main term) */
    double longitude = (mean_longitude + centre - 0.00569 + nutation) * DEG;
    double obliquity = (23.0 + 26.0 / 60.0 + 21.448 / 3600.0 -
                        (46.8150 * T + 0.00059 * T * T - 0.001813 * T * T * T) / 3600.0 + 0.00256 * cos(node)) * DEG;
    double right_ascension = atan2(cos(obliquity) * sin(longitude), cos(longitude));
    double declination = asin(sin(obliquity) * sin(longitude));
    /* apparent sidereal time (Meeus 12.4 plus the nutation in right ascension) */
    const double d = jd - 2451545.0, Tu = d / 36525.0;
    double sidereal = 280.46061837 + 360.98564736629 * d + 0.000387933 * Tu * Tu - Tu * Tu * Tu / 38710000.0 +
                      nutation * cos(obliquity);
    double hour_angle = fmod(sidereal + longitude_deg, 360.0) * DEG - right_ascension;
    double phi = latitude_deg * DEG;
    double s = sin(declination) * sin(phi) + cos(declination) * cos(phi) * cos(hour_angle);
    double altitude = asin(fmax(-1.0, fmin(1.0, s)));
    altitude -= SOLAR_PARALLAX_DEG * DEG * cos(altitude); /* topocentric, as SPA */
    double azimuth = atan2(-cos(declination) * sin(hour_angle),
                           sin(declination) * cos(phi) - cos(declination) * cos(hour_angle) * sin(phi));
    *out_altitude_deg = altitude / DEG;
    *out_azimuth_deg = fmod(azimuth / DEG + 360.0, 360.0);
}

pvacc_status pvacc_sun_position(int year, int month, int day, double hour_ut, double latitude_deg,
                                double longitude_deg, double *out_altitude_deg, double *out_azimuth_deg)
{
    if (!out_altitude_deg || !out_azimuth_deg || year < 1900 || year > 2100 || month < 1 || month > 12 ||
        day < 1 || day > pv_days_in_month(year, month) || !(hour_ut >= 0 && hour_ut <= 24) ||
        !(latitude_deg >= -90 && latitude_deg <= 90) || !isfinite(longitude_deg))
        return PVACC_ERROR_INVALID_ARGUMENT;
    pv_sun_at_julian_day(pv_julian_day(year, month, day) + hour_ut / 24.0, latitude_deg, longitude_deg,
                         out_altitude_deg, out_azimuth_deg);
    return PVACC_OK;
}
