/* stderr_pooling.h - internal: the error bars of neighbouring points pooled
 * (empirical Bayes, as limma's moderated variances: Smyth 2004). */
#ifndef PVACC_STDERR_POOLING_H
#define PVACC_STDERR_POOLING_H

#include <stddef.h>
#include <stdint.h>

/* A point's variance, estimated from its own B batches, has B - 1 degrees of
 * freedom; with 16 batches its error bar misses by more than 4 sigma about 6
 * times as often as a known sigma would (Student's tails).  Points of the
 * same cell and orientation a few spacings apart have nearly the same
 * variance per sample, so each point's is pooled with theirs:
 *   u~ = (d0 u0 + d u) / (d0 + d),
 * u = batch variance x samples (per sample), d = B - 1, u0 the neighbours'
 * dof-weighted mean of u (neighbours whose batches are of the same size: a
 * batch's stratification sets its variance per sample), d0 the prior's weight: Smyth's moment estimate from
 * the spread of log(u / u0) beyond what chance gives, at most
 * PV_POOL_PRIOR_SHARE x d (the point's own batches keep a quarter of the
 * weight) and at most the neighbours' own degrees of freedom.  A point
 * whose u exceeds its neighbours' beyond chance (F(d, neighbours' dof) at
 * 0.995: a shadow edge through it) keeps its own.  The point whose run sized this one's is
 * left out of its prior (sizes and prior would otherwise share the same luck). */
#define PV_POOL_PRIOR_SHARE 3.0
#define PV_POOL_NORMAL_COS 0.995 /* neighbours within 5.7 degrees of orientation */

typedef struct pv_pool_input {
    size_t count;
    const double *positions, *normals; /* 3 per point, normals of unit length */
    const uint32_t *cells;
    const double *batch_variance; /* variance of the point's mean from its batches (0: none) */
    const uint32_t *batches;      /* batches behind it */
    const uint32_t *samples;      /* hemisphere samples in those batches */
    const size_t *sizer;          /* the point whose run sized this one's; SIZE_MAX: none */
    double radius;                /* how far neighbours are looked for */
} pv_pool_input;

typedef struct pv_pool_summary {
    size_t pooled, kept_own;      /* points pooled; points kept apart by the F test */
    double prior_dof;             /* Smyth's d0 before the cap (INFINITY: no spread beyond chance) */
} pv_pool_summary;

/* Each point's pooled batch variance into out (its own where it has none or
 * no neighbour).  Deterministic: one thread, a fixed order.  Returns 0 if
 * out of memory (out untouched).  out, which holds the priors meanwhile, must
 * not be batch_variance. */
int pv_pool_variances(const pv_pool_input *in, double *out, pv_pool_summary *summary);

#endif
