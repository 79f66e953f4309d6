/* extremes.h - internal: which points could hold a cell's minimum or maximum. */
#ifndef PVACC_EXTREMES_H
#define PVACC_EXTREMES_H

#include <stddef.h>
#include <stdint.h>

/* The minimum of many noisy estimates is biased low (and the maximum high) by
 * a few standard errors.  So the points that could be a cell's extreme, those
 * whose interval acc +- z sigma reaches past the best bound of the others, are
 * estimated again, independently and with more samples, and the extremes are
 * taken from those fresh values.  Writes at most `limit` candidates per
 * extreme and cell of two or more points (the most extreme first) into out (capacity 2 * limit *
 * cell_count, or count if smaller) and returns how many; a point is listed
 * once.  Returns SIZE_MAX on allocation failure. */
size_t pv_extreme_candidates(size_t count, const double *acc, const double *acc_stderr, const uint32_t *cells,
                             uint32_t cell_count, double z, uint32_t limit, size_t *out);

#endif
