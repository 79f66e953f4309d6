/* extremes.c - candidates for the per-cell minimum and maximum (see extremes.h). */
#include "extremes.h"
#include "sampling.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A candidate in its cell's list for one extreme: smaller key is more
 * extreme (the estimate for the minimum, its negation for the maximum), ties
 * broken by the point's index. */
typedef struct candidate {
    double key;
    size_t point;
} candidate;

static int before(candidate a, candidate b)
{
    if (a.key != b.key) return a.key < b.key;
    return a.point < b.point;
}

static int by_key(const void *a, const void *b)
{
    const candidate *x = a, *y = b;
    return before(*x, *y) ? -1 : before(*y, *x);
}

/* Keeps the `capacity` most extreme candidates offered to a list: a max-heap
 * on (key, point), its root the least extreme kept. */
static void offer(candidate *heap, size_t *size, size_t capacity, candidate c)
{
    size_t k;
    if (*size < capacity) {
        k = (*size)++;
        while (k > 0 && before(heap[(k - 1) / 2], c)) heap[k] = heap[(k - 1) / 2], k = (k - 1) / 2;
        heap[k] = c;
        return;
    }
    if (!capacity || !before(c, heap[0])) return;
    k = 0;
    for (;;) { /* sift the new root down */
        size_t child = 2 * k + 1;
        if (child >= *size) break;
        if (child + 1 < *size && before(heap[child], heap[child + 1])) child++;
        if (!before(c, heap[child])) break;
        heap[k] = heap[child], k = child;
    }
    heap[k] = c;
}

/* Memory: per cell and extreme a list of at most `limit` candidates (not one
 * entry per point), so that a million points cost their cells' lists only. */
size_t pv_extreme_candidates(size_t count, const double *acc, const double *acc_stderr, const uint32_t *cells,
                             uint32_t cell_count, double z, uint32_t limit, size_t *out, unsigned char *ends)
{
    double *lowest_upper = malloc(sizeof(double) * cell_count), *highest_lower = malloc(sizeof(double) * cell_count);
    size_t *members = calloc(cell_count, sizeof(size_t));
    /* per list (cell c's minimum: 2c, its maximum: 2c + 1) where it starts and how full it is */
    size_t *first = malloc(sizeof(size_t) * (2 * (size_t)cell_count + 1));
    size_t *size = calloc(2 * (size_t)cell_count, sizeof(size_t));
    candidate *lists = NULL;
    size_t written = SIZE_MAX;
    if (!lowest_upper || !highest_lower || !members || !first || !size) goto done;
    for (uint32_t c = 0; c < cell_count; ++c) lowest_upper[c] = INFINITY, highest_lower[c] = -INFINITY;
    for (size_t i = 0; i < count; ++i) {
        uint32_t c = cells[i];
        members[c]++;
        lowest_upper[c] = fmin(lowest_upper[c], acc[i] + z * acc_stderr[i]);
        highest_lower[c] = fmax(highest_lower[c], acc[i] - z * acc_stderr[i]);
    }
    first[0] = 0;
    for (size_t l = 0; l < 2 * (size_t)cell_count; ++l) {
        size_t m = members[l / 2];
        first[l + 1] = first[l] + (m < 2 ? 0 : m < limit ? m : limit); /* one point is its own extreme */
    }
    lists = malloc(sizeof *lists * (first[2 * (size_t)cell_count] ? first[2 * (size_t)cell_count] : 1));
    if (!lists) goto done;
    for (size_t i = 0; i < count; ++i) {
        uint32_t c = cells[i];
        if (members[c] < 2) continue;
        double lower = acc[i] - z * acc_stderr[i], upper = acc[i] + z * acc_stderr[i];
        /* Eligible: the interval reaches past the best bound of the others.
         * Ranked by the estimate itself: ranking by the interval's end would
         * favour the noisiest points over precise ones that sit lower. */
        const size_t lo = 2 * (size_t)c, hi = lo + 1;
        if (lower <= lowest_upper[c])
            offer(lists + first[lo], &size[lo], first[lo + 1] - first[lo], (candidate){acc[i], i});
        if (upper >= highest_lower[c])
            offer(lists + first[hi], &size[hi], first[hi + 1] - first[hi], (candidate){-acc[i], i});
    }
    /* Listed as before: every cell's minimum candidates, most extreme first,
     * then the maximum candidates, a point that is both listed once. */
    written = 0;
    for (int end = 0; end < 2; ++end)
        for (uint32_t c = 0; c < cell_count; ++c) {
            const size_t l = 2 * (size_t)c + end;
            candidate *list = lists + first[l];
            qsort(list, size[l], sizeof *list, by_key);
            /* where this cell's minimum candidates were written (searched for a point that is both) */
            const size_t own_low = end ? members[c] : 0, low_count = end ? size[l - 1] : 0;
            for (size_t j = 0; j < size[l]; ++j) {
                size_t point = list[j].point, at = SIZE_MAX;
                for (size_t k = 0; k < low_count; ++k)
                    if (out[own_low + k] == point) at = own_low + k;
                if (at == SIZE_MAX) {
                    at = written++;
                    out[at] = point;
                    if (ends) ends[at] = 0;
                }
                if (ends) ends[at] |= end ? PV_EXTREME_HIGH : PV_EXTREME_LOW;
            }
            if (!end) members[c] = written - size[l]; /* from here on: where its minimum list starts in out */
        }
done:
    free(lowest_upper), free(highest_lower), free(members), free(first), free(size), free(lists);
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
