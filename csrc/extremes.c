/* extremes.c - candidates for the per-cell minimum and maximum (see extremes.h). */
#include "extremes.h"
#include "sampling.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct candidate {
    uint32_t cell;
    double key; /* the estimate (min) or its negation (max): smaller is more extreme */
    size_t point;
} candidate;

static int by_cell_then_key(const void *a, const void *b)
{
    const candidate *x = a, *y = b;
    if (x->cell != y->cell) return x->cell < y->cell ? -1 : 1;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return x->point < y->point ? -1 : (x->point > y->point);
}

size_t pv_extreme_candidates(size_t count, const double *acc, const double *acc_stderr, const uint32_t *cells,
                             uint32_t cell_count, double z, uint32_t limit, size_t *out, unsigned char *ends)
{
    double *lowest_upper = malloc(sizeof(double) * cell_count), *highest_lower = malloc(sizeof(double) * cell_count);
    candidate *list = malloc(sizeof(candidate) * (2 * count + 1));
    size_t *taken = calloc(count + 1, sizeof(size_t)); /* 1 + where a point is listed, 0: not yet */
    if (!lowest_upper || !highest_lower || !list || !taken) {
        free(lowest_upper), free(highest_lower), free(list), free(taken);
        return SIZE_MAX;
    }
    size_t *members = calloc(cell_count, sizeof(size_t));
    if (!members) {
        free(lowest_upper), free(highest_lower), free(list), free(taken);
        return SIZE_MAX;
    }
    for (uint32_t c = 0; c < cell_count; ++c) lowest_upper[c] = INFINITY, highest_lower[c] = -INFINITY;
    for (size_t i = 0; i < count; ++i) {
        uint32_t c = cells[i];
        members[c]++;
        lowest_upper[c] = fmin(lowest_upper[c], acc[i] + z * acc_stderr[i]);
        highest_lower[c] = fmax(highest_lower[c], acc[i] - z * acc_stderr[i]);
    }
    size_t n = 0;
    for (size_t i = 0; i < count; ++i) {
        uint32_t c = cells[i];
        if (members[c] < 2) continue; /* one point is its own extreme: nothing to select */
        double lower = acc[i] - z * acc_stderr[i], upper = acc[i] + z * acc_stderr[i];
        /* Eligible: the interval reaches past the best bound of the others.
         * Ranked by the estimate itself: ranking by the interval's end would
         * favour the noisiest points over precise ones that sit lower. */
        if (lower <= lowest_upper[c]) list[n++] = (candidate){c, acc[i], i};
        if (upper >= highest_lower[c]) list[n++] = (candidate){c + cell_count, -acc[i], i};
    }
    /* min candidates sort under cells 0..C-1, max candidates under C..2C-1 */
    qsort(list, n, sizeof *list, by_cell_then_key);
    size_t written = 0;
    for (size_t k = 0; k < n;) {
        size_t end = k;
        while (end < n && list[end].cell == list[k].cell) end++;
        const unsigned char end_bit = list[k].cell < cell_count ? PV_EXTREME_LOW : PV_EXTREME_HIGH;
        for (size_t j = k; j < end && j - k < limit; ++j) {
            size_t point = list[j].point;
            if (!taken[point]) {
                taken[point] = ++written;
                out[written - 1] = point;
                if (ends) ends[written - 1] = 0;
            }
            if (ends) ends[taken[point] - 1] |= end_bit;
        }
        k = end;
    }
    free(lowest_upper), free(highest_lower), free(list), free(taken), free(members);
    return written;
}

double pv_selection_shortfall(const double *key, const double *sigma, size_t m, int lowest, uint32_t draws,
                              uint64_t seed, double *scratch)
{
    if (m < 2 || !draws) return 0;
    for (size_t j = 0; j < m; ++j)
        if (!isfinite(key[j]) || !isfinite(sigma[j])) return 0; /* only a failed run has these */
    const double sign = lowest ? -1 : 1; /* the highest of sign x key */
    /* The truths, estimated by shrinking the keys towards their mean by the
     * share of their spread that noise explains (positive-part James-Stein):
     * exactly tied truths, whose keys differ by noise alone, are not taken
     * for a ramp; a real ramp keeps most of its spread. */
    double mean = 0, noise = 0, spread = 0;
    for (size_t j = 0; j < m; ++j) mean += key[j] / m, noise += sigma[j] * sigma[j] / m;
    for (size_t j = 0; j < m; ++j) spread += (key[j] - mean) * (key[j] - mean) / (m - 1);
    const double keep = spread > noise ? 1 - noise / spread : 0;
    size_t best = 0;
    for (size_t j = 0; j < m; ++j) {
        scratch[j] = sign * (mean + keep * (key[j] - mean));
        if (scratch[j] > scratch[best]) best = j;
    }
    double sum2 = 0;
    for (uint32_t r = 0; r < draws; ++r) {
        size_t chosen = 0;
        double top = -INFINITY;
        for (size_t j = 0; j < m; ++j) {
            double drawn = scratch[j] + sigma[j] * pv_standard_normal(pv_hash3(seed, r, j));
            if (drawn > top) top = drawn, chosen = j;
        }
        double gap = scratch[best] - scratch[chosen];
        sum2 += gap * gap;
    }
    return sqrt(sum2 / draws);
}
