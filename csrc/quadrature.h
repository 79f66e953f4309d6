/* quadrature.h - Gauss-Legendre rules and the sky-aligned hemisphere grid
 * used for deterministic integrals of the sky (E_ref, E_open). */
#ifndef PVACC_QUADRATURE_H
#define PVACC_QUADRATURE_H

#include <stddef.h>

/* n-point Gauss-Legendre nodes and weights on [a, b] (n <= 64). */
void pv_gauss_legendre(int n, double a, double b, double *nodes, double *weights);

typedef struct pv_direction_node {
    double d[3];   /* unit direction, z > 0 */
    double weight; /* solid angle weight (sr) */
} pv_direction_node;

/* A product rule over the upper hemisphere in (cos Z, azimuth), with panel
 * boundaries at the sun's cos Z and azimuth so that the circumsolar cusp lies
 * on panel corners.  panels x order points per split interval in each
 * coordinate: 4 * (panels * order)^2 nodes in all.  Returns a malloc'd array
 * (count in *out_count), NULL on allocation failure. */
pv_direction_node *pv_hemisphere_rule(double sun_cos_zenith, double sun_azimuth_rad, int panels,
                                      int order, size_t *out_count);

#endif
