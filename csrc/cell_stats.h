/* cell_stats.h - internal: per-cell statistics over per-point values. */
#ifndef PVACC_CELL_STATS_H
#define PVACC_CELL_STATS_H

#include "pvacc.h"

/* A point's shading factor Acc / Acc_open and its error, from its Acc and
 * its orientation's open value (1 and 0 where no light reaches even an
 * unobstructed point): what the job reports, derived, not stored. */
double pv_point_sf(const double *acc, const double *open, size_t i);
double pv_point_sf_stderr(const double *acc_stderr, const double *open, size_t i);

/* Values of some of the points, listed by their cell, then by point. */
typedef struct pv_point_values {
    size_t count;
    const size_t *points;
    const double *value, *error;
} pv_point_values;

/* Inputs already validated; returns 0 on allocation failure.  Minimum and
 * maximum come from the values of extremes (NULL: acc / acc_stderr; a cell
 * without any: its points' acc), each clamped to [0, open[i]] when open is
 * given (no point can beat its orientation's unobstructed value); sf and
 * sf_stderr NULL with open given: each point's derived (pv_point_sf).
 * pooled: the per-point errors are mere bounds (one batch per point), so the
 * error of a cell mean comes from the spread of its points instead, which
 * also counts their true differences: an upper bound, but a usable one.
 * cov_excess (NULL: none): per point, a covariance term of its cell's
 * weighted sum (correlated points: paired tiles, estimator.h), added to the
 * sum of w^2 sigma^2 (and divided by open^2 for the shading factor's). */
int pv_cell_statistics(size_t count, const double *acc, const double *acc_stderr, const double *sf,
                       const double *sf_stderr, const double *weights, const uint32_t *cells,
                       uint32_t cell_count, const pv_point_values *extremes, const double *open, int pooled,
                       const double *cov_excess, pvacc_cell_result *out_cells);

#endif
