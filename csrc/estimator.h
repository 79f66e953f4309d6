/* estimator.h - internal: the Monte Carlo estimate of Acc at one point
 * (DESIGN.md section 3).  Shared constants live in pv_estimator; per-thread
 * caches and counters in pv_worker_state. */
#ifndef PVACC_ESTIMATOR_H
#define PVACC_ESTIMATOR_H

#include <math.h>
#include <stdatomic.h>

#include "embree_compat.h"
#include "occluder_bounds.h"
#include "pvacc.h"

/* Per-point importance table over the cosine-warped unit square. */
#define PV_TABLE_RINGS 16
#define PV_TABLE_SECTORS 32
/* Share of the uniform (cosine) density mixed into the importance density:
 * keeps the estimator unbiased where the table misses light, and bounded. */
#define PV_DEFENSIVE_MIX 0.1

/* Skies of at most this many suns have each sun's disc tested on its own
 * (pv_occluder_bounds_cone_clear): a weather period's thousands are not. */
#define PV_CLEAR_SUNS 8

/* Batches behind every standard error unless pvacc_job_set_batches says
 * otherwise: 15 degrees of freedom. */
#define PV_MIN_BATCHES 16
/* The largest stratified batch at PV_MIN_BATCHES batches; with fewer
 * batches it grows alike (the same samples in fewer, larger nets).  Runs of
 * a fixed count take nets up to PV_FIXED_STRATIFIED_CAP: where visibility
 * has edges a net's variance keeps falling with its size (the dwelling at
 * 4096 samples, 16 nets of 256 instead of 64 of 64: 0.58x the variance at
 * the same rays; the calculator at 8192: 0.71x).  Adaptive runs keep
 * PV_STRATIFIED_CAP: their runs are sized from the pilot's small nets, and
 * with larger ones the final preset traced 4 % more rays for the same
 * error (stop 42). */
#define PV_STRATIFIED_CAP 64
#define PV_FIXED_STRATIFIED_CAP 1024
/* Batches traced together, so that ray packets stay full even for small batches. */
#define PV_GROUP 64

/* The batch size for a run of `samples` directions in `batches` batches: a
 * power of two, at most cap. */
static inline uint32_t pv_batch_size(uint32_t samples, uint32_t batches, uint32_t cap)
{
    uint32_t target = samples >= batches ? samples / batches : 1, size = 1;
    while (size <= target / 2 && size * 2 <= cap) size *= 2;
    return size;
}

/* The most points a paired tile holds (the job's chunks of paired tiles are no longer). */
#define PV_TILE_MEMBERS 64

typedef struct pv_estimator {
    RTCScene scene;
    const pvacc_sky *sky;
    double center[3];
    double half_extent;
    pvacc_sampler sampler;     /* resolved: never AUTO */
    uint32_t batch_size;       /* hemisphere samples per batch (replicate); the pilot's in adaptive mode */
    uint32_t batch_cap;        /* largest batch: PV_(FIXED_)STRATIFIED_CAP x PV_MIN_BATCHES / batches (8 unstratified) */
    uint32_t batches;          /* batches behind every estimate, at least (pvacc_job_set_batches) */
    uint32_t min_batches, max_batches; /* fixed mode: both the batch count; adaptive: pilot batches, and */
    uint32_t max_samples;      /* adaptive: the cap on all samples, pilot included */
    double target_stderr;      /* 0 = fixed number of batches (max_batches) */
    uint32_t sun_samples;      /* per batch; 0 without a beam */
    uint64_t seed;
    double inverse_reference;  /* 1 / E_ref */
    int piecewise_uniform;     /* sky and ground each of one radiance: no model to evaluate per ray */
    double upper_radiance, lower_radiance;
    double sample_bound;       /* largest value a batch mean can take */
    int tally;                 /* record each unoccluded ray's bin (weather skies' cell tallies) */
    uint32_t patch_count;      /* tally bins: patches, then the ground, then one per sun */
    /* Where occluders can be (NULL: every direction is traced, as the plain
     * cosine sampler always does).  Directions the bounds leave open need no
     * ray; under a piecewise-uniform sky an open cell's light is integrated
     * exactly and only the other cells are sampled. */
    const pv_occluder_bounds *bounds;
    const pv_open_grid *grid;
    double neighbourhood;      /* how far a point's open-sky classification is reused: a few
                                  times the typical distance between neighbouring points */
    double tile_ball;          /* the same for a tile's points: twice as far (pv_ball_reach) */
    uint32_t pair_factor;      /* > 0: paired tiles (pvacc_job_set_paired_tiles), the reference's extra
                                  samples per batch as a multiple of the others' */
} pv_estimator;

