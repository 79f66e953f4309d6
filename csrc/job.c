/* job.c - a job over N sample points: validation, the worker threads, the
 * progress counter, cancellation and the results. */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cell_stats.h"
#include "estimator.h"
#include "extremes.h"
#include "pvacc_weather.h"
#include "scene.h"
#include "sampling.h"
#include "sky.h"
#include "stderr_pooling.h"

/* Cell tallies in fixed point, so that their sums do not depend on which
 * thread adds what first (results are bitwise identical for any thread count). */
#define PV_TALLY_ONE 0x1p50

/* Candidates re-estimated per extreme and cell, and how wide their net is. */
#define PV_EXTREME_CANDIDATES 32
#define PV_EXTREME_Z 3.0

/* How far a point's error bar is pooled with its neighbours': a few point
 * spacings (about 20 neighbours on a grid of texels). */
#define PV_POOL_RADIUS_SPACINGS 2.5

/* Points are handed out in chunks; small enough to balance two cores on a
 * few hundred points, large enough that the shared counter is not contended. */
#define PV_CHUNK 16
/* With paired tiles: a tile lies within one chunk (pv_tile_finish), and
 * larger chunks hold more tiles (each at most PV_TILE_POINTS). */
#define PV_PAIRED_CHUNK 64
/* Adaptive tiles size each reference's run by how pairing did in the tile
 * before (the chunk's first is sized as without pairing): 16 tiles a chunk. */
#define PV_PAIRED_ADAPTIVE_CHUNK 256

typedef enum job_state { JOB_READY, JOB_RUNNING, JOB_DONE, JOB_CANCELLED } job_state;

struct pvacc_job {
    pvacc_context *context;
    pv_estimator estimator;
    pv_open_grid *open_grid;   /* the estimator's cells of open sky */
    pvacc_settings settings;
    size_t count;
    uint32_t cell_count;
    double *positions, *normals, *weights, *sizes;
    double *targets; /* per point, NULL = settings.target_stderr */
    uint64_t *footprint_first; /* count + 1, NULL = points are points */
    double *footprint_triangles; /* 9 per triangle, relative to the scene centre */
    double *footprint_cumulative; /* per triangle: the point's area share up to and including it */
    size_t *order;   /* processing order: points that share a normal in a row, so that
                        the per-normal work (E_open, the importance table) is cached;
                        random numbers are keyed by point, so the order changes no result */
    uint32_t *cells;
    /* results, written by the workers, visible only after success */
    double *acc, *acc_stderr, *open; /* the shading factor is derived: Acc / open (pv_point_sf) */
    /* paired tiles (pvacc_job_set_paired_tiles): per point, the covariance
     * part of its tile's cell sum's variance that it carries (pv_tile_finish;
     * 0 for most points), added to its cell's; NULL when tiles are off */
    double *cov_excess;
    /* per cell: the target on its mean's error (pvacc_job_set_cell_targets;
     * NULL: none) and, for adaptive tiles, the least pair_rho its references
     * may size by (pv_point_plan; > 1: its points are not paired) */
    double *cell_targets, *pair_rho_floor;
    unsigned char *may_pair; /* per point (pvacc_job_set_point_pairing; NULL: every point may) */
    int any_pairable;        /* adaptive tiles: some point may be paired (else the job runs as without) */
    uint32_t *samples;
    /* the parts of each main-pass error bar, kept when they are pooled with
     * the neighbours' (pvacc_job_set_stderr_pooling; NULL: not pooled) */
    struct pool_parts {
        double *variance, *rare_add, *rare_floor;
        uint32_t *batches, *samples;
        size_t *sizer;
    } *pool;
    pv_pool_summary pool_summary;
    double pool_spacing; /* the typical distance between neighbours of one orientation */
    /* second pass: fresh estimates of the candidates for each cell's extremes */
    size_t *refine, refine_count; /* room for 2 x PV_EXTREME_CANDIDATES per cell, or count if fewer */
    double *extreme_acc, *extreme_stderr; /* per candidate: its fresh estimate, then combined with the main
                                             pass's (the key the winners are chosen by) */
    /* third pass: each cell's winning candidates (min and max) once more,
     * independently, so the reported extreme is not the minimum of noisy
     * values (biased low) but an unbiased estimate of the chosen point */
    size_t *winners, winner_count; /* the list (2 x cell_count), then per cell its low and high winner's slot */
    double *winner_acc, *winner_stderr; /* per slot of the list; the error, the shortfall's included */
    /* what choosing a cell's extremes may cost (shortfall_pass): the
     * candidates' keys and errors grouped by cell, then per cell (low, high) */
    unsigned char *refine_ends; /* per candidate: which extremes it stands for (PV_EXTREME_LOW | HIGH) */
    size_t *group_first;        /* cell_count + 1 */
    double *group_keys, *group_sigmas;
    unsigned char *group_ends;
    double *cell_shortfall;     /* 2 x cell_count */
    /* the extremes' cost cap (pvacc_job_set_extreme_budget; 0: none) and,
     * per cell, the multiplier of its refinement (both passes) */
    double extreme_budget;
    uint32_t *cell_refinement;
    int refine_failed;
    pthread_barrier_t barrier;
    pthread_mutex_t start_lock;
    pthread_cond_t start_signal;
    int start_word; /* 0 wait, 1 go, 2 give up (not every worker could be started) */
    pvacc_cell_result *cell_results;
    /* cell tallies (weather skies): cell_count x tally_bins fixed-point sums */
    _Atomic int64_t *tallies;
    uint32_t tally_bins;
    double *tally_cell_weight; /* per cell, sum of its point weights */
    atomic_int out_of_memory;  /* a worker's buffer could not grow */
    /* the per-hour sun pass (weather skies): cell_count x sun_count */
    double *cell_sun_mean, *cell_sun_stderr;
    uint32_t cell_sun_rays;
    job_state state;
    /* Each on its own cache line: workers poll cancel once per batch, and a
     * line shared with counters that the other core writes would miss every
     * time (this cost 10 % of the ray rate on two cores). */
    _Alignas(64) atomic_int cancel;
    _Alignas(64) atomic_uint_fast64_t next_point;
    _Alignas(64) atomic_uint_fast64_t points_done;
    _Alignas(64) atomic_uint_fast64_t next_refine;
    _Alignas(64) atomic_uint_fast64_t next_winner;
    _Alignas(64) atomic_uint_fast64_t next_shortfall;
    _Alignas(64) char padding;
    pthread_mutex_t stats_lock;
    pvacc_job_stats stats;
    pthread_t *threads;
    uint32_t thread_count, threads_started;
    struct timespec started;
};

void pvacc_settings_init(pvacc_settings *settings)
{
    if (!settings) return;
    memset(settings, 0, sizeof *settings);
    settings->sampler = PVACC_SAMPLER_AUTO;
    settings->samples = 256;
    settings->target_stderr = 0;
    settings->min_samples = 128;
    settings->max_samples = 4096;
    settings->sun_samples_per_batch = 8;
    settings->seed = 1;
    settings->threads = 0;
    settings->extreme_refinement = 16;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The median distance between points that follow each other in the order
 * and share a normal (at most 65536 of them looked at); 0 if none.  Normals
 * are shared if equal (min_cos < 0) or within acos(min_cos) of each other. */
static double typical_spacing(const size_t *order, size_t n, const double *normals, const double *positions,
                              double min_cos)
{
    size_t stride = n / 65536 + 1, count = 0;
    double *d = malloc(sizeof *d * (n / stride + 1));
    if (!d) return 0;
    for (size_t k = 1; k < n; k += stride) {
        size_t i = order[k - 1], j = order[k];
        const double *a = normals + 3 * i, *b = normals + 3 * j;
        if (min_cos < 0 ? memcmp(a, b, 3 * sizeof(double)) != 0 : a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < min_cos)
            continue;
        double dx = positions[3 * i] - positions[3 * j], dy = positions[3 * i + 1] - positions[3 * j + 1],
               dz = positions[3 * i + 2] - positions[3 * j + 2], distance = sqrt(dx * dx + dy * dy + dz * dz);
        if (distance > 0) d[count++] = distance;
    }
    double median = 0;
    if (count) {
        qsort(d, count, sizeof *d, by_value);
        median = d[count / 2];
    }
    free(d);
    return median;
}

/* Batches: `batches` of them at the smallest sample count, so that the
 * standard error has batches - 1 degrees of freedom (16: 2-sigma coverage
 * 0.94 for one point, more for cell means); the largest stratified batch
 * grows as they get fewer (the same samples in fewer, larger nets).
 * Independent sampling needs no larger batches than one ray packet, and
 * keeps 16: its variance does not depend on how samples are batched. */
static void plan_batches(pv_estimator *e, const pvacc_settings *s, uint32_t batches)
{
    const int adaptive = s->target_stderr != 0;
    if (e->sampler == PVACC_SAMPLER_COSINE) batches = PV_MIN_BATCHES; /* independent samples gain nothing from size */
    uint32_t cap = e->sampler == PVACC_SAMPLER_COSINE ? 8
                   : (adaptive ? PV_STRATIFIED_CAP : PV_FIXED_STRATIFIED_CAP) * PV_MIN_BATCHES / batches;
    uint32_t batch = pv_batch_size(adaptive ? s->min_samples : s->samples, batches, cap);
    e->batches = batches;
    e->batch_size = batch;
    e->batch_cap = cap;
    e->max_samples = adaptive ? s->max_samples : s->samples;
    if (adaptive) {
        e->min_batches = (s->min_samples + batch - 1) / batch;
        e->max_batches = (s->max_samples + batch - 1) / batch;
        if (e->min_batches < 2 && e->max_batches >= 2) e->min_batches = 2;
    } else {
        e->min_batches = e->max_batches = (s->samples + batch - 1) / batch;
    }
}

static pvacc_status configure(pvacc_job *job, const pvacc_scene *scene, const pvacc_sky *sky)
{
    pvacc_context *ctx = job->context;
    const pvacc_settings *s = &job->settings;
    pv_estimator *e = &job->estimator;
    memset(e, 0, sizeof *e);
    if (s->sampler < PVACC_SAMPLER_AUTO || s->sampler > PVACC_SAMPLER_SKY_IMPORTANCE)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "settings: unknown sampler %d", (int)s->sampler);
    e->sampler = s->sampler;
    if (e->sampler == PVACC_SAMPLER_AUTO)
        e->sampler = pv_sky_is_piecewise_uniform(sky) ? PVACC_SAMPLER_COSINE_STRATIFIED : PVACC_SAMPLER_SKY_IMPORTANCE;
    const int adaptive = s->target_stderr != 0;
    /* bounded first: the batch arithmetic below is in 32 bits */
    if (s->samples > PVACC_MAX_SAMPLES || s->min_samples > PVACC_MAX_SAMPLES || s->max_samples > PVACC_MAX_SAMPLES)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                       "settings: samples %u, min_samples %u, max_samples %u: each must be <= %u (PVACC_MAX_SAMPLES)",
                       s->samples, s->min_samples, s->max_samples, PVACC_MAX_SAMPLES);
    if (s->sun_samples_per_batch > PVACC_MAX_SUN_SAMPLES_PER_BATCH)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                       "settings: sun_samples_per_batch %u must be <= %u (PVACC_MAX_SUN_SAMPLES_PER_BATCH)",
                       s->sun_samples_per_batch, PVACC_MAX_SUN_SAMPLES_PER_BATCH);
    if (s->threads > PVACC_MAX_THREADS)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "settings: threads %u must be <= %u (PVACC_MAX_THREADS)",
                       s->threads, PVACC_MAX_THREADS);
    if (adaptive) {
        if (!(s->target_stderr > 0) || !isfinite(s->target_stderr))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "settings: target_stderr %g must be > 0 and finite",
                           s->target_stderr);
        if (s->min_samples < 1 || s->max_samples < s->min_samples)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                           "settings: need 1 <= min_samples (%u) <= max_samples (%u)", s->min_samples, s->max_samples);
    } else if (s->samples < 1) {
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "settings: samples must be >= 1 (got 0)");
    }
    plan_batches(e, s, PV_MIN_BATCHES);
    if (adaptive) e->target_stderr = s->target_stderr;
    const pv_sun_set *suns = pv_sky_suns(sky);
    if (suns->count) {
        if (s->sun_samples_per_batch < 1)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "settings: the sun beam needs sun_samples_per_batch >= 1");
        e->sun_samples = s->sun_samples_per_batch;
    }
    e->scene = pv_scene_embree(scene);
    e->sky = sky;
    if (e->sampler != PVACC_SAMPLER_COSINE && pv_scene_bounds(scene)) {
        e->bounds = pv_scene_bounds(scene);
        e->grid = job->open_grid;
    }
    pv_scene_frame(scene, e->center, &e->half_extent);
    e->seed = s->seed;
    e->inverse_reference = 1 / pv_sky_reference(sky);
    e->piecewise_uniform = pv_sky_is_piecewise_uniform(sky);
    const double up[3] = {0, 0, 1}, down[3] = {0, 0, -1};
    e->upper_radiance = pv_sky_radiance(sky, up);
    e->lower_radiance = pv_sky_radiance(sky, down);
    double largest = M_PI * pv_sky_max_radiance(sky) * e->inverse_reference;
    if (e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE) largest /= PV_DEFENSIVE_MIX;
    largest += suns->total * e->inverse_reference; /* a sun ray's value is at most total / K */
    e->sample_bound = largest;
    return PVACC_OK;
}

