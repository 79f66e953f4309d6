/* cell_stats.c - area-weighted statistics of a PV cell: mean with standard
 * error, min, max, Acc_min/Acc_max and the weighted MAD/G mismatch metric. */
#include "cell_stats.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "context.h"

typedef struct weighted_value {
    double value, weight;
} weighted_value;

static int by_value(const void *a, const void *b)
{
    double x = ((const weighted_value *)a)->value, y = ((const weighted_value *)b)->value;
    return (x > y) - (x < y);
}

/* sum_i sum_j w_i w_j |G_i - G_j| in O(n log n): after sorting, element k
 * contributes w_k G_k (W_below - W_above). */
static double weighted_abs_difference_sum(weighted_value *values, size_t n)
{
    qsort(values, n, sizeof *values, by_value);
    double total_weight = 0, below = 0, sum = 0;
    for (size_t k = 0; k < n; ++k) total_weight += values[k].weight;
    for (size_t k = 0; k < n; ++k) {
        double above = total_weight - below - values[k].weight;
        sum += values[k].weight * values[k].value * (below - above);
        below += values[k].weight;
    }
    return 2 * sum;
}

double pv_point_sf(const double *acc, const double *open, size_t i)
{
    return open[i] > 0 ? acc[i] / open[i] : 1; /* no light even unobstructed: nothing to lose */
}

double pv_point_sf_stderr(const double *acc_stderr, const double *open, size_t i)
{
    return open[i] > 0 ? acc_stderr[i] / open[i] : 0;
}