/* One run's batches (pv_estimate_point). */
typedef struct batch_stats {
    double mean, m2;      /* Welford, in double: no drift at a million samples */
    double part_mean[2], part_m2[2]; /* the same for the hemisphere's and the sun's parts apart */
    double seen[2];       /* mean batch light of the uncertain rays not blocked: hemisphere, sun */
    double unblocked[2];  /* the same had no uncertain ray been blocked */
    uint64_t traced[2];   /* rays the hemisphere's and the sun's samples traced (the rest were proven open) */
    uint32_t count, size; /* batches, hemisphere directions per batch */
    uint32_t sun_rays;    /* sun rays per batch */
} batch_stats;

enum { PV_REUSE_UNDECIDED = 0, PV_REUSE_OWN, PV_REUSE_BALL };

typedef struct pv_worker_state {
    int have_cache;
    double cached_normal[3];
    double cached_open;        /* E_open / E_ref for cached_normal */
    double cell_probability[PV_TABLE_RINGS * PV_TABLE_SECTORS];
    double ring_probability[PV_TABLE_RINGS];
    /* their running sums, summed from zero in order (warp_by_table) */
    double cell_cumulative[PV_TABLE_RINGS * (PV_TABLE_SECTORS + 1)];
    double ring_cumulative[PV_TABLE_RINGS + 1];
    uint8_t ring_guide[2 * PV_TABLE_RINGS], sector_guide[PV_TABLE_RINGS * PV_TABLE_SECTORS]; /* where its searches start */
    uint64_t sky_rays, ground_rays, sun_rays, skipped, samples;
    /* Suns: per cached normal, the running sum of each sun's sampling weight
     * (its irradiance times a bound of its cosine over the disc). */
    double *sun_cdf;
    uint32_t *sun_guide; /* sun_guide[g]: the first sun whose running weight exceeds g / count of the total */
    uint32_t sun_cdf_capacity;
    double sun_weight_total;
    double sun_hour_cdf[24]; /* suns grouped by clock hour: the running weight at each group's end */
    /* A weather sky's suns (more than PV_CLEAR_SUNS) whose discs lie wholly
     * in cells the classification leaves open are integrated exactly; only
     * the others are sampled (split_suns).  Per sun, in the pick's order:
     * its sampling weight for the cached normal, its light (Acc) if its disc
     * is open (0: cut by the horizon or the face's plane, never exact) and
     * the fine cells its disc can touch (rings lo .. hi, a sector mask; built
     * when a classification first needs them). */
    double *sun_weight, *sun_exact_part;
    uint8_t *sun_ring_lo, *sun_ring_hi;
    uint64_t *sun_sectors;
    int sun_spans_valid;
    uint64_t classification_serial, split_serial; /* a split holds for one classification */
    int split_stale;        /* the normal changed since the last split */
    double sun_exact;       /* Acc carried by the exact suns */
    double sun_share;       /* the sampled suns' share of the suns' weight */
    uint32_t *exact_suns;   /* the exact suns (sky order) and their light */
    double *exact_sun_value;
    uint32_t exact_sun_count;
    /* Their cell tallies, gathered over the points of one cell that share a
     * split (the sum of their weights), then handed to the job as (cell, bin,
     * value) records: thousands of exact suns are not added point by point. */
    double exact_pending;
    uint32_t exact_pending_cell;
    uint32_t *exact_out_cell, *exact_out_bin;
    double *exact_out_value;
    size_t exact_out_count, exact_out_capacity;
    /* Tallies of the point being estimated: (bin, value) of each unoccluded
     * ray of the run that gives the estimate. */
    int tally_on;
    uint32_t *tally_bin;
    uint32_t *tally_batch;      /* the batch index of each record */
    double *tally_value;
    size_t tally_count, tally_capacity;
    uint32_t tally_batch_base;  /* the first batch index of the group being traced */
    int out_of_memory;         /* a buffer above could not grow: the job fails */
    /* The open sky of the point being estimated (estimator->bounds). */
    uint64_t closed[PV_OPEN_RINGS];  /* cells a ray may be blocked in */
    uint64_t blocked[PV_OPEN_RINGS]; /* cells every ray is blocked in (a subset of closed) */
    uint64_t exact[PV_OPEN_RINGS];   /* cells not sampled: their light is known */
    uint64_t above[PV_OPEN_RINGS], below[PV_OPEN_RINGS]; /* wholly above / below the horizon (cached normal) */
    int any_open;        /* some sampled direction may need no ray */
    uint32_t sun_clear;  /* bit k: sun k's disc proven clear (suns PV_CLEAR_SUNS and fewer), as closed is */
    int use_fine;        /* some cell is exact: the fine table samples the others */
    double exact_value;  /* Acc carried by the exact cells */
    double share;        /* the sampled cells' share of the square */
    double fine_probability[PV_OPEN_RINGS * PV_OPEN_SECTORS]; /* weights, while building */
    double fine_ring_probability[PV_OPEN_RINGS];
    double fine_cumulative[PV_OPEN_RINGS * (PV_OPEN_SECTORS + 1)]; /* per ring, running share of its sectors */
    double fine_ring_cumulative[PV_OPEN_RINGS + 1];
    uint8_t fine_ring_guide[2 * PV_OPEN_RINGS];                 /* where warp_fine starts looking */
    uint8_t fine_sector_guide[PV_OPEN_RINGS * PV_OPEN_SECTORS]; /* per ring, built when warp_fine first needs it */
    uint32_t fine_guides_built;                                 /* bit i: ring i's sector guide holds */
    uint64_t open_samples; /* samples of open directions: no ray */
    /* The classification above holds for every origin within open_radius of
     * open_anchor, in the plane of the cached normal through it, for ray
     * origins at least open_clearance above that plane: neighbours reuse it. */
    int open_valid;
    int over_budget;     /* a classification of this chunk ran out of work: the chunk's next points skip theirs */
    /* Whether this chunk's flat points share a ball's classification
     * (estimator.c, choose_reuse), and the work of the ball classification
     * the point being estimated made (0: none). */
    int reuse_choice;
    uint64_t ball_work;
    int horizon_valid;   /* above and below hold for the cached normal */
    double open_anchor[3], open_radius, open_clearance;
    /* The last adaptive point's run, which sizes the next one's if it is
     * near, of the same orientation and open sky (the caller clears
     * neighbour_valid where the order of points restarts: chunks). */
    int neighbour_valid;
    batch_stats neighbour;
    double neighbour_position[3], neighbour_share;
    uint32_t neighbour_sun_clear; /* its suns proven clear: a run sizes only runs that share them */
    double neighbour_sun_share;   /* and its sampled suns' share (split_suns), alike */
    uint64_t neighbour_index; /* the plan index of the point whose run that is */
    /* Paired tiles (estimator->pair_factor): the tile's reference point and,
     * per batch, how much its mean over all its samples exceeds its mean over
     * the first tile_size, which the tile's other points pair with (the same
     * random numbers); each member's batch values, weight, cell and index,
     * for the covariance of the tile's points (pv_tile_finish, which the
     * caller also calls at the end of each chunk: no tile spans two). */
    int tile_valid;
    uint64_t tile_seed;
    uint32_t tile_batches, tile_size, tile_members, tile_capacity;
    uint32_t tile_first, tile_sun; /* the first batch index and sun rays per batch the members share */
    double tile_share;             /* the reference's sampled share and its suns proven clear: an adaptive */
    uint32_t tile_sun_clear;       /* tile's members sample alike (else they run on their own) */
    double tile_sun_share;
    /* Adaptive tiles: the reference's per-sample variance over its own
     * batches; over the tiles so far (each earlier tile's halved), the
     * members' paired per-sample variances and their references' (their
     * ratio sizes the next tile's reference; the caller sets both to 0 where
     * the order of points restarts, chunks). */
    double tile_reference_variance, pair_paired_sum, pair_own_sum;
    double tile_normal[3];
    double *tile_shift;     /* tile_batches */
    /* Weather skies' cell tallies: the tile's shift as (bin, value) pairs, one
     * per bin its reference's rays reached (each member's tally adds them to
     * its own rays'), gathered in a dense scratch row of every bin. */
    uint32_t *tile_tally_bin;
    double *tile_tally_value, *tally_scratch;
    size_t tile_tally_count, tile_tally_capacity, tally_scratch_bins;
    /* and record by record, with the batch (0 .. tile_batches - 1) of each:
     * a member that runs only the first batches adds only theirs */
    uint32_t *tile_record_bin, *tile_record_batch;
    double *tile_record_value;
    size_t tile_record_count;
    double *tile_values;    /* PV_TILE_MEMBERS x tile_batches */
    /* The tile's last member's paired run: it sizes how many of the tile's
     * batches the next member runs (adaptive tiles). */
    int tile_last_valid;
    batch_stats tile_last;
    uint64_t tile_last_index;
    double tile_weight[PV_TILE_MEMBERS];
    uint32_t tile_count[PV_TILE_MEMBERS]; /* the batches each ran: an adaptive member may run the first ones only */
    uint32_t tile_cell[PV_TILE_MEMBERS];
    uint64_t tile_index[PV_TILE_MEMBERS];
    /* what pv_tile_finish found: per cell of the tile with two or more
     * members, its first member and the covariance part of the variance of
     * their weighted sum (to add to the cell's sum of w^2 sigma^2) */
    uint32_t excess_count;
    uint64_t excess_index[PV_TILE_MEMBERS];
    double excess_value[PV_TILE_MEMBERS];
} pv_worker_state;