typedef struct normal_key {
    double n[3];
    uint64_t place; /* Morton code of the position */
    size_t index;
} normal_key;

static int by_place(const void *a, const void *b)
{
    const normal_key *x = a, *y = b;
    if (x->place != y->place) return x->place < y->place ? -1 : 1;
    return (x->index > y->index) - (x->index < y->index);
}

static int by_normal(const void *a, const void *b)
{
    const normal_key *x = a, *y = b;
    int c = memcmp(x->n, y->n, sizeof x->n);
    return c ? c : by_place(a, b);
}

/* 21 bits of each coordinate in [0, 1], interleaved: neighbours in space are
 * mostly neighbours in this order. */
static uint64_t morton(const double unit[3])
{
    uint64_t code = 0;
    uint32_t q[3];
    for (int k = 0; k < 3; ++k) {
        double x = unit[k] < 0 ? 0 : unit[k] > 1 ? 1 : unit[k];
        q[k] = (uint32_t)(x * 2097151.0);
    }
    for (int bit = 20; bit >= 0; --bit)
        for (int k = 0; k < 3; ++k) code = (code << 1) | ((q[k] >> bit) & 1u);
    return code;
}

/* Groups equal normals (bitwise) together and, among them, orders points
 * along a space-filling curve, so that neighbours come one after another
 * (they share the open-sky classification, estimator.c).  A point whose
 * normal no other point has (a curved surface) shares nothing with the
 * points of nearby normals: those points come last, along the same curve,
 * so that neighbours in space follow each other there too (coherent rays;
 * a chunk's points see the same clutter, estimator.c's over_budget). */
static void sort_by_normal(size_t *order, size_t n, const double *normals, const double *positions,
                           const double center[3], double half_extent)
{
    normal_key *keys = malloc(sizeof *keys * (n ? n : 1));
    if (!keys) return; /* the identity order is still correct, only slower */
    double span = half_extent > 0 ? 2 * half_extent : 1;
    for (size_t i = 0; i < n; ++i) {
        memcpy(keys[i].n, normals + 3 * i, sizeof keys[i].n);
        double unit[3];
        for (int k = 0; k < 3; ++k) unit[k] = (positions[3 * i + k] - center[k]) / span + 0.5;
        keys[i].place = morton(unit);
        keys[i].index = i;
    }
    qsort(keys, n, sizeof *keys, by_normal);
    size_t shared = 0, alone = 0;
    for (size_t i = 0; i < n; ++i) {
        const int single = (i == 0 || memcmp(keys[i].n, keys[i - 1].n, sizeof keys[i].n)) &&
                           (i + 1 == n || memcmp(keys[i].n, keys[i + 1].n, sizeof keys[i].n));
        if (single) keys[alone++] = keys[i]; /* alone <= i: the unread keys stay in place */
        else order[shared++] = keys[i].index;
    }
    qsort(keys, alone, sizeof *keys, by_place);
    for (size_t i = 0; i < alone; ++i) order[shared + i] = keys[i].index;
    free(keys);
}

static pvacc_status copy_points(pvacc_job *job, const pvacc_points *p)
{
    pvacc_context *ctx = job->context;
    size_t n = p->count;
    if ((uint64_t)n > PVACC_MAX_POINTS || n > SIZE_MAX / (9 * sizeof(double)))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "points: count %zu is more than %llu (PVACC_MAX_POINTS)",
                       n, (unsigned long long)PVACC_MAX_POINTS);
    if (n && (!p->positions || !p->normals))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "points: positions and normals are required");
    job->cell_count = p->cell_count ? p->cell_count : 1;
    if (!p->cells && p->cell_count > 1)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "points: cell_count is %u but no cells array was given",
                       p->cell_count);
    for (size_t i = 0; i < n; ++i) {
        const double *x = p->positions + 3 * i, *nn = p->normals + 3 * i;
        for (int k = 0; k < 3; ++k) {
            if (!(fabs(x[k]) <= PVACC_MAX_COORDINATE))
                return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                               "point %zu: position %c = %g is not finite or beyond %g (PVACC_MAX_COORDINATE)", i,
                               "xyz"[k], x[k], PVACC_MAX_COORDINATE);
            if (!isfinite(nn[k]))
                return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point %zu: normal %c = %g is not finite", i,
                               "xyz"[k], nn[k]);
        }
        if (fmax(fabs(nn[0]), fmax(fabs(nn[1]), fabs(nn[2]))) == 0)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                           "point %zu: zero-length normal (%g, %g, %g); its face is degenerate", i, nn[0], nn[1], nn[2]);
        if (p->weights && !(p->weights[i] >= 0 && p->weights[i] <= PVACC_MAX_COORDINATE))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point %zu: weight %g must be in 0..%g", i,
                           p->weights[i], PVACC_MAX_COORDINATE);
        if (p->sizes && !(p->sizes[i] >= 0 && p->sizes[i] <= PVACC_MAX_COORDINATE))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point %zu: size %g must be in 0..%g", i,
                           p->sizes[i], PVACC_MAX_COORDINATE);
        if (p->cells && p->cells[i] >= job->cell_count)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point %zu: cell %u is out of range (cell_count %u)", i,
                           p->cells[i], job->cell_count);
    }
    size_t m = n ? n : 1;
    job->count = n;
    job->positions = malloc(sizeof(double) * 3 * m);
    job->normals = malloc(sizeof(double) * 3 * m);
    job->weights = malloc(sizeof(double) * m);
    job->sizes = malloc(sizeof(double) * m);
    job->cells = malloc(sizeof(uint32_t) * m);
    job->acc = malloc(sizeof(double) * m);
    job->acc_stderr = malloc(sizeof(double) * m);
    job->samples = malloc(sizeof(uint32_t) * m);
    job->open = malloc(sizeof(double) * m);
    job->cell_results = malloc(sizeof(pvacc_cell_result) * job->cell_count);
    /* the extremes' arrays are per candidate, not per point: at most
     * 2 x PV_EXTREME_CANDIDATES of them per cell */
    const size_t cells1 = job->cell_count ? job->cell_count : 1;
    const size_t r = 2 * (size_t)PV_EXTREME_CANDIDATES * cells1 < m ? 2 * (size_t)PV_EXTREME_CANDIDATES * cells1 : m;
    job->refine = malloc(sizeof(size_t) * r);
    job->winners = malloc(sizeof(size_t) * 4 * cells1);
    job->winner_acc = malloc(sizeof(double) * 2 * cells1);
    job->winner_stderr = malloc(sizeof(double) * 2 * cells1);
    job->order = malloc(sizeof(size_t) * m);
    job->extreme_acc = malloc(sizeof(double) * r);
    job->extreme_stderr = malloc(sizeof(double) * r);
    job->cell_refinement = malloc(sizeof(uint32_t) * cells1);
    job->refine_ends = malloc(r);
    job->group_first = malloc(sizeof(size_t) * (cells1 + 1));
    job->group_keys = malloc(sizeof(double) * r), job->group_sigmas = malloc(sizeof(double) * r);
    job->group_ends = malloc(r);
    job->cell_shortfall = malloc(sizeof(double) * 2 * cells1);
    if (!job->cell_refinement || !job->refine_ends || !job->group_first || !job->group_keys || !job->group_sigmas ||
        !job->group_ends || !job->cell_shortfall || !job->positions || !job->normals || !job->weights || !job->sizes ||
        !job->cells || !job->acc || !job->acc_stderr || !job->samples ||
        !job->cell_results || !job->refine || !job->extreme_acc || !job->extreme_stderr || !job->order || !job->open ||
        !job->winners || !job->winner_acc || !job->winner_stderr)
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "points: out of memory for %zu points", n);
    if (!n) return PVACC_OK;
    memcpy(job->positions, p->positions, sizeof(double) * 3 * n);
    for (size_t i = 0; i < n; ++i) { /* unit normals; scaled first, so 1e-200 or 1e300 components work */
        const double *nn = p->normals + 3 * i;
        double scale = fmax(fabs(nn[0]), fmax(fabs(nn[1]), fabs(nn[2])));
        double u[3] = {nn[0] / scale, nn[1] / scale, nn[2] / scale};
        double length = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        for (int k = 0; k < 3; ++k) job->normals[3 * i + k] = u[k] / length;
    }
    for (size_t i = 0; i < n; ++i) job->order[i] = i;
    sort_by_normal(job->order, n, job->normals, job->positions, job->estimator.center, job->estimator.half_extent);
    /* how far a point's open-sky classification is reused: a few point
     * spacings, but not more than a small part of the scene (sparse points) */
    const double spacing = typical_spacing(job->order, n, job->normals, job->positions, -1);
    job->estimator.neighbourhood = fmin(4 * spacing, job->estimator.half_extent / 32);
    job->estimator.tile_ball = fmin(8 * spacing, job->estimator.half_extent / 32);
    job->pool_spacing = typical_spacing(job->order, n, job->normals, job->positions, PV_POOL_NORMAL_COS);
    for (size_t i = 0; i < n; ++i) {
        job->weights[i] = p->weights ? p->weights[i] : 1.0;
        job->sizes[i] = p->sizes ? p->sizes[i] : 0.0;
        job->cells[i] = p->cells ? p->cells[i] : 0;
    }
    return PVACC_OK;
}