int pv_cell_statistics(size_t count, const double *acc, const double *acc_stderr, const double *sf,
                       const double *sf_stderr, const double *weights, const uint32_t *cells,
                       uint32_t cell_count, const pv_point_values *extremes, const double *open, int pooled,
                       const double *cov_excess, pvacc_cell_result *out_cells)
{
    size_t next_extreme = 0; /* the cursor in extremes: cells, and their points, come in its order */
    /* Group the points of each cell (counting sort). */
    size_t *start = calloc((size_t)cell_count + 1, sizeof *start);
    size_t *order = malloc(sizeof *order * (count ? count : 1));
    weighted_value *scratch = malloc(sizeof *scratch * (count ? count : 1));
    if (!start || !order || !scratch) {
        free(start), free(order), free(scratch);
        return 0;
    }
    for (size_t i = 0; i < count; ++i) start[(cells ? cells[i] : 0) + 1]++;
    for (uint32_t c = 0; c < cell_count; ++c) start[c + 1] += start[c];
    size_t *fill = calloc((size_t)cell_count, sizeof *fill);
    if (!fill) {
        free(start), free(order), free(scratch);
        return 0;
    }
    for (size_t i = 0; i < count; ++i) {
        uint32_t c = cells ? cells[i] : 0;
        order[start[c] + fill[c]++] = i;
    }
    free(fill);

    for (uint32_t c = 0; c < cell_count; ++c) {
        pvacc_cell_result *r = &out_cells[c];
        memset(r, 0, sizeof *r);
        size_t n = start[c + 1] - start[c];
        if (!n) continue;
        double w_sum = 0, acc_sum = 0, acc_var = 0, sf_sum = 0, sf_var = 0;
        /* NaN extremes (points that are no candidates) lose every comparison */
        double lo = INFINITY, hi = -INFINITY, lo_se = 0, hi_se = 0;
        double plain_lo = INFINITY, plain_hi = -INFINITY, plain_lo_se = 0, plain_hi_se = 0;
        for (size_t k = 0; k < n; ++k) {
            size_t i = order[start[c] + k];
            double w = weights ? weights[i] : 1.0;
            w_sum += w;
            acc_sum += w * acc[i];
            if (acc_stderr) acc_var += w * w * acc_stderr[i] * acc_stderr[i];
            if (cov_excess && cov_excess[i] != 0) {
                acc_var += cov_excess[i];
                if (open && !sf_stderr && open[i] > 0) sf_var += cov_excess[i] / (open[i] * open[i]);
            }
            if (sf) sf_sum += w * sf[i];
            else if (open) sf_sum += w * pv_point_sf(acc, open, i);
            if (sf_stderr) sf_var += w * w * sf_stderr[i] * sf_stderr[i];
            else if (open && acc_stderr) {
                const double e = pv_point_sf_stderr(acc_stderr, open, i);
                sf_var += w * w * e * e;
            }
            /* NaN: no fresh value for this point's extremes */
            double x = extremes ? NAN : acc[i], x_se = extremes || !acc_stderr ? 0 : acc_stderr[i], y = acc[i];
            if (extremes && next_extreme < extremes->count && extremes->points[next_extreme] == i)
                x = extremes->value[next_extreme], x_se = extremes->error[next_extreme++];
            if (open) { /* NaN stays NaN */
                x = x > open[i] ? open[i] : x < 0 ? 0 : x;
                y = y > open[i] ? open[i] : y < 0 ? 0 : y;
            }
            if (x < lo) lo = x, lo_se = x_se;
            if (x > hi) hi = x, hi_se = x_se;
            if (y < plain_lo) plain_lo = y, plain_lo_se = acc_stderr ? acc_stderr[i] : 0;
            if (y > plain_hi) plain_hi = y, plain_hi_se = acc_stderr ? acc_stderr[i] : 0;
            scratch[k].value = acc[i];
            scratch[k].weight = w;
        }
        if (!(lo <= hi)) /* no candidates in this cell: the plain extremes */
            lo = plain_lo, hi = plain_hi, lo_se = plain_lo_se, hi_se = plain_hi_se;
        r->point_count = n;
        r->weight = w_sum;
        r->acc_min = lo;
        r->acc_max = hi;
        r->acc_min_stderr = lo_se;
        r->acc_max_stderr = hi_se;
        if (w_sum > 0) {
            r->acc_mean = acc_sum / w_sum;
            r->acc_mean_stderr = sqrt(fmax(0.0, acc_var)) / w_sum; /* an estimated covariance may be negative */
            r->sf_mean = sf_sum / w_sum;
            r->sf_mean_stderr = sqrt(fmax(0.0, sf_var)) / w_sum;
            if (pooled && n > 1) {
                double spread = 0, spread_sf = 0;
                for (size_t k = 0; k < n; ++k) {
                    size_t i = order[start[c] + k];
                    double w = weights ? weights[i] : 1.0, d = acc[i] - r->acc_mean;
                    double dsf = sf ? sf[i] - r->sf_mean : open ? pv_point_sf(acc, open, i) - r->sf_mean : 0;
                    spread += w * w * d * d, spread_sf += w * w * dsf * dsf;
                }
                double correction = (double)n / (n - 1);
                r->acc_mean_stderr = fmin(r->acc_mean_stderr, sqrt(spread * correction) / w_sum);
                r->sf_mean_stderr = fmin(r->sf_mean_stderr, sqrt(spread_sf * correction) / w_sum);
            }
            if (r->acc_mean > 0)
                r->mad_g = weighted_abs_difference_sum(scratch, n) / (w_sum * w_sum * r->acc_mean) * 100;
            /* The true extremes bracket the true mean.  In a nearly uniform
             * cell the chosen point's independent estimate, noisier than the
             * mean of all points, lands past the mean about half the time:
             * then the mean is the better estimate of that extreme too. */
            if (r->acc_min > r->acc_mean) r->acc_min = r->acc_mean;
            if (r->acc_max < r->acc_mean) r->acc_max = r->acc_mean;
        }
        r->acc_min_over_max = r->acc_max > 0 ? r->acc_min / r->acc_max : 0;
    }
    free(start), free(order), free(scratch);
    return 1;
}

pvacc_status pvacc_cell_statistics(pvacc_context *context, size_t count, const double *acc,
                                   const double *acc_stderr, const double *sf, const double *sf_stderr,
                                   const double *weights, const uint32_t *cells, uint32_t cell_count,
                                   pvacc_cell_result *out_cells)
{
    if (!out_cells || (count && !acc) || cell_count == 0)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "cell statistics: NULL acc/out_cells or zero cell_count");
    for (size_t i = 0; i < count; ++i) {
        if (!isfinite(acc[i]))
            return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "cell statistics: acc[%zu] = %g is not finite",
                           i, acc[i]);
        if (weights && !(weights[i] >= 0 && isfinite(weights[i])))
            return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                           "cell statistics: weight[%zu] = %g must be finite and >= 0", i, weights[i]);
        if (cells && cells[i] >= cell_count)
            return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                           "cell statistics: point %zu has cell %u but cell_count is %u", i, cells[i], cell_count);
    }
    if (!pv_cell_statistics(count, acc, acc_stderr, sf, sf_stderr, weights, cells, cell_count, NULL, NULL, 0, NULL,
                            out_cells))
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "cell statistics: out of memory");
    return PVACC_OK;
}
