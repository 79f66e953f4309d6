/* sun_position.h - internal: the sun's position at a Julian day (UT), for
 * callers that have already validated their dates (the weather hours). */
#ifndef PVACC_SUN_POSITION_H
#define PVACC_SUN_POSITION_H

/* Julian day at 0h UT of a Gregorian date. */
double pv_julian_day(int year, int month, int day);
int pv_days_in_month(int year, int month);
/* Geometric, topocentric altitude and azimuth (degrees, from north towards east). */
void pv_sun_at_julian_day(double jd, double latitude_deg, double longitude_deg, double *out_altitude_deg,
                          double *out_azimuth_deg);

#endif