pvacc_status pvacc_job_create(pvacc_context *context, const pvacc_scene *scene, const pvacc_sky *sky,
                              const pvacc_points *points, const pvacc_settings *settings, pvacc_job **out_job)
{
    if (!context || !out_job) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_job = NULL;
    if (!scene || !sky || !points)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "job: scene, sky and points are required");
    if (!pv_scene_is_committed(scene))
        return pv_fail(context, PVACC_ERROR_INVALID_STATE, "job: the scene is not committed");
    pvacc_job *job = aligned_alloc(64, (sizeof *job + 63) / 64 * 64);
    if (!job) return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory");
    memset(job, 0, sizeof *job);
    job->context = context;
    pthread_mutex_init(&job->stats_lock, NULL);
    pthread_mutex_init(&job->start_lock, NULL);
    pthread_cond_init(&job->start_signal, NULL);
    if (settings)
        job->settings = *settings;
    else
        pvacc_settings_init(&job->settings);
    pvacc_status status = PVACC_OK;
    if (pv_scene_bounds(scene)) {
        job->open_grid = malloc(sizeof *job->open_grid);
        if (job->open_grid)
            pv_open_grid_init(job->open_grid);
        else
            status = pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory");
    }
    if (status == PVACC_OK) status = configure(job, scene, sky);
    if (status == PVACC_OK) status = copy_points(job, points);
    if (status != PVACC_OK) {
        pvacc_job_destroy(job);
        return status;
    }
    job->state = JOB_READY;
    *out_job = job;
    return PVACC_OK;
}

static const pv_footprint *footprint_of(const pvacc_job *job, size_t i, pv_footprint *buffer)
{
    if (!job->footprint_first) return NULL;
    uint64_t first = job->footprint_first[i];
    buffer->triangles = job->footprint_triangles + 9 * first;
    buffer->cumulative = job->footprint_cumulative + first;
    buffer->count = (uint32_t)(job->footprint_first[i + 1] - first);
    return buffer;
}

/* A worker's running sums of one cell's tally row.  Committing every
 * record with an atomic add on the shared row cost 7 % of an annual bake on
 * two cores (both workers write the same cell's lines); the records go here
 * instead and reach the shared row when the worker moves to another cell or
 * ends its chunk.  Integer sums: the result is the same, in any order. */
struct tally_row {
    uint32_t cell;       /* the row's cell, or UINT32_MAX: none yet */
    int64_t *sum;        /* tally_bins sums, zero where not touched */
    uint32_t *touched;   /* the bins written since the last flush, each once */
    unsigned char *listed; /* per bin: in touched */
    uint32_t touched_count;
};

static void tally_row_flush(pvacc_job *job, struct tally_row *row)
{
    if (row->cell == UINT32_MAX) return;
    _Atomic int64_t *shared = job->tallies + (size_t)row->cell * job->tally_bins;
    for (uint32_t k = 0; k < row->touched_count; ++k) {
        uint32_t bin = row->touched[k];
        atomic_fetch_add_explicit(&shared[bin], row->sum[bin], memory_order_relaxed);
        row->sum[bin] = 0, row->listed[bin] = 0;
    }
    row->touched_count = 0;
    row->cell = UINT32_MAX;
}

/* llround(x), inline (libm's call cost 1.5 % of an annual bake): x less its
 * truncation is exact below 2^53, and above it x is an integer. */
static inline int64_t round_half_away(double x)
{
    const int64_t t = (int64_t)x;
    const double rest = x - (double)t;
    return t + (rest >= 0.5) - (rest <= -0.5);
}

/* Adds value to bin of cell c: in the worker's row, or, without one (no
 * memory for it), straight to the shared row. */
static void tally_add(pvacc_job *job, struct tally_row *row, uint32_t c, uint32_t bin, int64_t value)
{
    if (!row->sum) {
        atomic_fetch_add_explicit(&job->tallies[(size_t)c * job->tally_bins + bin], value, memory_order_relaxed);
        return;
    }
    if (row->cell != c) tally_row_flush(job, row), row->cell = c;
    if (!row->listed[bin]) row->listed[bin] = 1, row->touched[row->touched_count++] = bin;
    row->sum[bin] += value;
}

/* Adds the point's share of its cell mean, bin by bin. */
static void commit_tallies(pvacc_job *job, pv_worker_state *state, struct tally_row *row, size_t i, double scale)
{
    uint32_t c = job->cells[i];
    double w = job->tally_cell_weight[c];
    if (!(w > 0)) return;
    double factor = scale * job->weights[i] / w * PV_TALLY_ONE;
    for (size_t k = 0; k < state->tally_count; ++k)
        tally_add(job, row, c, state->tally_bin[k], round_half_away(state->tally_value[k] * factor));
    state->tally_count = 0;
}

/* Adds the exact suns' records the estimator gathered (pv_exact_suns_flush):
 * each a cell, a bin and the sum of its points' weights times the sun's light. */
static void commit_exact_suns(pvacc_job *job, pv_worker_state *state, struct tally_row *row)
{
    for (size_t r = 0; r < state->exact_out_count; ++r) {
        uint32_t c = state->exact_out_cell[r];
        double w = job->tally_cell_weight[c];
        if (!(w > 0)) continue;
        tally_add(job, row, c, state->exact_out_bin[r], round_half_away(state->exact_out_value[r] / w * PV_TALLY_ONE));
    }
    state->exact_out_count = 0;
}

/* Points i and j have the same normal, bit for bit: the next may reuse the
 * per-normal work and the open-sky classification of the one before. */
static int same_normal(const pvacc_job *job, size_t i, size_t j)
{
    return !memcmp(job->normals + 3 * i, job->normals + 3 * j, 3 * sizeof job->normals[0]);
}

/* How many of the points after list[k] (up to end), in a row and of its
 * normal, lie within reach of it: those a ball classified for it serves.
 * Counted up to PV_BALL_POINTS_MAX. */
#define PV_BALL_POINTS_MAX 64
static uint32_t ball_points(const pvacc_job *job, const size_t *list, size_t k, size_t end, double reach)
{
    const double *p = job->positions + 3 * list[k], r2 = reach * reach;
    uint32_t count = 0;
    for (size_t j = k + 1; j < end && count < PV_BALL_POINTS_MAX && same_normal(job, list[k], list[j]); ++j, ++count) {
        const double *q = job->positions + 3 * list[j];
        const double d2 = (q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]) + (q[2] - p[2]) * (q[2] - p[2]);
        if (!(d2 <= r2)) break;
    }
    return count;
}

/* The pooling's parts of every error bar exist from the start of a run
 * until they are pooled (pool_stderr), not while the extremes are refined. */
static int pool_arrays_alloc(struct pool_parts *q, size_t count)
{
    const size_t m = count ? count : 1; /* zeros: a point a failed main pass never reached is never pooled */
    q->variance = calloc(m, sizeof(double)), q->rare_add = calloc(m, sizeof(double));
    q->rare_floor = calloc(m, sizeof(double)), q->batches = calloc(m, sizeof(uint32_t));
    q->samples = calloc(m, sizeof(uint32_t)), q->sizer = calloc(m, sizeof(size_t));
    return q->variance && q->rare_add && q->rare_floor && q->batches && q->samples && q->sizer;
}

static void pool_arrays_free(struct pool_parts *q)
{
    free(q->variance), free(q->rare_add), free(q->rare_floor), free(q->batches), free(q->samples), free(q->sizer);
    q->variance = q->rare_add = q->rare_floor = NULL, q->batches = q->samples = NULL, q->sizer = NULL;
}

static void pool_free(struct pool_parts *q)
{
    if (!q) return;
    pool_arrays_free(q);
    free(q);
}

/* The covariances of the tiles that pv_estimate_point or pv_tile_finish
 * just closed (paired tiles), onto the points that carry them. */
static void take_excess(pvacc_job *job, pv_worker_state *state)
{
    for (uint32_t k = 0; k < state->excess_count && job->cov_excess; ++k)
        job->cov_excess[state->excess_index[k]] = state->excess_value[k];
    state->excess_count = 0;
}

/* Paired tiles: the points chunk[a .. end) (one normal) split at the
 * median of their widest coordinate until a part holds at most
 * PV_TILE_POINTS; each part, a tile, then starts with its point nearest its
 * centroid, its reference (tile_start 1; 2 for a part of one point, which
 * has no neighbour to share its extra samples with). */
#define PV_TILE_POINTS 16
/* Whether point i comes before point j along axis (ties by index: the same order everywhere). */
static int before_along(const double *positions, int axis, size_t i, size_t j)
{
    double x = positions[3 * i + axis], y = positions[3 * j + axis];
    return x != y ? x < y : i < j;
}

