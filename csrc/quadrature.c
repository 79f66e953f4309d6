/* quadrature.c - Gauss-Legendre nodes (Newton on the Legendre recurrence) and
 * the hemisphere product rule. */
#include "quadrature.h"

#include <math.h>
#include <stdlib.h>

void pv_gauss_legendre(int n, double a, double b, double *nodes, double *weights)
{
    const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
    for (int i = 0; i < (n + 1) / 2; ++i) {
        double x = cos(M_PI * (i + 0.75) / (n + 0.5)), dp = 1;
        for (int iteration = 0; iteration < 100; ++iteration) {
            double p0 = 1, p1 = x;
            for (int k = 2; k <= n; ++k) {
                double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            dp = n * (x * p1 - p0) / (x * x - 1);
            double step = p1 / dp;
            x -= step;
            if (fabs(step) < 1e-16) break;
        }
        double w = 2 / ((1 - x * x) * dp * dp);
        nodes[i] = mid - half * x;
        nodes[n - 1 - i] = mid + half * x;
        weights[i] = weights[n - 1 - i] = half * w;
    }
}

/* Composite rule on [a, b]: panels x order nodes. */
static void composite(double a, double b, int panels, int order, double *nodes, double *weights)
{
    for (int p = 0; p < panels; ++p) {
        double lo = a + (b - a) * p / panels, hi = a + (b - a) * (p + 1) / panels;
        pv_gauss_legendre(order, lo, hi, nodes + p * order, weights + p * order);
    }
}

pv_direction_node *pv_hemisphere_rule(double sun_cos_zenith, double sun_azimuth_rad, int panels,
                                      int order, size_t *out_count)
{
    const int per = panels * order, n = 2 * per;
    double *mu = malloc(sizeof(double) * n), *wmu = malloc(sizeof(double) * n);
    double *az = malloc(sizeof(double) * n), *waz = malloc(sizeof(double) * n);
    pv_direction_node *rule = malloc(sizeof(pv_direction_node) * (size_t)n * n);
    if (!mu || !wmu || !az || !waz || !rule) {
        free(mu), free(wmu), free(az), free(waz), free(rule);
        return NULL;
    }
    double split = fmin(fmax(sun_cos_zenith, 0.0), 1.0);
    /* Keep both intervals non-empty even for a sun on the horizon or zenith. */
    if (split < 1e-3) split = 0.5;
    if (split > 1 - 1e-3) split = 0.5;
    composite(0, split, panels, order, mu, wmu);
    composite(split, 1, panels, order, mu + per, wmu + per);
    composite(sun_azimuth_rad, sun_azimuth_rad + M_PI, panels, order, az, waz);
    composite(sun_azimuth_rad + M_PI, sun_azimuth_rad + 2 * M_PI, panels, order, az + per, waz + per);
    size_t count = 0;
    for (int i = 0; i < n; ++i) {
        double s = sqrt(fmax(0.0, 1 - mu[i] * mu[i]));
        for (int j = 0; j < n; ++j) {
            pv_direction_node *node = &rule[count++];
            /* azimuth from north (+Y) towards east (+X) */
            node->d[0] = s * sin(az[j]);
            node->d[1] = s * cos(az[j]);
            node->d[2] = mu[i];
            node->weight = wmu[i] * waz[j];
        }
    }
    free(mu), free(wmu), free(az), free(waz);
    *out_count = count;
    return rule;
}
