/* sky.h - internal interface of the sky models used by the estimator. */
#ifndef PVACC_SKY_H
#define PVACC_SKY_H

#include <math.h>

#include "context.h"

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

/* Mean over the solar disc of max(0, n.d), counting only directions above the
 * horizon (a setting sun is cut by the ground), by a fixed midpoint rule. */
double pv_beam_disc_cosine(const pv_beam *beam, const double n[3]);

/* Exact model radiance towards unit direction d (ground below the horizon). */
double pv_sky_radiance(const pvacc_sky *sky, const double d[3]);
/* Table value for unit direction d (nearest cell). */
float pv_sky_table_lookup(const pvacc_sky *sky, const double d[3]);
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