static void split_tiles(const pvacc_job *job, size_t *chunk, size_t a, size_t end, unsigned char *tile_start)
{
    const size_t n = end - a;
    if (n > PV_TILE_POINTS) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t k = a; k < end; ++k)
            for (int c = 0; c < 3; ++c) {
                lo[c] = fmin(lo[c], job->positions[3 * chunk[k] + c]);
                hi[c] = fmax(hi[c], job->positions[3 * chunk[k] + c]);
            }
        int axis = 0;
        for (int c = 1; c < 3; ++c)
            if (hi[c] - lo[c] > hi[axis] - lo[axis]) axis = c;
        for (size_t k = a + 1; k < end; ++k) /* insertion sort along the axis: a chunk is small */
            for (size_t m = k; m > a && before_along(job->positions, axis, chunk[m], chunk[m - 1]); --m) {
                size_t t = chunk[m];
                chunk[m] = chunk[m - 1], chunk[m - 1] = t;
            }
        split_tiles(job, chunk, a, a + n / 2, tile_start);
        split_tiles(job, chunk, a + n / 2, end, tile_start);
        return;
    }
    double centroid[3] = {0, 0, 0};
    for (size_t k = a; k < end; ++k)
        for (int c = 0; c < 3; ++c) centroid[c] += job->positions[3 * chunk[k] + c] / (double)n;
    size_t best = a;
    double best_d2 = INFINITY;
    for (size_t k = a; k < end; ++k) {
        double d2 = 0;
        for (int c = 0; c < 3; ++c) {
            double g = job->positions[3 * chunk[k] + c] - centroid[c];
            d2 += g * g;
        }
        if (d2 < best_d2) best_d2 = d2, best = k;
    }
    size_t ref = chunk[best];
    memmove(chunk + a + 1, chunk + a, (best - a) * sizeof *chunk);
    chunk[a] = ref;
    tile_start[a] = n > 1 ? 1 : 2; /* a point alone (no neighbour of its normal) is estimated as without tiles */
}

/* Whether point i may be paired: the caller lets it, and its cell's target
 * leaves room for the covariance. */
static int pairable(const pvacc_job *job, size_t i)
{
    return (!job->may_pair || job->may_pair[i]) && (!job->pair_rho_floor || job->pair_rho_floor[job->cells[i]] <= 1);
}

/* The chunk's points reordered tile by tile, each run of one normal (and of
 * points that may be paired) apart; the points that may not are alone. */
static void order_tiles(const pvacc_job *job, size_t *chunk, size_t n, unsigned char *tile_start)
{
    memset(tile_start, 0, n);
    for (size_t a = 0, end; a < n; a = end) {
        const int may = pairable(job, chunk[a]);
        for (end = a + 1; end < n && same_normal(job, chunk[a], chunk[end]) && pairable(job, chunk[end]) == may;
             ++end) {
        }
        if (may)
            split_tiles(job, chunk, a, end, tile_start);
        else
            memset(tile_start + a, 2, end - a);
    }
}

/* Adaptive tiles' room per cell (pair_rho_floor).  A cell's mean has variance
 * sum w^2 s^2 / W^2 from its points' own errors, s near their targets t, plus
 * what each tile's points share: (sum over the tile of w)^2 <= m sum w^2 over
 * its m <= PV_TILE_POINTS points, times the reference's variance over all its
 * samples, t^2 / (rho (1 + F)) where its run is sized by rho.  Within the
 * cell's target T (less a margin) that needs rho >= m / ((1 + F) slack),
 * slack = margin T^2 W^2 / sum w^2 t^2 - 1. */
#define PV_PAIR_CELL_MARGIN 0.8
static int pair_rho_floors(pvacc_job *job)
{
    double *total = calloc(job->cell_count ? job->cell_count : 1, sizeof(double));
    double *own = calloc(job->cell_count ? job->cell_count : 1, sizeof(double));
    job->pair_rho_floor = calloc(job->cell_count ? job->cell_count : 1, sizeof(double));
    if (!total || !own || !job->pair_rho_floor) {
        free(total), free(own);
        return 0;
    }
    for (size_t i = 0; i < job->count; ++i) {
        double w = job->weights[i], t = job->targets ? job->targets[i] : job->estimator.target_stderr;
        total[job->cells[i]] += w, own[job->cells[i]] += w * w * t * t;
    }
    for (uint32_t c = 0; c < job->cell_count; ++c) {
        double target = job->cell_targets[c];
        double slack = own[c] > 0 ? PV_PAIR_CELL_MARGIN * target * target * total[c] * total[c] / own[c] - 1 : 0;
        job->pair_rho_floor[c] = !(target > 0) ? 0 /* no target: no limit */
                                 : slack > 0 ? PV_TILE_POINTS / ((1.0 + job->estimator.pair_factor) * slack)
                                             : INFINITY;
    }
    free(total), free(own);
    return 1;
}

/* Before a run with paired tiles: the cells' room, and whether any point may pair. */
static int plan_pair_room(pvacc_job *job)
{
    free(job->pair_rho_floor);
    job->pair_rho_floor = NULL;
    if (job->estimator.pair_factor && job->cell_targets && job->estimator.target_stderr > 0 &&
        !pair_rho_floors(job))
        return 0;
    job->any_pairable = 0;
    for (size_t i = 0; i < job->count && !job->any_pairable; ++i) job->any_pairable = pairable(job, i);
    return 1;
}

/* The worker's row for a job with tallies (its arrays NULL without them, or
 * without memory for them: tally_add then adds to the shared row). */
static void tally_row_init(const pvacc_job *job, struct tally_row *row)
{
    memset(row, 0, sizeof *row);
    row->cell = UINT32_MAX;
    if (!job->tallies) return;
    row->sum = calloc(job->tally_bins, sizeof *row->sum);
    row->touched = malloc(sizeof *row->touched * job->tally_bins);
    row->listed = calloc(job->tally_bins, 1);
    if (!row->sum || !row->touched || !row->listed) {
        free(row->sum), free(row->touched), free(row->listed);
        row->sum = NULL, row->touched = NULL, row->listed = NULL;
    }
}

static void tally_row_free(pvacc_job *job, struct tally_row *row)
{
    if (row->sum) tally_row_flush(job, row);
    free(row->sum), free(row->touched), free(row->listed);
}

static void chunks_of_main_pass(pvacc_job *job, pv_worker_state *state, struct tally_row *row)
{
    const uint64_t chunk_size = !job->estimator.pair_factor        ? PV_CHUNK
                                : !(job->estimator.target_stderr > 0) ? PV_PAIRED_CHUNK
                                : job->any_pairable                 ? PV_PAIRED_ADAPTIVE_CHUNK
                                                                    : PV_CHUNK;
    for (;;) {
        uint64_t first = atomic_fetch_add(&job->next_point, chunk_size);
        if (first >= job->count || atomic_load(&job->cancel)) return;
        uint64_t last = first + chunk_size < job->count ? first + chunk_size : job->count;
        /* a chunk's points share open-sky classifications among themselves
         * only: which thread took which chunk before must change nothing */
        state->open_valid = 0;
        state->over_budget = 0;
        state->reuse_choice = PV_REUSE_UNDECIDED;
        state->neighbour_valid = 0; /* nor do they size each other's runs across chunks */
        state->pair_paired_sum = state->pair_own_sum = 0; /* nor paired tiles each other's */
        size_t chunk[PV_PAIRED_ADAPTIVE_CHUNK];
        unsigned char tile_start[PV_PAIRED_ADAPTIVE_CHUNK] = {0};
        for (uint64_t slot = first; slot < last; ++slot) chunk[slot - first] = job->order[slot];
        if (job->estimator.pair_factor) order_tiles(job, chunk, (size_t)(last - first), tile_start);
        for (uint64_t slot = first; slot < last; ++slot) {
            size_t i = chunk[slot - first];
            pv_point_plan plan = {i, 0, job->targets ? job->targets[i] : job->estimator.target_stderr, 0, 0,
                                  job->weights[i], job->cells[i], tile_start[slot - first],
                                  job->pair_rho_floor ? job->pair_rho_floor[job->cells[i]] : 0, 0};
            plan.next_shares_normal = slot + 1 < last && same_normal(job, i, chunk[slot + 1 - first]);
            if (pv_plan_tile_rules(&job->estimator, &plan))
                plan.ball_points = ball_points(job, chunk, (size_t)(slot - first), (size_t)(last - first),
                                               pv_ball_reach(&job->estimator, &plan));
            pv_point_estimate r;
            pv_footprint fp;
            if (!pv_estimate_point(&job->estimator, state, &plan, job->positions + 3 * i, job->normals + 3 * i,
                                   job->sizes[i], footprint_of(job, i, &fp), &job->cancel, &r))
                return;
            job->open[i] = r.open;
            job->acc[i] = r.acc;
            job->acc_stderr[i] = r.acc_stderr;
            job->samples[i] = r.samples;
            if (job->pool) {
                struct pool_parts *q = job->pool;
                q->variance[i] = r.batch_variance, q->rare_add[i] = r.rare_add, q->rare_floor[i] = r.rare_floor;
                q->batches[i] = r.batches, q->samples[i] = r.batch_samples;
                q->sizer[i] = r.sizer == UINT64_MAX ? SIZE_MAX : (size_t)r.sizer;
            }
            if (job->tallies) commit_tallies(job, state, row, i, r.tally_scale), commit_exact_suns(job, state, row);
            take_excess(job, state);
        }
        pv_tile_finish(state); /* a tile ends with its chunk: chunks pair only among themselves */
        take_excess(job, state);
        if (job->tallies) { /* and so do the exact suns' gathered tallies */
            pv_exact_suns_flush(&job->estimator, state);
            commit_exact_suns(job, state, row);
        }
        atomic_fetch_add_explicit(&job->points_done, last - first, memory_order_relaxed);
    }
}


static void main_pass(pvacc_job *job, pv_worker_state *state)
{
    struct tally_row row;
    tally_row_init(job, &row);
    chunks_of_main_pass(job, state, &row);
    tally_row_free(job, &row); /* its sums reach the shared rows before the passes after read them */
}

/* Between the passes, on one thread: the main pass's error bars pooled
 * with their neighbours' (each one's batch part; its rare-event terms kept). */
static void pool_stderr(pvacc_job *job)
{
    struct pool_parts *q = job->pool;
    double *pooled = malloc(sizeof *pooled * (job->count ? job->count : 1));
    pv_pool_input in = {job->count, job->positions, job->normals, job->cells, q->variance, q->batches, q->samples,
                        q->sizer, PV_POOL_RADIUS_SPACINGS * job->pool_spacing};
    if (!pooled || !pv_pool_variances(&in, pooled, &job->pool_summary)) {
        free(pooled);
        job->refine_failed = 1; /* reported as out of memory */
        atomic_store(&job->cancel, 1);
        return;
    }
    for (size_t i = 0; i < job->count; ++i) {
        if (pooled[i] == q->variance[i]) continue; /* its own: the estimator's error bar as it was */
        double se = pv_stderr_from_parts(pooled[i], q->rare_add[i], q->rare_floor[i]);
        job->acc_stderr[i] = se;
    }
    free(pooled);
    pool_arrays_free(q);
}

