/* stderr_pooling.c - the error bars of neighbouring points pooled
 * (stderr_pooling.h): neighbours found on a grid of the search radius,
 * their variances per sample averaged, the prior's weight estimated by
 * Smyth's (2004) moments of log variance ratios. */
#include <math.h>
#include <stdlib.h>

#include "stderr_pooling.h"

/* digamma, trigamma and tetragamma: shifted up past 6 by their recurrences,
 * then their asymptotic series (errors below 5e-9 there: far below what a
 * moment estimate from thousands of points can resolve). */
static double digamma(double x)
{
    double shift = 0;
    for (; x < 6; x += 1) shift -= 1 / x;
    double r = 1 / (x * x);
    return shift + log(x) - 0.5 / x - r * (1.0 / 12 - r * (1.0 / 120 - r / 252));
}

static double trigamma(double x)
{
    double shift = 0;
    for (; x < 6; x += 1) shift += 1 / (x * x);
    double r = 1 / (x * x);
    return shift + 1 / x + r / 2 + r / x * (1.0 / 6 - r * (1.0 / 30 - r * (1.0 / 42 - r / 30)));
}

static double tetragamma(double x)
{
    double shift = 0;
    for (; x < 6; x += 1) shift -= 2 / (x * x * x);
    double r = 1 / (x * x);
    return shift - r * (1 + 1 / x + r / 2 - r * r / 6 + r * r * r / 6);
}

/* The x with trigamma(x) = y > 0 (Smyth's Newton iteration, limma). */
static double trigamma_inverse(double y)
{
    if (y > 1e7) return 1 / sqrt(y);
    if (y < 1e-6) return 1 / y;
    double x = 0.5 + 1 / y;
    for (int k = 0; k < 50; ++k) {
        double t = trigamma(x), step = t * (1 - t / y) / tetragamma(x);
        x += step;
        if (fabs(step) < 1e-10 * x) break;
    }
    return x;
}

/* The 0.995 quantile of F(d1, d2) (Paulson's 1942 cube-root normal
 * approximation, within a few per cent for d1, d2 >= 3; Wilson & Hilferty's
 * chi-square(d1) / d1 as d2 grows); INFINITY where d2 is too small for it. */
static double f_quantile_995(double d1, double d2)
{
    const double z = 2.5758293035489, a = 2 / (9 * d1), b = 2 / (9 * d2);
    const double p = (1 - b) * (1 - b) - z * z * b, q = (1 - a) * (1 - b), r = (1 - a) * (1 - a) - z * z * a;
    const double discriminant = q * q - p * r;
    if (!(p > 0) || !(discriminant >= 0)) return INFINITY;
    const double x = (q + sqrt(discriminant)) / p;
    return x * x * x;
}

typedef struct grid_entry { /* 16 bytes a point: the positions are read where they are */
    uint64_t key;
    size_t index;
} grid_entry;

static int by_key(const void *a, const void *b)
{
    const grid_entry *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return (x->index > y->index) - (x->index < y->index);
}

/* At most this many neighbours pooled (about 20 on a grid of texels) and
 * candidates looked at per point: the cost stays linear where many points
 * sit on one spot (fragments of tiny faces). */
#define PV_POOL_MAX_TAKEN 256
#define PV_POOL_MAX_LOOKED 4096

#define PV_GRID_BITS 21
#define PV_GRID_MAX ((1u << PV_GRID_BITS) - 1)

static uint64_t grid_key(uint64_t x, uint64_t y, uint64_t z)
{
    return x << (2 * PV_GRID_BITS) | y << PV_GRID_BITS | z;
}

/* The first entry at or after key. */
static size_t lower_bound(const grid_entry *e, size_t n, uint64_t key)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (e[mid].key < key) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

static int usable(const pv_pool_input *in, size_t i)
{
    return in->batches[i] >= 2 && in->samples[i] > 0 && in->batch_variance[i] > 0 &&
           isfinite(in->batch_variance[i] * in->samples[i]);
}