/* Frees the buffers of a worker state. */
void pv_worker_state_free(pv_worker_state *state);

typedef struct pv_point_estimate {
    double acc, acc_stderr;
    double open;           /* E_open(n) / E_ref: the most any point of this orientation can reach (the
                              shading factor is Acc / open, derived where it is read: pv_point_sf) */
    uint32_t samples;
    double tally_scale;    /* the worker's tally values times this sum to acc */
    /* acc_stderr's parts, for pooling with the neighbours' (stderr_pooling.h):
     * acc_stderr = pv_stderr_from_parts(batch_variance, rare_add, rare_floor) */
    double batch_variance; /* of the mean, from the batches' spread (0: fewer than 2 batches) */
    double rare_add, rare_floor; /* the rare-event pseudo-counts' terms */
    uint32_t batches, batch_samples; /* behind batch_variance: batches, hemisphere samples in them */
    uint64_t sizer;        /* the point whose run sized this one's (UINT64_MAX: none or a pilot) */
} pv_point_estimate;

/* A point's error bar from its parts (pv_point_estimate): the batches'
 * variance of the mean, the rare-event pseudo-counts' term added to it and
 * their floor; written once for the estimator and for pooled variances. */
static inline double pv_stderr_from_parts(double batch_variance, double rare_add, double rare_floor)
{
    return fmax(sqrt(batch_variance + rare_add), rare_floor);
}