/* Each cell's refinement multiplier: extreme_refinement, or under a budget
 * b the largest k <= extreme_refinement (at least 1) at which both passes,
 * k x the main-pass samples of the cell's candidates and of its two winners
 * (counted as its two largest candidates), cost at most b x the cell's main
 * pass.  Small cells, whose candidates are a large share of their points,
 * trade their extremes' precision (sigma / sqrt(k), reported) for time. */
static void cell_multipliers(pvacc_job *job)
{
    const uint32_t k_max = job->settings.extreme_refinement; /* cells without candidates keep 0 */
    for (size_t k = 0; k < job->refine_count; ++k) job->cell_refinement[job->cells[job->refine[k]]] = k_max;
    if (!(job->extreme_budget > 0)) return;
    double *main = calloc(job->cell_count, sizeof(double)), *refined = calloc(job->cell_count, sizeof(double));
    double *largest = calloc(2 * (size_t)job->cell_count, sizeof(double));
    if (!main || !refined || !largest) {
        free(main), free(refined), free(largest);
        job->refine_failed = 1; /* reported as out of memory, like the other steps between the passes */
        atomic_store(&job->cancel, 1);
        return;
    }
    for (size_t i = 0; i < job->count; ++i) main[job->cells[i]] += job->samples[i];
    for (size_t k = 0; k < job->refine_count; ++k) {
        size_t i = job->refine[k];
        uint32_t c = job->cells[i];
        double n = job->samples[i], *top = largest + 2 * (size_t)c;
        refined[c] += n;
        if (n > top[0]) top[1] = top[0], top[0] = n;
        else if (n > top[1]) top[1] = n;
    }
    for (uint32_t c = 0; c < job->cell_count; ++c) {
        double per_k = refined[c] + largest[2 * (size_t)c] + largest[2 * (size_t)c + 1];
        if (!(per_k > 0)) continue;
        double k = floor(job->extreme_budget * main[c] / per_k);
        job->cell_refinement[c] = k >= k_max ? k_max : k >= 1 ? (uint32_t)k : 1;
    }
    free(main), free(refined), free(largest);
}

/* Between the passes, on one thread: the candidates for the extremes. */
static void select_candidates(pvacc_job *job)
{
    if (job->pool && !atomic_load(&job->cancel)) pool_stderr(job);
    job->refine_count = 0;
    for (uint32_t c = 0; c < job->cell_count; ++c) job->cell_refinement[c] = 0; /* 0: no candidate */
    /* a cell's extremes come from its candidates only (the main pass's
     * noisy values would win the contest otherwise) */
    if (!job->settings.extreme_refinement || atomic_load(&job->cancel) || !job->count) return;
    size_t n = pv_extreme_candidates(job->count, job->acc, job->acc_stderr, job->cells, job->cell_count,
                                     PV_EXTREME_Z, PV_EXTREME_CANDIDATES, job->refine, job->refine_ends);
    if (n == SIZE_MAX) {
        job->refine_failed = 1;
        atomic_store(&job->cancel, 1);
        return;
    }
    /* In the job's order, so that a chunk of candidates holds neighbours of
     * one normal, which share their classification (refine_pass). */
    unsigned char *chosen = calloc(job->count, 1);
    if (!chosen) {
        job->refine_failed = 1;
        atomic_store(&job->cancel, 1);
        return;
    }
    for (size_t k = 0; k < n; ++k) chosen[job->refine[k]] = job->refine_ends[k]; /* never 0 */
    n = 0;
    for (size_t slot = 0; slot < job->count; ++slot) {
        size_t i = job->order[slot];
        if (chosen[i]) job->refine_ends[n] = chosen[i], job->refine[n++] = i;
    }
    free(chosen);
    job->refine_count = n;
    cell_multipliers(job);
}

/* Candidates (stream 1) or winners (stream 2) estimated afresh with
 * extreme_refinement times their main-pass samples.  Like the main pass, in
 * chunks whose points share open-sky classifications among themselves only
 * (candidates cluster where a cell's extreme is): which thread took which
 * chunk changes nothing. */
static void refine_pass(pvacc_job *job, pv_worker_state *state, uint64_t stream)
{
    atomic_uint_fast64_t *next = stream == 1 ? &job->next_refine : &job->next_winner;
    const size_t *list = stream == 1 ? job->refine : job->winners;
    const size_t count = stream == 1 ? job->refine_count : job->winner_count;
    double *acc = stream == 1 ? job->extreme_acc : job->winner_acc;
    double *stderr_out = stream == 1 ? job->extreme_stderr : job->winner_stderr;
    for (;;) {
        uint64_t first = atomic_fetch_add(next, PV_CHUNK);
        if (first >= count || atomic_load(&job->cancel)) return;
        uint64_t last = first + PV_CHUNK < count ? first + PV_CHUNK : count;
        state->open_valid = 0;
        state->over_budget = 0;
        state->reuse_choice = PV_REUSE_UNDECIDED;
        for (uint64_t k = first; k < last; ++k) {
            size_t i = list[k];
            uint64_t samples = (uint64_t)job->samples[i] * job->cell_refinement[job->cells[i]];
            if (samples > (1ull << 20)) samples = 1ull << 20;
            pv_point_plan plan = {i, stream, 0, samples, 0, 0, 0, 0, 0, 0}; /* fixed samples, sized by nothing */
            plan.next_shares_normal = k + 1 < last && same_normal(job, i, list[k + 1]);
            pv_point_estimate r;
            pv_footprint fp;
            if (!pv_estimate_point(&job->estimator, state, &plan, job->positions + 3 * i, job->normals + 3 * i,
                                   job->sizes[i], footprint_of(job, i, &fp), &job->cancel, &r))
                return;
            acc[k] = r.acc;
            stderr_out[k] = r.acc_stderr; /* a winner's: what its choice may cost is added after (add_shortfalls) */
        }
    }
}

/* The candidates' keys (what the winners were chosen by) and the keys'
 * errors, grouped by cell in the list's (the job's) order, for shortfall_pass. */
static void group_candidates(pvacc_job *job)
{
    size_t *first = job->group_first;
    memset(first, 0, sizeof(size_t) * ((size_t)job->cell_count + 1));
    for (size_t k = 0; k < job->refine_count; ++k) first[job->cells[job->refine[k]] + 1]++;
    for (uint32_t c = 0; c < job->cell_count; ++c) first[c + 1] += first[c];
    for (size_t k = 0; k < job->refine_count; ++k) {
        size_t i = job->refine[k], slot = first[job->cells[i]]++;
        job->group_keys[slot] = job->extreme_acc[k];
        job->group_sigmas[slot] = job->extreme_stderr[k];
        job->group_ends[slot] = job->refine_ends[k];
    }
    for (uint32_t c = job->cell_count; c > 0; --c) first[c] = first[c - 1]; /* back to each cell's start */
    first[0] = 0;
}

/* Per cell, the bootstrap estimate of how far each chosen candidate's truth
 * can fall short of the extreme (pv_selection_shortfall), over the
 * candidates for that extreme; cells shared out among the workers (each is
 * keyed by its cell: the same on any thread count). */
#define PV_SHORTFALL_DRAWS 256
#define PV_SHORTFALL_CHUNK 16
static void shortfall_pass(pvacc_job *job)
{
    double keys[PV_EXTREME_CANDIDATES], sigmas[PV_EXTREME_CANDIDATES], scratch[PV_EXTREME_CANDIDATES];
    if (!job->refine_count) return;
    for (;;) {
        uint64_t first = atomic_fetch_add(&job->next_shortfall, PV_SHORTFALL_CHUNK);
        if (first >= job->cell_count || atomic_load(&job->cancel)) return;
        uint64_t last = first + PV_SHORTFALL_CHUNK < job->cell_count ? first + PV_SHORTFALL_CHUNK : job->cell_count;
        for (uint32_t c = (uint32_t)first; c < last; ++c)
            for (int end = 0; end < 2; ++end) {
                const unsigned char bit = end ? PV_EXTREME_HIGH : PV_EXTREME_LOW;
                size_t m = 0;
                for (size_t slot = job->group_first[c]; slot < job->group_first[c + 1]; ++slot)
                    if (job->group_ends[slot] & bit && m < PV_EXTREME_CANDIDATES)
                        keys[m] = job->group_keys[slot], sigmas[m++] = job->group_sigmas[slot];
                job->cell_shortfall[2 * (size_t)c + end] = pv_selection_shortfall(
                    keys, sigmas, m, !end, PV_SHORTFALL_DRAWS, pv_hash3(job->settings.seed, c, 0x10c + end), scratch);
            }
    }
}

/* After the passes, on one thread: each winner's error bar carries what
 * choosing it may have cost, for the extreme it ends up reporting (the cell
 * statistics take the lower fresh value for the minimum; where the two swap,
 * in a nearly uniform cell, or one point is both, each carries the larger). */
static void add_shortfalls(pvacc_job *job)
{
    const size_t none = SIZE_MAX, *low = job->winners + 2 * (size_t)job->cell_count, *high = low + job->cell_count;
    if (!job->winner_count) return;
    for (uint32_t c = 0; c < job->cell_count; ++c) {
        const double low_short = job->cell_shortfall[2 * (size_t)c];
        const double high_short = job->cell_shortfall[2 * (size_t)c + 1];
        if (low[c] == none || high[c] == none) continue;
        size_t a = low[c], b = high[c]; /* slots in the winners' list */
        if (a != b && job->winner_acc[a] <= job->winner_acc[b]) {
            job->winner_stderr[a] = hypot(job->winner_stderr[a], low_short);
            job->winner_stderr[b] = hypot(job->winner_stderr[b], high_short);
        } else {
            const double larger = fmax(low_short, high_short);
            job->winner_stderr[a] = hypot(job->winner_stderr[a], larger);
            if (a != b) job->winner_stderr[b] = hypot(job->winner_stderr[b], larger);
        }
    }
}

/* Between the second and third pass, on one thread: per cell, the candidate
 * with the lowest and the one with the highest key. */