int pv_pool_variances(const pv_pool_input *in, double *out, pv_pool_summary *summary)
{
    const size_t n = in->count;
    pv_pool_summary none = {0, 0, INFINITY};
    if (summary) *summary = none;
    grid_entry *entries = malloc(sizeof *entries * (n ? n : 1));
    double *prior_dof = malloc(sizeof *prior_dof * (n ? n : 1));
    double *prior = out; /* each point's prior, until its pooled (or own) variance replaces it */
    if (!entries || !prior_dof) {
        free(entries), free(prior_dof);
        return 0;
    }
    for (size_t i = 0; i < n; ++i) out[i] = in->batch_variance[i], prior_dof[i] = 0;
    /* the grid: cells of the radius (wider if the scene would need more than 2^21 of them) */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    size_t m = 0;
    for (size_t i = 0; i < n; ++i)
        if (usable(in, i))
            for (int k = 0; k < 3; ++k)
                lo[k] = fmin(lo[k], in->positions[3 * i + k]), hi[k] = fmax(hi[k], in->positions[3 * i + k]);
    double cell = in->radius;
    for (int k = 0; k < 3; ++k)
        if (hi[k] > lo[k]) cell = fmax(cell, (hi[k] - lo[k]) / (PV_GRID_MAX - 2));
    if (!(cell > 0) || !isfinite(cell)) goto own;
    for (size_t i = 0; i < n; ++i) {
        if (!usable(in, i)) continue;
        uint64_t c[3];
        for (int k = 0; k < 3; ++k) c[k] = (uint64_t)((in->positions[3 * i + k] - lo[k]) / cell) + 1;
        entries[m].key = grid_key(c[0], c[1], c[2]), entries[m].index = i;
        m++;
    }
    qsort(entries, m, sizeof *entries, by_key);
    /* each point's prior: its neighbours' variance per sample, weighted by their degrees of freedom */
    const double r2 = in->radius * in->radius;
    size_t run_begin[9] = {0}, run_end[9] = {0}; /* the 9 runs of keys around the current grid cell */
    for (size_t a = 0; a < m; ++a) {
        const size_t i = entries[a].index;
        const double *p = in->positions + 3 * i, *nn = in->normals + 3 * i;
        const uint64_t key = entries[a].key, mask = PV_GRID_MAX;
        const uint64_t cx = key >> (2 * PV_GRID_BITS), cy = key >> PV_GRID_BITS & mask, cz = key & mask;
        if (a == 0 || key != entries[a - 1].key) /* a new grid cell: its neighbours' runs, z - 1 .. z + 1 each */
            for (int r = 0; r < 9; ++r) {
                const uint64_t x = cx - 1 + r / 3, y = cy - 1 + r % 3;
                run_begin[r] = lower_bound(entries, m, grid_key(x, y, cz - 1));
                run_end[r] = lower_bound(entries, m, grid_key(x, y, cz + 2));
            }
        double sum = 0, dof = 0;
        size_t looked = 0, taken = 0; /* bounded, for points heaped on one spot */
        for (int r = 0; r < 9 && looked < PV_POOL_MAX_LOOKED && taken < PV_POOL_MAX_TAKEN; ++r) {
            for (size_t b = run_begin[r]; b < run_end[r] && ++looked <= PV_POOL_MAX_LOOKED; ++b) {
                const size_t j = entries[b].index;
                const double *q = in->positions + 3 * j;
                const double d2 = (q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]) +
                                  (q[2] - p[2]) * (q[2] - p[2]);
                if (d2 > r2 || j == i || j == in->sizer[i] || in->cells[j] != in->cells[i]) continue;
                /* batches of one size only: a batch's stratification sets its variance per sample */
                if ((uint64_t)in->samples[j] * in->batches[i] != (uint64_t)in->samples[i] * in->batches[j]) continue;
                const double *nq = in->normals + 3 * j;
                if (nn[0] * nq[0] + nn[1] * nq[1] + nn[2] * nq[2] < PV_POOL_NORMAL_COS) continue;
                const double dj = in->batches[j] - 1.0;
                sum += dj * in->batch_variance[j] * in->samples[j];
                dof += dj;
                if (++taken >= PV_POOL_MAX_TAKEN) break;
            }
        }
        prior[i] = dof > 0 && isfinite(sum) ? sum / dof : 0;
        prior_dof[i] = prior[i] > 0 ? dof : 0;
    }
    /* Smyth's moment estimate of the prior's weight: the spread of
     * log(u / u0) beyond what the two estimates' own chance spreads give */
    double mean = 0, square = 0, chance = 0;
    size_t used = 0;
    for (size_t a = 0; a < m; ++a) {
        const size_t i = entries[a].index;
        if (!(prior_dof[i] > 0)) continue;
        const double d = in->batches[i] - 1.0, u = in->batch_variance[i] * in->samples[i];
        const double e = log(u / prior[i]) - digamma(d / 2) + log(d / 2);
        used++;
        const double delta = e - mean;
        mean += delta / used;
        square += delta * (e - mean);
        chance += trigamma(d / 2) + trigamma(prior_dof[i] / 2);
    }
    if (used < 3) goto own;
    const double excess = square / (used - 1) - chance / used;
    if (isnan(excess)) goto own;
    const double d0 = excess > 0 ? 2 * trigamma_inverse(excess) : INFINITY;
    if (summary) summary->prior_dof = d0;
    for (size_t a = 0; a < m; ++a) {
        const size_t i = entries[a].index;
        if (!(prior_dof[i] > 0)) {
            out[i] = in->batch_variance[i];
            continue;
        }
        const double d = in->batches[i] - 1.0, u = in->batch_variance[i] * in->samples[i];
        if (u > f_quantile_995(d, prior_dof[i]) * prior[i]) { /* noisier than its neighbours beyond chance */
            out[i] = in->batch_variance[i];
            if (summary) summary->kept_own++;
            continue;
        }
        const double w = fmin(fmin(d0, PV_POOL_PRIOR_SHARE * d), prior_dof[i]);
        out[i] = (w * prior[i] + d * u) / (w + d) / in->samples[i];
        if (summary) summary->pooled++;
    }
    free(entries), free(prior_dof);
    return 1;
own: /* nothing pooled: every point keeps its own */
    for (size_t i = 0; i < n; ++i) out[i] = in->batch_variance[i];
    free(entries), free(prior_dof);
    return 1;
}