/* The part of the surface a point stands for: triangles (in one plane, the
 * point's), vertices relative to the scene centre, with the running share of
 * the area up to each triangle.  NULL = the point itself. */
typedef struct pv_footprint {
    const double *triangles; /* 9 per triangle */
    const double *cumulative; /* per triangle, the last one 1 */
    uint32_t count;
} pv_footprint;

/* How one point is sampled. */
typedef struct pv_point_plan {
    uint64_t index;        /* keys the random numbers, with stream */
    uint64_t stream;       /* 0 = the main pass; others give independent estimates */
    double target_stderr;  /* adaptive mode (estimator->target_stderr > 0) */
    uint64_t fixed_samples; /* > 0: exactly this many samples, whatever the mode */
    int next_shares_normal; /* 1: the next point estimated on this state has the same normal, and may reuse
                               this one's open-sky classification (classified for a ball around both) */
    double weight;          /* paired tiles: the point's weight and cell (the tile's covariance), */
    uint32_t cell;
    int tile_start;         /* and 1 if it starts a tile (its reference), 0 if it joins the current one,
                               2 if it is alone (estimated as without tiles) */
    double pair_rho_floor;  /* adaptive tiles: the least pair_rho a reference of this point's cell may size
                               its tile's run by (its cell's target on the covariance; 0: none) */
    uint32_t ball_points;   /* in an adaptive tile: how many points after it (in a row, of its normal) lie within
                               pv_ball_reach of it, those a ball classified for it serves (choose_reuse) */
} pv_point_plan;

/* Whether a point's run is sized by its error (a pilot, then the rest). */
static inline int pv_plan_adaptive(const pv_estimator *e, const pv_point_plan *plan)
{
    return !plan->fixed_samples && e->target_stderr > 0 && e->max_batches > e->min_batches;
}

/* Whether the point is estimated in a paired tile (the main pass, its cell
 * paired): else as without tiles, bitwise. */
static inline int pv_plan_paired(const pv_estimator *e, const pv_point_plan *plan)
{
    return e->pair_factor && plan->stream == 0 && !plan->fixed_samples && plan->tile_start != 2;
}

/* Whether a tile's rules for its ball apply (pv_ball_reach, choose_reuse):
 * paired, and sized by its error.  At fixed counts the ball's extra sampled
 * cells cost error that no shorter run repays: on the district's every-20th
 * roof at 1024 samples (docs/performance.md) they took the paired texel
 * error from 0.00128 to 0.00186; fixed counts keep the rules of points
 * without tiles. */
static inline int pv_plan_tile_rules(const pv_estimator *e, const pv_point_plan *plan)
{
    return pv_plan_paired(e, plan) && pv_plan_adaptive(e, plan);
}