static void select_winners(pvacc_job *job)
{
    job->winner_count = 0;
    if (!job->refine_count || atomic_load(&job->cancel)) return;
    const size_t none = SIZE_MAX;
    size_t *low = job->winners + 2 * (size_t)job->cell_count, *high = low + job->cell_count; /* candidates */
    for (uint32_t c = 0; c < job->cell_count; ++c) low[c] = high[c] = none;
    /* Chosen by the fresh estimate and the main pass's combined (inverse-
     * variance weights), in place with the combination's error: the main
     * pass's value, biased by the choice of the candidates, only helps to
     * choose; the winner's value is estimated afresh. */
    double *key = job->extreme_acc, *key_stderr = job->extreme_stderr;
    for (size_t k = 0; k < job->refine_count; ++k) {
        size_t i = job->refine[k];
        double fresh = key_stderr[k], main = job->acc_stderr[i];
        if (fresh > 0 && main > 0) {
            double wf = 1 / (fresh * fresh), wm = 1 / (main * main);
            key[k] = (wf * key[k] + wm * job->acc[i]) / (wf + wm);
            key_stderr[k] = 1 / sqrt(wf + wm);
        } else if (main == 0 && !(fresh == 0)) {
            key[k] = job->acc[i], key_stderr[k] = 0; /* the main pass solved it exactly */
        } else {
            key_stderr[k] = 0; /* the fresh estimate solved it exactly (or neither is known: NaN keys) */
        }
    }
    for (size_t k = 0; k < job->refine_count; ++k) {
        uint32_t c = job->cells[job->refine[k]];
        if (low[c] == none || key[k] < key[low[c]]) low[c] = k;
        if (high[c] == none || key[k] > key[high[c]]) high[c] = k;
    }
    group_candidates(job);
    size_t n = 0; /* the winners listed; low and high become their slots in the list */
    for (uint32_t c = 0; c < job->cell_count; ++c) {
        if (low[c] == none) continue; /* then high[c] is none too */
        const size_t lowest = low[c], highest = high[c];
        job->winners[n] = job->refine[lowest], low[c] = n++;
        if (highest != lowest) job->winners[n] = job->refine[highest], high[c] = n++;
        else high[c] = low[c];
    }
    job->winner_count = n;
}

/* After the passes: the cell results, each cell's extremes from its winners'
 * fresh estimates (listed by cell, then point, as pv_cell_statistics reads them). */
static int cell_statistics(pvacc_job *job)
{
    const size_t none = SIZE_MAX, *low = job->winners + 2 * (size_t)job->cell_count, *high = low + job->cell_count;
    const size_t n = job->winner_count;
    size_t *points = malloc(sizeof *points * (n ? n : 1));
    double *acc = malloc(sizeof *acc * (n ? n : 1)), *error = malloc(sizeof *error * (n ? n : 1));
    int ok = points && acc && error;
    if (ok) {
        size_t m = 0;
        for (uint32_t c = 0; n && c < job->cell_count; ++c) {
            if (low[c] == none) continue;
            size_t slots[2] = {low[c], high[c]};
            if (job->winners[slots[1]] < job->winners[slots[0]]) slots[0] = high[c], slots[1] = low[c];
            for (int e = 0; e < (slots[0] == slots[1] ? 1 : 2); ++e)
                points[m] = job->winners[slots[e]], acc[m] = job->winner_acc[slots[e]],
                error[m++] = job->winner_stderr[slots[e]];
        }
        const pv_point_values extremes = {m, points, acc, error};
        ok = pv_cell_statistics(job->count, job->acc, job->acc_stderr, NULL, NULL, job->weights, job->cells,
                                job->cell_count, &extremes, job->open, job->estimator.max_batches < 2,
                                job->cov_excess, job->cell_results);
    }
    free(points), free(acc), free(error);
    return ok;
}

static void *worker(void *argument)
{
    pvacc_job *job = argument;
    pthread_mutex_lock(&job->start_lock);
    while (job->start_word == 0) pthread_cond_wait(&job->start_signal, &job->start_lock);
    int go = job->start_word == 1;
    pthread_mutex_unlock(&job->start_lock);
    if (!go) return NULL;
    pv_worker_state state;
    memset(&state, 0, sizeof state);
    main_pass(job, &state);
    /* every worker reaches both barriers, cancelled or not */
    if (pthread_barrier_wait(&job->barrier) == PTHREAD_BARRIER_SERIAL_THREAD) select_candidates(job);
    pthread_barrier_wait(&job->barrier);
    refine_pass(job, &state, 1);
    if (pthread_barrier_wait(&job->barrier) == PTHREAD_BARRIER_SERIAL_THREAD) select_winners(job);
    pthread_barrier_wait(&job->barrier);
    refine_pass(job, &state, 2);
    shortfall_pass(job); /* needs the choice only, not the winners' estimates */
    if (state.out_of_memory) {
        atomic_store(&job->out_of_memory, 1);
        atomic_store(&job->cancel, 1);
    }
    pv_worker_state_free(&state);
    pthread_mutex_lock(&job->stats_lock);
    job->stats.hemisphere_samples += state.samples;
    job->stats.sky_rays += state.sky_rays;
    job->stats.ground_rays += state.ground_rays;
    job->stats.sun_rays += state.sun_rays;
    job->stats.skipped_samples += state.skipped + state.open_samples;
    pthread_mutex_unlock(&job->stats_lock);
    return NULL;
}

static uint32_t default_threads(void)
{
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    if (cores > (long)PVACC_MAX_THREADS) cores = PVACC_MAX_THREADS;
    return cores > 0 ? (uint32_t)cores : 1;
}

pvacc_status pvacc_job_start(pvacc_job *job)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "job: already running");
    if (job->pool && !job->pool->variance) { /* a run before pooled and freed them */
        if (!pool_arrays_alloc(job->pool, job->count)) {
            pool_arrays_free(job->pool);
            return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory for the pooling's %zu points",
                           job->count);
        }
    }
    free(job->cov_excess);
    job->cov_excess = NULL;
    if (job->estimator.pair_factor &&
        (!(job->cov_excess = calloc(job->count ? job->count : 1, sizeof(double))) || !plan_pair_room(job)))
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory for the paired tiles' %zu points",
                       job->count);
    memset(&job->stats, 0, sizeof job->stats);
    atomic_store(&job->cancel, 0);
    atomic_store(&job->next_point, 0);
    atomic_store(&job->points_done, 0);
    atomic_store(&job->next_refine, 0);
    atomic_store(&job->next_winner, 0);
    atomic_store(&job->next_shortfall, 0);
    atomic_store(&job->out_of_memory, 0);
    if (job->tallies)
        for (size_t k = 0; k < (size_t)job->cell_count * job->tally_bins; ++k) atomic_store(&job->tallies[k], 0);
    job->refine_failed = 0;
    job->pool_summary = (pv_pool_summary){0, 0, INFINITY};
    job->thread_count = job->settings.threads ? job->settings.threads : default_threads();
    free(job->threads);
    job->threads = calloc(job->thread_count, sizeof(pthread_t));
    if (!job->threads) return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory for threads");
    clock_gettime(CLOCK_MONOTONIC, &job->started);
    /* Start every worker or none: the workers meet at barriers, so each one
     * first waits for the word that all of them exist. */
    if (pthread_barrier_init(&job->barrier, NULL, job->thread_count) != 0)
        return pv_fail(job->context, PVACC_ERROR_THREAD, "job: could not create a barrier");
    job->start_word = 0;
    uint32_t started = 0;
    while (started < job->thread_count && pthread_create(&job->threads[started], NULL, worker, job) == 0) started++;
    pthread_mutex_lock(&job->start_lock);
    job->start_word = started == job->thread_count ? 1 : 2;
    pthread_cond_broadcast(&job->start_signal);
    pthread_mutex_unlock(&job->start_lock);
    if (started < job->thread_count) {
        for (uint32_t t = 0; t < started; ++t) pthread_join(job->threads[t], NULL);
        pthread_barrier_destroy(&job->barrier);
        return pv_fail(job->context, PVACC_ERROR_THREAD, "job: could only start %u of %u worker threads", started,
                       job->thread_count);
    }
    job->threads_started = started;
    job->state = JOB_RUNNING;
    return PVACC_OK;
}

