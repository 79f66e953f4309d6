/* perez.h - internal: the Perez et al. (1993) all-weather sky luminance
 * distribution of one hour (DESIGN.md 6.1), its parameters from the sun's
 * zenith angle, DHI, DNI and the day of the year. */
#ifndef PVACC_PEREZ_H
#define PVACC_PEREZ_H

#include <math.h>

#include "pvacc_weather.h"

/* The hour's parameters (epsilon, Delta, bin, a..e) into out. */
void pv_perez_parameters(double sun_zenith_rad, double dhi, double dni, int day_of_year,
                         pvacc_perez_parameters *out);

/* Below this cos Z the gradation of an hour with a > 0 and b > 0 is held at
 * its value there: 1 + a exp(b / cos Z) would grow without bound towards the
 * horizon (the literal parameters of some low-sun, bright hours), and
 * gendaymtx, whose lowest patch centres are at 6 degrees altitude, never
 * evaluates it lower either. */
#define PV_PEREZ_GRADATION_MIN_COS 0.10452846326765347 /* sin 6 degrees */

static inline double pv_perez_gradation(const pvacc_perez_parameters *p, double cos_z)
{
    if (p->a > 0 && p->b > 0 && cos_z < PV_PEREZ_GRADATION_MIN_COS) cos_z = PV_PEREZ_GRADATION_MIN_COS;
    return 1 + p->a * exp(p->b / cos_z);
}

static inline double pv_perez_indicatrix(const pvacc_perez_parameters *p, double gamma, double cos_gamma)
{
    return 1 + p->c * exp(p->d * gamma) + p->e * cos_gamma * cos_gamma;
}

/* Relative radiance lv towards a direction whose zenith angle has cosine
 * cos_z (> 0) and whose angle to the sun is gamma (rad, cosine cos_gamma); negative values (a
 * gradation or an indicatrix that crosses zero) are clamped to 0. */
static inline double pv_perez_relative(const pvacc_perez_parameters *p, double cos_z, double gamma, double cos_gamma)
{
    double lv = pv_perez_gradation(p, cos_z) * pv_perez_indicatrix(p, gamma, cos_gamma);
    return lv > 0 && isfinite(lv) ? lv : 0;
}

/* Integral of lv cos Z over the sky (z > 0) for the sun at unit direction
 * sun: split where lv is clamped, accurate to about 1e-12. */
double pv_perez_horizontal(const pvacc_perez_parameters *p, const double sun[3]);

#endif
