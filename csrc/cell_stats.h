/* cell_stats.h - internal: per-cell statistics over per-point values. */
#ifndef PVACC_CELL_STATS_H
#define PVACC_CELL_STATS_H

#include "pvacc.h"

/* Inputs already validated; returns 0 on allocation failure.  Minimum and
 * maximum come from extreme_acc / extreme_stderr (NULL: acc / acc_stderr;
 * NaN entries are no candidates), each clamped to [0, open[i]] when open is
 * given (no point can beat its orientation's unobstructed value).
 * pooled: the per-point errors are mere bounds (one batch per point), so the
 * error of a cell mean comes from the spread of its points instead, which
 * also counts their true differences: an upper bound, but a usable one. */
int pv_cell_statistics(size_t count, const double *acc, const double *acc_stderr, const double *sf,
                       const double *sf_stderr, const double *weights, const uint32_t *cells,
                       uint32_t cell_count, const double *extreme_acc, const double *extreme_stderr,
                       const double *open, int pooled, pvacc_cell_result *out_cells);

#endif