pvacc_status pvacc_job_wait(pvacc_job *job)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state != JOB_RUNNING)
        return job->state == JOB_DONE        ? PVACC_OK
               : job->state == JOB_CANCELLED ? PVACC_ERROR_CANCELLED
                                             : pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "job: not started");
    for (uint32_t t = 0; t < job->threads_started; ++t) pthread_join(job->threads[t], NULL);
    job->threads_started = 0;
    pthread_barrier_destroy(&job->barrier);
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    job->stats.seconds = (now.tv_sec - job->started.tv_sec) + 1e-9 * (now.tv_nsec - job->started.tv_nsec);
    job->stats.points = job->count;
    job->stats.sampler = job->estimator.sampler;
    if (atomic_load(&job->out_of_memory)) {
        job->state = JOB_CANCELLED;
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory for a worker's buffers");
    }
    if (job->refine_failed) { /* before cancel, which it sets to stop the workers */
        job->state = JOB_CANCELLED;
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY,
                       "job: out of memory pooling the error bars or selecting the extremes");
    }
    if (atomic_load(&job->cancel)) {
        job->state = JOB_CANCELLED;
        return pv_fail(job->context, PVACC_ERROR_CANCELLED, "job: cancelled after %llu of %zu points",
                       (unsigned long long)atomic_load(&job->points_done), job->count);
    }
    add_shortfalls(job);
    if (!cell_statistics(job)) {
        job->state = JOB_CANCELLED;
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "job: out of memory for cell statistics");
    }
    job->state = JOB_DONE;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_point_targets(pvacc_job *job, const double *target_stderr)
{
    if (!job || !target_stderr) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "point targets: job running");
    if (!(job->estimator.target_stderr > 0))
        return pv_fail(job->context, PVACC_ERROR_INVALID_STATE,
                       "point targets: the job is not adaptive (settings.target_stderr is 0)");
    for (size_t i = 0; i < job->count; ++i)
        if (!(target_stderr[i] > 0) || !isfinite(target_stderr[i]))
            return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT,
                           "point %zu: target standard error %g must be > 0 and finite", i, target_stderr[i]);
    double *copy = malloc(sizeof(double) * (job->count ? job->count : 1));
    if (!copy) return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "point targets: out of memory");
    memcpy(copy, target_stderr, sizeof(double) * job->count);
    free(job->targets);
    job->targets = copy;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_cell_targets(pvacc_job *job, const double *cell_target_stderr)
{
    if (!job || !cell_target_stderr) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "cell targets: job running");
    for (uint32_t c = 0; c < job->cell_count; ++c)
        if (!(cell_target_stderr[c] >= 0) || !isfinite(cell_target_stderr[c]))
            return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT,
                           "cell %u: target standard error %g must be >= 0 and finite", c, cell_target_stderr[c]);
    double *copy = malloc(sizeof(double) * (job->cell_count ? job->cell_count : 1));
    if (!copy) return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "cell targets: out of memory");
    memcpy(copy, cell_target_stderr, sizeof(double) * job->cell_count);
    free(job->cell_targets);
    job->cell_targets = copy;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_point_pairing(pvacc_job *job, const uint8_t *may_pair)
{
    if (!job || !may_pair) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "point pairing: job running");
    unsigned char *copy = malloc(job->count ? job->count : 1);
    if (!copy) return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "point pairing: out of memory");
    for (size_t i = 0; i < job->count; ++i) copy[i] = may_pair[i] != 0;
    free(job->may_pair);
    job->may_pair = copy;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_point_footprints(pvacc_job *job, const uint64_t *first_triangle, const double *triangles)
{
    if (!job || !first_triangle || (!triangles && first_triangle[job->count] > 0)) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = job->context;
    if (job->state == JOB_RUNNING) return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "point footprints: job running");
    if (first_triangle[0] != 0)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point footprints: first_triangle[0] must be 0 (got %llu)",
                       (unsigned long long)first_triangle[0]);
    for (size_t i = 0; i < job->count; ++i)
        if (first_triangle[i + 1] <= first_triangle[i] || first_triangle[i + 1] - first_triangle[i] > UINT32_MAX)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "point %zu: its footprint has no triangle", i);
    uint64_t total = first_triangle[job->count];
    if (total > PVACC_MAX_FOOTPRINT_TRIANGLES || total > SIZE_MAX / (9 * sizeof(double)))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                       "point footprints: %llu triangles is more than %llu (PVACC_MAX_FOOTPRINT_TRIANGLES)",
                       (unsigned long long)total, (unsigned long long)PVACC_MAX_FOOTPRINT_TRIANGLES);
    for (uint64_t k = 0; k < 9 * total; ++k)
        if (!(fabs(triangles[k]) <= PVACC_MAX_COORDINATE))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                           "point footprints: triangle %llu is not finite or beyond %g (PVACC_MAX_COORDINATE)",
                           (unsigned long long)(k / 9), PVACC_MAX_COORDINATE);
    uint64_t *first = malloc(sizeof *first * (job->count + 1));
    double *relative = malloc(sizeof *relative * 9 * (total ? total : 1));
    double *cumulative = malloc(sizeof *cumulative * (total ? total : 1));
    if (!first || !relative || !cumulative) {
        free(first), free(relative), free(cumulative);
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "point footprints: out of memory");
    }
    memcpy(first, first_triangle, sizeof *first * (job->count + 1));
    const double *c = job->estimator.center;
    for (uint64_t k = 0; k < 3 * total; ++k)
        for (int m = 0; m < 3; ++m) relative[3 * k + m] = triangles[3 * k + m] - c[m];
    for (size_t i = 0; i < job->count; ++i) {
        double running = 0;
        for (uint64_t k = first[i]; k < first[i + 1]; ++k) {
            const double *a = triangles + 9 * k, *b = a + 3, *d = a + 6;
            double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            double x = e1[1] * e2[2] - e1[2] * e2[1], y = e1[2] * e2[0] - e1[0] * e2[2];
            double z = e1[0] * e2[1] - e1[1] * e2[0];
            running += 0.5 * sqrt(x * x + y * y + z * z);
            cumulative[k] = running;
        }
        for (uint64_t k = first[i]; k < first[i + 1]; ++k) /* no area at all: every triangle alike */
            cumulative[k] = running > 0 ? cumulative[k] / running : (double)(k - first[i] + 1) / (first[i + 1] - first[i]);
        cumulative[first[i + 1] - 1] = 1;
    }
    free(job->footprint_first), free(job->footprint_triangles), free(job->footprint_cumulative);
    job->footprint_first = first;
    job->footprint_triangles = relative;
    job->footprint_cumulative = cumulative;
    return PVACC_OK;
}

pvacc_status pvacc_job_run(pvacc_job *job)
{
    pvacc_status status = pvacc_job_start(job);
    return status != PVACC_OK ? status : pvacc_job_wait(job);
}

void pvacc_job_cancel(pvacc_job *job)
{
    if (job) atomic_store(&job->cancel, 1);
}

void pvacc_job_progress(const pvacc_job *job, uint64_t *out_points_done, uint64_t *out_points_total)
{
    if (!job) return;
    if (out_points_done) *out_points_done = atomic_load((atomic_uint_fast64_t *)&job->points_done);
    if (out_points_total) *out_points_total = job->count;
}

static pvacc_status require_done(const pvacc_job *job, const char *what)
{
    if (job->state == JOB_DONE) return PVACC_OK;
    if (job->state == JOB_CANCELLED)
        return pv_fail(job->context, PVACC_ERROR_CANCELLED, "%s: the job was cancelled; there are no results", what);
    return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "%s: the job has not finished", what);
}

pvacc_status pvacc_job_get_point_results(const pvacc_job *job, double *acc, double *acc_stderr, double *sf,
                                         double *sf_stderr, uint32_t *samples)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "point results");
    if (status != PVACC_OK) return status;
    size_t n = job->count;
    if (acc) memcpy(acc, job->acc, sizeof(double) * n);
    if (acc_stderr) memcpy(acc_stderr, job->acc_stderr, sizeof(double) * n);
    if (sf)
        for (size_t i = 0; i < n; ++i) sf[i] = pv_point_sf(job->acc, job->open, i);
    if (sf_stderr)
        for (size_t i = 0; i < n; ++i) sf_stderr[i] = pv_point_sf_stderr(job->acc_stderr, job->open, i);
    if (samples) memcpy(samples, job->samples, sizeof(uint32_t) * n);
    return PVACC_OK;
}

pvacc_status pvacc_job_get_point_open_accessibility(const pvacc_job *job, double *open)
{
    if (!job || !open) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "point open accessibility");
    if (status != PVACC_OK) return status;
    memcpy(open, job->open, sizeof(double) * job->count);
    return PVACC_OK;
}

pvacc_status pvacc_job_get_cell_results(const pvacc_job *job, pvacc_cell_result *out_cells)
{
    if (!job || !out_cells) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "cell results");
    if (status != PVACC_OK) return status;
    memcpy(out_cells, job->cell_results, sizeof(pvacc_cell_result) * job->cell_count);
    return PVACC_OK;
}

pvacc_status pvacc_job_get_stats(const pvacc_job *job, pvacc_job_stats *out_stats)
{
    if (!job || !out_stats) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "job stats");
    if (status != PVACC_OK) return status;
    *out_stats = job->stats;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_stderr_pooling(pvacc_job *job, int enabled)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "stderr pooling: job running");
    pool_free(job->pool);
    job->pool = NULL;
    if (!enabled) return PVACC_OK;
    struct pool_parts *q = calloc(1, sizeof *q);
    if (!q || !pool_arrays_alloc(q, job->count)) {
        pool_free(q);
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "stderr pooling: out of memory for %zu points",
                       job->count);
    }
    job->pool = q;
    job->pool_summary = (pv_pool_summary){0, 0, INFINITY}; /* until a run pools */
    return PVACC_OK;
}

pvacc_status pvacc_job_get_stderr_pooling(const pvacc_job *job, uint64_t *out_pooled, uint64_t *out_kept_own,
                                          double *out_prior_dof)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "stderr pooling");
    if (status != PVACC_OK) return status;
    if (out_pooled) *out_pooled = job->pool ? job->pool_summary.pooled : 0;
    if (out_kept_own) *out_kept_own = job->pool ? job->pool_summary.kept_own : 0;
    if (out_prior_dof) *out_prior_dof = job->pool ? job->pool_summary.prior_dof : 0;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_batches(pvacc_job *job, uint32_t batches)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "batches: job running");
    if (batches < PVACC_MIN_BATCHES || batches > PV_MIN_BATCHES)
        return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT, "batches: %u is not in %u..%u", batches,
                       PVACC_MIN_BATCHES, PV_MIN_BATCHES);
    plan_batches(&job->estimator, &job->settings, batches);
    return PVACC_OK;
}

pvacc_status pvacc_job_set_paired_tiles(pvacc_job *job, uint32_t reference_factor)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "paired tiles: job running");
    if (reference_factor > PVACC_MAX_PAIR_FACTOR)
        return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT, "paired tiles: reference factor %u is not in 0..%u",
                       reference_factor, PVACC_MAX_PAIR_FACTOR);
    job->estimator.pair_factor = reference_factor;
    return PVACC_OK;
}

pvacc_status pvacc_job_get_batches(const pvacc_job *job, uint32_t *out_batches)
{
    if (!job || !out_batches) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_batches = job->estimator.batches;
    return PVACC_OK;
}

pvacc_status pvacc_job_set_extreme_budget(pvacc_job *job, double budget)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING)
        return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "extreme budget: job running");
    if (!(budget >= 0) || !isfinite(budget))
        return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT,
                       "extreme budget: need a finite value >= 0 (0 = none), got %g", budget);
    job->extreme_budget = budget;
    return PVACC_OK;
}

pvacc_status pvacc_job_get_cell_extreme_refinement(const pvacc_job *job, uint32_t *out_multipliers)
{
    if (!job || !out_multipliers) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "cell extreme refinement");
    if (status != PVACC_OK) return status;
    memcpy(out_multipliers, job->cell_refinement, sizeof(uint32_t) * job->cell_count); /* 0: no candidates */
    return PVACC_OK;
}

void pvacc_job_destroy(pvacc_job *job)
{
    if (!job) return;
    if (job->state == JOB_RUNNING) {
        pvacc_job_cancel(job);
        pvacc_job_wait(job);
    }
    free(job->positions), free(job->normals), free(job->weights), free(job->sizes), free(job->cells), free(job->targets);
    free(job->order), free(job->footprint_first), free(job->footprint_triangles), free(job->footprint_cumulative);
    free(job->open_grid);
    free(job->open);
    free(job->acc), free(job->acc_stderr), free(job->samples), free(job->cov_excess);
    free(job->cell_targets), free(job->pair_rho_floor), free(job->may_pair);
    free(job->cell_results), free(job->threads), free(job->refine), free(job->extreme_acc), free(job->extreme_stderr);
    free(job->winners), free(job->winner_acc), free(job->winner_stderr), free(job->cell_refinement);
    free(job->refine_ends), free(job->group_first), free(job->group_keys), free(job->group_sigmas);
    free(job->group_ends), free(job->cell_shortfall);
    free((void *)job->tallies), free(job->tally_cell_weight);
    free(job->cell_sun_mean), free(job->cell_sun_stderr);
    pool_free(job->pool);
    pthread_mutex_destroy(&job->stats_lock);
    pthread_mutex_destroy(&job->start_lock);
    pthread_cond_destroy(&job->start_signal);
    free(job);
}

