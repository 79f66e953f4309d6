/* extremes.h - internal: which points could hold a cell's minimum or maximum. */
#ifndef PVACC_EXTREMES_H
#define PVACC_EXTREMES_H

#include <stddef.h>
#include <stdint.h>

/* Which extreme a candidate stands for: bits of ends[]. */
#define PV_EXTREME_LOW 1
#define PV_EXTREME_HIGH 2

/* The minimum of many noisy estimates is biased low (and the maximum high) by
 * a few standard errors.  So the points that could be a cell's extreme, those
 * whose interval acc +- z sigma reaches past the best bound of the others, are
 * estimated again, independently and with more samples, and the extremes are
 * taken from those fresh values.  Writes at most `limit` candidates per
 * extreme and cell of two or more points (the most extreme first) into out
 * (capacity 2 * limit * cell_count, or count if smaller) and, if ends is not
 * NULL, which extremes each stands for into ends (PV_EXTREME_LOW | HIGH), and
 * returns how many; a point is listed once.  Returns SIZE_MAX on allocation
 * failure. */
size_t pv_extreme_candidates(size_t count, const double *acc, const double *acc_stderr, const uint32_t *cells,
                             uint32_t cell_count, double z, uint32_t limit, size_t *out, unsigned char *ends);

/* What choosing the extreme costs: among m candidates with estimates key
 * (their truths unknown) and standard errors sigma, the one with the highest
 * key (lowest if lowest) is chosen, and its truth can fall short of the best
 * truth when candidates are within their noise of each other (a flat top).
 * A parametric bootstrap, as for the winner's curse in genome-wide scans
 * (Faye et al. 2011): taking the keys, shrunk towards their mean by the
 * share of their spread that noise explains, as truths, draws keys afresh,
 * chooses, and returns the root mean square of (best truth - chosen truth)
 * over `draws` draws, keyed by seed (bitwise reproducible).  0 for a clear
 * winner and for exactly tied truths.  scratch: m doubles. */
double pv_selection_shortfall(const double *key, const double *sigma, size_t m, int lowest, uint32_t draws,
                              uint64_t seed, double *scratch);

#endif