/* How far the ball classified for a point's neighbours reaches.  A tile's
 * points share their reference's random numbers, and a wider ball keeps more
 * of them on one classification, whose table they then share too.  With
 * choose_reuse counting the points a ball serves, against 4 spacings and a
 * count of 4: the dwelling at 2 cm texels, uniform sky, final, 0.70-0.80x
 * the CPU time (4 pairs of runs); tests/c/test_paired.c's adaptive floor 0.33x
 * the rays at equal error against 0.62x; the district's every-20th roof at
 * final (bench/district.py) 0.98x the texel error, its time within the
 * machine's noise; under CIE 12 (docs/tails.md) the same errors, 1.05-1.08x
 * the rays and no more time. */
static inline double pv_ball_reach(const pv_estimator *e, const pv_point_plan *plan)
{
    return pv_plan_tile_rules(e, plan) ? e->tile_ball : e->neighbourhood;
}

/* Estimates one point.  Returns 0 if cancel became non-zero before the point
 * finished. */
/* With a footprint, every sample (direction and sun ray) starts from its own
 * position, uniform over the footprint's area and stratified like the
 * directions: the estimate is the footprint's mean and its error bar includes
 * the spatial variation. */
int pv_estimate_point(const pv_estimator *estimator, pv_worker_state *state, const pv_point_plan *plan,
                      const double position[3], const double normal[3], double size, const pv_footprint *footprint,
                      const atomic_int *cancel, pv_point_estimate *out);

/* Paired tiles (estimator->pair_factor > 0; fixed sample counts, the main
 * pass): a run of points estimated one after the other on one state, of one
 * normal, the first with plan->tile_start set (the caller groups them: the
 * job's chunks, split into compact parts), form a tile.  The first, its
 * reference, is estimated with (1 + pair_factor) x the samples (the extra
 * ones under the next batch indices); every other point with the
 * reference's random numbers for its own samples plus, per batch, the
 * reference's full mean less its mean over its first samples: a control
 * variate whose mean is 0,
 * so that each estimate stays unbiased and its error bar, from its batches,
 * honest, while the part of the variance the neighbours share falls by the
 * reference's extra samples.  The points of a tile are then correlated:
 * pv_tile_finish closes the tile (pv_estimate_point does when a point starts
 * a new one) and lists, per cell of the tile, the covariance part of the
 * variance of its weighted sum in state->excess_*; the caller reads them
 * after each point (and after pv_tile_finish) and sets excess_count to 0. */
void pv_tile_finish(pv_worker_state *state);

/* Hands the exact suns' tallies gathered so far to state->exact_out_*
 * (estimator.h, exact_pending): the job calls it at the end of each chunk,
 * then adds the records to its cells' tallies. */
void pv_exact_suns_flush(const pv_estimator *estimator, pv_worker_state *state);

/* The points of one cell for the per-hour sun pass (pv_estimate_cell_sun):
 * indices into the job's arrays, with the running share of their weight. */
typedef struct pv_cell_points {
    const size_t *points;
    const double *cumulative; /* per point, the last one 1 */
    size_t count;
    /* NULL, or for a pass of `strata` rays the points' range of each ray's
     * stratum: stratum k's weight share [k, k + 1) / strata falls in
     * points[stratum_first[k] .. stratum_first[k + 1]] (strata + 1 entries) */
    const size_t *stratum_first;
    uint32_t strata;
} pv_cell_points;

/* The first of cumulative[lo .. hi] above x (hi if none): the point whose
 * weight share holds x, for a range known to hold it. */
size_t pv_share_point(const double *cumulative, size_t lo, size_t hi, double x);

/* Where a job's points are: positions, unit normals, sizes and (optional)
 * footprints, as in pvacc_job. */
typedef struct pv_point_source {
    const double *positions, *normals, *sizes;
    const uint64_t *footprint_first;   /* NULL: points are points */
    const double *footprint_triangles;  /* relative to the scene centre */
    const double *footprint_cumulative;
} pv_point_source;

/* The mean over a cell's area of the irradiance from sun `which` of the sky,
 * relative to E_ref: `rays` rays from positions spread over the cell (points
 * chosen by weight, stratified, each position uniform in its footprint) to
 * directions uniform on the solar disc.  *mean and *stderr (of the mean). */
void pv_estimate_cell_sun(const pv_estimator *e, const pv_point_source *source, const pv_cell_points *cell,
                          uint32_t which, uint32_t rays, uint64_t seed, double *mean, double *stderr);

/* The ray origin: the point lifted along its unit normal by a distance that
 * scales with the float precision of its coordinates and of its face, so the
 * origin clears its own surface at any scale and distance from the origin. */
void pv_ray_origin(const double relative_position[3], const double normal[3], double size, float origin[3]);

#endif