pvacc_status pvacc_job_enable_cell_tallies(pvacc_job *job)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (job->state == JOB_RUNNING) return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "cell tallies: job running");
    pvacc_weather_sky_info info;
    if (pvacc_sky_get_weather_info(job->estimator.sky, &info) != PVACC_OK)
        return pv_fail(job->context, PVACC_ERROR_INVALID_ARGUMENT,
                       "cell tallies: only a weather sky (pvacc_sky_create_weather) has tally bins");
    if (job->tallies) return PVACC_OK;
    size_t n = (size_t)job->cell_count * info.bin_count;
    if (n / info.bin_count != job->cell_count || n > SIZE_MAX / sizeof(int64_t))
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "cell tallies: %u cells x %u bins is too many",
                       job->cell_count, info.bin_count);
    job->tallies = calloc(n, sizeof(int64_t));
    job->tally_cell_weight = calloc(job->cell_count, sizeof(double));
    if (!job->tallies || !job->tally_cell_weight) {
        free((void *)job->tallies), free(job->tally_cell_weight);
    free(job->cell_sun_mean), free(job->cell_sun_stderr);
        job->tallies = NULL, job->tally_cell_weight = NULL;
        return pv_fail(job->context, PVACC_ERROR_OUT_OF_MEMORY, "cell tallies: out of memory for %u cells x %u bins",
                       job->cell_count, info.bin_count);
    }
    for (size_t i = 0; i < job->count; ++i) job->tally_cell_weight[job->cells[i]] += job->weights[i];
    job->tally_bins = info.bin_count;
    job->estimator.tally = 1;
    job->estimator.patch_count = info.patch_count;
    return PVACC_OK;
}

pvacc_status pvacc_job_get_cell_tallies(const pvacc_job *job, double *out_tallies)
{
    if (!job || !out_tallies) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!job->tallies)
        return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "cell tallies: not enabled before the run");
    pvacc_status status = require_done(job, "cell tallies");
    if (status != PVACC_OK) return status;
    for (size_t k = 0; k < (size_t)job->cell_count * job->tally_bins; ++k)
        out_tallies[k] = (double)atomic_load(&job->tallies[k]) / PV_TALLY_ONE;
    return PVACC_OK;
}

/* ------------------------------------------------- the per-hour sun pass */

typedef struct cell_sun_pass {
    pvacc_job *job;
    pv_point_source source;
    pv_cell_points *cells;
    uint32_t sun_count;
    atomic_uint_fast64_t next;
} cell_sun_pass;

static void *cell_sun_worker(void *argument)
{
    cell_sun_pass *pass = argument;
    pvacc_job *job = pass->job;
    const uint64_t pairs = (uint64_t)job->cell_count * pass->sun_count;
    const uint64_t seed = pv_mix64(job->settings.seed ^ 0xce115011ull);
    for (;;) {
        uint64_t first = atomic_fetch_add(&pass->next, 64);
        if (first >= pairs || atomic_load(&job->cancel)) return NULL;
        uint64_t last = first + 64 < pairs ? first + 64 : pairs;
        for (uint64_t k = first; k < last && !atomic_load_explicit(&job->cancel, memory_order_relaxed); ++k) {
            uint32_t c = (uint32_t)(k / pass->sun_count), sun = (uint32_t)(k % pass->sun_count);
            pv_estimate_cell_sun(&job->estimator, &pass->source, &pass->cells[c], sun, job->cell_sun_rays,
                                 pv_hash3(seed, c, 0x5eedull), &job->cell_sun_mean[k], &job->cell_sun_stderr[k]);
        }
    }
}

pvacc_status pvacc_job_run_cell_suns(pvacc_job *job, uint32_t rays_per_cell_and_sun)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = require_done(job, "cell suns");
    if (status != PVACC_OK) return status;
    pvacc_context *ctx = job->context;
    if (rays_per_cell_and_sun < 1 || rays_per_cell_and_sun > PVACC_MAX_SAMPLES)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell suns: %u rays per cell and sun (must be 1..%u)",
                       rays_per_cell_and_sun, PVACC_MAX_SAMPLES);
    const pv_sun_set *suns = pv_sky_suns(job->estimator.sky);
    uint64_t pairs = (uint64_t)job->cell_count * suns->count;
    free(job->cell_sun_mean), free(job->cell_sun_stderr);
    job->cell_sun_mean = malloc(sizeof(double) * (pairs ? pairs : 1));
    job->cell_sun_stderr = malloc(sizeof(double) * (pairs ? pairs : 1));
    cell_sun_pass pass;
    memset(&pass, 0, sizeof pass);
    pass.cells = calloc(job->cell_count, sizeof *pass.cells);
    size_t *sorted = malloc(sizeof(size_t) * (job->count ? job->count : 1));
    double *cumulative = malloc(sizeof(double) * (job->count ? job->count : 1));
    size_t *start = calloc((size_t)job->cell_count + 1, sizeof(size_t));
    size_t *strata = NULL; /* without memory for them, each ray searches its cell's points */
    pthread_t *threads = NULL;
    if (!job->cell_sun_mean || !job->cell_sun_stderr || !pass.cells || !sorted || !cumulative || !start) {
        status = pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "cell suns: out of memory for %u cells x %u suns",
                         job->cell_count, suns->count);
        goto done;
    }
    /* points grouped by cell, with their running weight share */
    for (size_t i = 0; i < job->count; ++i) start[job->cells[i] + 1]++;
    for (uint32_t c = 0; c < job->cell_count; ++c) start[c + 1] += start[c];
    {
        size_t *fill = calloc(job->cell_count, sizeof(size_t));
        if (!fill) {
            status = pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "cell suns: out of memory");
            goto done;
        }
        for (size_t i = 0; i < job->count; ++i) sorted[start[job->cells[i]] + fill[job->cells[i]]++] = i;
        free(fill);
    }
    for (uint32_t c = 0; c < job->cell_count; ++c) {
        double total = 0;
        for (size_t k = start[c]; k < start[c + 1]; ++k) total += job->weights[sorted[k]];
        double running = 0;
        for (size_t k = start[c]; k < start[c + 1]; ++k) {
            running += job->weights[sorted[k]];
            cumulative[k] = total > 0 ? running / total : (double)(k - start[c] + 1) / (start[c + 1] - start[c]);
        }
        if (start[c + 1] > start[c]) cumulative[start[c + 1] - 1] = 1;
        pass.cells[c].points = sorted + start[c];
        pass.cells[c].cumulative = cumulative + start[c];
        pass.cells[c].count = start[c + 1] - start[c];
    }
    /* Each ray's stratum's range of points, so that a ray searches a few
     * points instead of its cell's all (the searches were half the pass's
     * own time).  Only where the strata are not many more than the points. */
    if ((uint64_t)rays_per_cell_and_sun <= 4 * (uint64_t)(job->count ? job->count : 1) / (job->cell_count ? job->cell_count : 1)) {
        const size_t per_cell = (size_t)rays_per_cell_and_sun + 1;
        strata = malloc(sizeof(size_t) * per_cell * (job->cell_count ? job->cell_count : 1));
        for (uint32_t c = 0; strata && c < job->cell_count; ++c) {
            if (!pass.cells[c].count) continue;
            size_t *first = strata + per_cell * c;
            for (uint32_t k = 0; k <= rays_per_cell_and_sun; ++k)
                first[k] = pv_share_point(pass.cells[c].cumulative, k ? first[k - 1] : 0, pass.cells[c].count - 1,
                                          (double)k / rays_per_cell_and_sun);
            pass.cells[c].stratum_first = first;
            pass.cells[c].strata = rays_per_cell_and_sun;
        }
    }
    pass.job = job;
    pass.sun_count = suns->count;
    pass.source.positions = job->positions, pass.source.normals = job->normals, pass.source.sizes = job->sizes;
    pass.source.footprint_first = job->footprint_first;
    pass.source.footprint_triangles = job->footprint_triangles;
    pass.source.footprint_cumulative = job->footprint_cumulative;
    job->cell_sun_rays = rays_per_cell_and_sun;
    atomic_store(&pass.next, 0);
    /* job->cancel is not cleared: a cancel that came after the job finished
     * (e.g. while a caller's thread was about to start this pass) stops it too */
    uint32_t thread_count = job->settings.threads ? job->settings.threads : default_threads(), started = 0;
    threads = calloc(thread_count, sizeof *threads);
    if (!threads) {
        status = pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "cell suns: out of memory for threads");
        goto done;
    }
    while (started < thread_count && pthread_create(&threads[started], NULL, cell_sun_worker, &pass) == 0) started++;
    if (!started) cell_sun_worker(&pass); /* no thread could start: do it here */
    for (uint32_t t = 0; t < started; ++t) pthread_join(threads[t], NULL);
    if (atomic_load(&job->cancel)) {
        status = pv_fail(ctx, PVACC_ERROR_CANCELLED, "cell suns: cancelled");
        free(job->cell_sun_mean), free(job->cell_sun_stderr);
        job->cell_sun_mean = job->cell_sun_stderr = NULL;
    }
done:
    if (status != PVACC_OK && status != PVACC_ERROR_CANCELLED) {
        free(job->cell_sun_mean), free(job->cell_sun_stderr);
        job->cell_sun_mean = job->cell_sun_stderr = NULL;
    }
    free(threads), free(pass.cells), free(sorted), free(cumulative), free(start), free(strata);
    return status;
}

pvacc_status pvacc_job_get_cell_suns(const pvacc_job *job, double *mean, double *stderr_out)
{
    if (!job) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!job->cell_sun_mean)
        return pv_fail(job->context, PVACC_ERROR_INVALID_STATE, "cell suns: pvacc_job_run_cell_suns has not run");
    size_t n = (size_t)job->cell_count * pv_sky_suns(job->estimator.sky)->count;
    if (mean) memcpy(mean, job->cell_sun_mean, sizeof(double) * n);
    if (stderr_out) memcpy(stderr_out, job->cell_sun_stderr, sizeof(double) * n);
    return PVACC_OK;
}
