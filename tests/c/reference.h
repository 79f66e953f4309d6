/* reference.h - independent closed forms and quadratures for the tests, and
 * small scene builders.  Nothing here calls the library's own integrals: the
 * sky formulas are re-implemented from ISO 15469 and integrated in the frame
 * of the surface normal (the library integrates in the sky's frame). */
#ifndef PVACC_TEST_REFERENCE_H
#define PVACC_TEST_REFERENCE_H

#include <stddef.h>
#include <stdint.h>

#include "pvacc.h"

/* View factor from a differential element to a parallel rectangle a x b at
 * distance c, the element below one corner (DESIGN.md 5.2). */
double ref_corner_view_factor(double a, double b, double c);
/* The same for an element at (x, y) under an a x b rectangle (four parts). */
double ref_point_view_factor(double a, double b, double c, double x, double y);
/* Hottel: view factor between directly opposed parallel a x b rectangles at c. */
double ref_parallel_rectangles(double a, double b, double c);
/* Lambert's contour formula: view factor from a differential element at p with
 * unit normal n to a planar polygon of count vertices (3 doubles each). */
double ref_polygon_view_factor(const double p[3], const double n[3], const double *vertices, int count);

typedef double (*ref_radiance_fn)(const void *sky, const double d[3]);
typedef struct ref_cie_sky {
    int type;
    double sun[3];
} ref_cie_sky;
double ref_cie_radiance(const void *sky, const double d[3]);     /* ref_cie_sky */
double ref_moon_spencer_radiance(const void *sky, const double d[3]);
void ref_sun_direction(double altitude_deg, double azimuth_deg, double out[3]);
/* Integral of L(w) max(0, n.w) over the upper hemisphere (w_z > 0), by a
 * product rule in the frame of n; order is the points per panel. */
double ref_open_irradiance(ref_radiance_fn radiance, const void *sky, const double n[3], int order);

/* Adaptive Gauss-Kronrod (7/15) on [a, b] to an absolute tolerance: finds
 * kinks (horizons, clamped radiance, cusps) by itself. */
typedef double (*ref_integrand_fn)(double x, void *data);
double ref_adaptive(ref_integrand_fn f, void *data, double a, double b, double tolerance);
/* Integral over z > 0 of radiance(d) * weight(d) dw, nested adaptive rules in
 * (cos Z, azimuth) split at the sun's cos Z and starting at its azimuth. */
typedef double (*ref_weight_fn)(const double d[3], const void *data);
double ref_sky_integral(ref_radiance_fn radiance, const void *sky, ref_weight_fn weight, const void *weight_data,
                        double sun_cos_z, double sun_azimuth, double tolerance);

/* Scene helpers (abort the test on failure). */
void ref_add_quad(pvacc_scene *scene, const char *name, const double corners[4][3]);
/* An open-topped a x b x c well: floor [0,a]x[0,b] at z=0 and four walls. */
pvacc_scene *ref_well_scene(pvacc_context *context, double a, double b, double c, double scale,
                            const double offset[3]);

/* side x side points at the cell centres of the unit square (z = 0), normals +z. */
void ref_floor_grid(int side, double *positions, double *normals);

/* Runs a job and returns per-point acc and stderr (malloc'd by the caller). */
pvacc_status ref_run(pvacc_context *context, const pvacc_scene *scene, const pvacc_sky *sky,
                     const pvacc_points *points, const pvacc_settings *settings, double *acc, double *acc_stderr,
                     pvacc_cell_result *cells);

#endif
