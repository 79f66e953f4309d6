/*
 * pvacc.h - accessibility of light (Acc) on PV surfaces, the public C API.
 *
 * Acc(p) = E(p) / E_ref: the sky- (and optionally sun-) weighted irradiance at a
 * point p with front-face normal n, including occlusion by the scene, divided by
 * the irradiance on an unobstructed horizontal surface under the same sky.
 * SF(p) = E(p) / E_open(p, n) is the shading factor (the same integral without
 * occluders).  Definitions: shared/DESIGN.md sections 1-3.
 *
 * Conventions: world space, +Z up (zenith), +Y north, +X east; azimuths in
 * degrees from north towards east; altitudes in degrees above the horizon.
 *
 * Objects are opaque handles with explicit create/destroy.  Every function that
 * can fail returns a pvacc_status; the message of the last failure on a context
 * is returned by pvacc_context_last_error().  There is no global state.
 *
 * Thread safety: distinct handles may be used from distinct threads freely.  A
 * committed scene and a sky are immutable and may be shared by many jobs at
 * once.  pvacc_job_progress() and pvacc_job_cancel() may be called from any
 * thread while the job runs; every other call on one handle must be serialised
 * by the caller.
 */
#ifndef PVACC_H
#define PVACC_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define PVACC_API __declspec(dllexport)
#else
#define PVACC_API __attribute__((visibility("default")))
#endif

#define PVACC_VERSION_MAJOR 0
#define PVACC_VERSION_MINOR 1
#define PVACC_VERSION_PATCH 0

typedef enum pvacc_status {
    PVACC_OK = 0,
    PVACC_ERROR_INVALID_ARGUMENT = 1, /* a value at fault: the message names it */
    PVACC_ERROR_OUT_OF_MEMORY = 2,
    PVACC_ERROR_EMBREE = 3,           /* Embree reported an error */
    PVACC_ERROR_INVALID_STATE = 4,    /* e.g. adding to a committed scene */
    PVACC_ERROR_CANCELLED = 5,        /* the job was cancelled; no results */
    PVACC_ERROR_THREAD = 6            /* a worker thread could not be started */
} pvacc_status;

/* Limits checked at the API boundary: a larger value is refused with
 * PVACC_ERROR_INVALID_ARGUMENT and a message naming it, never wrapped. */
#define PVACC_MAX_SAMPLES (1u << 30)            /* samples, min_samples, max_samples */
#define PVACC_MAX_SUN_SAMPLES_PER_BATCH 65536u  /* settings.sun_samples_per_batch */
#define PVACC_MAX_THREADS 1024u                 /* settings.threads (0 = all cores) */
#define PVACC_MAX_POINTS (UINT64_C(1) << 36)    /* points.count */
#define PVACC_MAX_FOOTPRINT_TRIANGLES (UINT64_C(1) << 36) /* all footprints of a job */
#define PVACC_MAX_SKY_MAP_TEXELS (1u << 28)     /* tabulated sky width * height */
#define PVACC_MAX_COORDINATE 1e16               /* |coordinate| of points, footprint corners and placed
                                                   occluders, sizes, weights: Embree takes ray origins
                                                   within 1.8e18 only (a light-year is 9.5e15 m) */

/* A static, human readable name of a status code ("invalid argument", ...). */
PVACC_API const char *pvacc_status_string(pvacc_status status);

/* Version of the library at run time, e.g. "0.1.0 (Embree 3.13.5)". */
PVACC_API const char *pvacc_version_string(void);

/* ------------------------------------------------------------------ context */

/* A context owns the Embree device and the last error message.  All other
 * objects are created from a context and must be destroyed before it (one
 * destroyed after it, as a garbage collector may order things at exit, is
 * still released safely; nothing else may be called on it). */
typedef struct pvacc_context pvacc_context;

/* Fails with PVACC_ERROR_EMBREE if Embree cannot create a device, or if the
 * Embree that answers is not the major version pvacc was compiled
 * against (its rtc* calls bound to another Embree in the process: load the
 * library with RTLD_DEEPBIND, as the add-on does). */
PVACC_API pvacc_status pvacc_context_create(pvacc_context **out_context);
PVACC_API void pvacc_context_destroy(pvacc_context *context);
/* The version of the Embree that answered at run time, e.g. "3.13.5". */
PVACC_API const char *pvacc_context_embree_version(const pvacc_context *context);
/* The message of the last failed call on this context ("" if none). */
PVACC_API const char *pvacc_context_last_error(const pvacc_context *context);

/* -------------------------------------------------------------------- scene */

/* Occluders: meshes of float32 vertices (object space) and uint32 triangles,
 * each placed by one or more instances with a double precision 3x4 affine
 * transform (row-major: x' = m[0]x + m[1]y + m[2]z + m[3], ...).  The scene is
 * re-centred in double precision before it is handed to Embree in float, so
 * objects far from the origin keep their precision.  A mesh placed once is
 * flattened into world space; a mesh placed several times is stored once and
 * instanced (but for placements whose transform is singular or nearly so, e.g.
 * a zero scale: Embree cannot invert those, so they are flattened too). */
typedef struct pvacc_scene pvacc_scene;

PVACC_API pvacc_status pvacc_scene_create(pvacc_context *context, pvacc_scene **out_scene);
PVACC_API void pvacc_scene_destroy(pvacc_scene *scene);

/* Copies the arrays.  vertices: 3 * vertex_count floats; triangles:
 * 3 * triangle_count indices.  Fails, naming the value, on a non-finite vertex
 * or an index >= vertex_count.  Degenerate triangles are allowed (they are
 * never hit).  The name (may be NULL) is used in error messages. */
PVACC_API pvacc_status pvacc_scene_add_mesh(pvacc_scene *scene, const char *name,
                                            const float *vertices, uint32_t vertex_count,
                                            const uint32_t *triangles, uint32_t triangle_count,
                                            uint32_t *out_mesh_id);

/* Places mesh mesh_id with transform (12 doubles, see above; NULL = identity). */
PVACC_API pvacc_status pvacc_scene_add_instance(pvacc_scene *scene, uint32_t mesh_id,
                                                const double *transform,
                                                uint32_t *out_instance_id);

/* Builds the ray tracing structures.  After this the scene is immutable. */
PVACC_API pvacc_status pvacc_scene_commit(pvacc_scene *scene);

/* Occluder bounds (on unless turned off before commit): at commit the scene
 * also bounds its triangles in clusters of a few, and a job then knows, per
 * point, the directions in which nothing can block a ray (a conservative
 * bound: each cluster's box seen from the point; boxes below the point's
 * tangent plane cannot block it).  Those directions need no ray.  Under a
 * piecewise-uniform sky (the uniform dome, with or without a uniform ground)
 * their light is integrated exactly and the samples go to the other
 * directions only, so a point with nothing in view costs no ray and has zero
 * error; in adaptive mode the pilot shrinks with the share still sampled.
 * The plain cosine sampler ignores the bounds (it stays the textbook
 * estimator).  Off, every direction is traced as before.  Same seed, same
 * results for any thread count, on or off. */
PVACC_API pvacc_status pvacc_scene_set_occluder_bounds(pvacc_scene *scene, int enabled);
/* Memory the bounds take (0 when off); after commit. */
PVACC_API pvacc_status pvacc_scene_get_occluder_bounds_bytes(const pvacc_scene *scene, uint64_t *out_bytes);

typedef struct pvacc_scene_info {
    uint32_t mesh_count;
    uint32_t instance_count;
    uint32_t flattened_instance_count; /* meshes placed once, stored in world space */
    uint32_t embree_instance_count;    /* placements kept as Embree instances */
    uint64_t stored_triangle_count;    /* triangles held in memory */
    uint64_t world_triangle_count;     /* triangles the scene represents */
    double center[3];                  /* re-centring origin (world) */
    double half_extent;                /* largest half side of the world bounds */
    uint64_t embree_bytes;             /* memory Embree allocated to build it (approximate
                                          if the context builds other scenes at the same time) */
} pvacc_scene_info;

PVACC_API pvacc_status pvacc_scene_get_info(const pvacc_scene *scene, pvacc_scene_info *out_info);

/* ---------------------------------------------------------------------- sky */

/* The luminance (radiance) distribution of the sky and ground. */
typedef struct pvacc_sky pvacc_sky;

/* Uniform dome, L = 1 over the upper hemisphere. */
PVACC_API pvacc_status pvacc_sky_create_uniform(pvacc_context *context, pvacc_sky **out_sky);
/* CIE General Sky (ISO 15469) type 1..15 for a sun at the given position.  A
 * sun below the horizon (altitude < 0) or above 90 degrees is refused. */
PVACC_API pvacc_status pvacc_sky_create_cie(pvacc_context *context, int cie_type,
                                            double sun_altitude_deg, double sun_azimuth_deg,
                                            pvacc_sky **out_sky);
/* Traditional CIE overcast sky (Moon & Spencer): L = Lz (1 + 2 cos Z) / 3. */
PVACC_API pvacc_status pvacc_sky_create_moon_spencer(pvacc_context *context, pvacc_sky **out_sky);
/* Tabulated radiance over the whole sphere, equirectangular, row-major,
 * width * height non-negative floats (copied).  Row 0 is the zenith, the last
 * row the nadir (rows are bands of equal zenith-angle width); column 0 starts at
 * north and columns advance towards east.  Values are piecewise constant per
 * pixel.  The map itself gives the ground (its lower half): the ground albedo
 * does not apply. */
PVACC_API pvacc_status pvacc_sky_create_tabulated(pvacc_context *context, const float *radiance,
                                                  uint32_t width, uint32_t height,
                                                  pvacc_sky **out_sky);
PVACC_API void pvacc_sky_destroy(pvacc_sky *sky);

/* Ground albedo rho in [0, 1] (default 0, a black ground).  The ground then has
 * radiance rho * E_global_horizontal / pi below the horizon. */
PVACC_API pvacc_status pvacc_sky_set_ground_albedo(pvacc_sky *sky, double albedo);

/* Adds a sun beam: direct normal irradiance = ratio * diffuse horizontal
 * irradiance of the sky (ratio > 0; 0 removes the beam).  The beam is sampled
 * over the 0.533 degree solar disc.  A sun below the horizon is refused.  With a
 * beam, E_ref is the global (diffuse + beam) horizontal irradiance. */
PVACC_API pvacc_status pvacc_sky_set_sun_beam(pvacc_sky *sky, double sun_altitude_deg,
                                              double sun_azimuth_deg,
                                              double direct_normal_over_diffuse_horizontal);

/* Radiance of the sky model towards unit direction (x, y, z) (ground included),
 * in the model's own units (L_zenith = 1 for CIE and Moon & Spencer skies). */
PVACC_API double pvacc_sky_radiance(const pvacc_sky *sky, double x, double y, double z);

/* E_ref: irradiance on an unobstructed horizontal surface (diffuse, plus beam
 * if set), by deterministic quadrature, in the units of pvacc_sky_radiance. */
PVACC_API double pvacc_sky_reference_irradiance(const pvacc_sky *sky);

/* E_open(n)/E_ref for an unobstructed plane with unit normal n, by a
 * deterministic quadrature (the denominator of SF). */
PVACC_API double pvacc_sky_open_accessibility(const pvacc_sky *sky, double nx, double ny, double nz);

/* --------------------------------------------------------------------- job */

typedef enum pvacc_sampler {
    PVACC_SAMPLER_AUTO = 0,               /* the cheapest unbiased choice for the sky */
    PVACC_SAMPLER_COSINE = 1,             /* independent, cosine-weighted around n */
    PVACC_SAMPLER_COSINE_STRATIFIED = 2,  /* Owen-scrambled Sobol, cosine-weighted */
    PVACC_SAMPLER_SKY_IMPORTANCE = 3      /* density ~ L * cos per point, stratified */
} pvacc_sampler;

typedef struct pvacc_settings {
    pvacc_sampler sampler;
    /* Fixed mode (target_stderr == 0): every point takes `samples` hemisphere
     * directions (rounded up to whole batches).  Adaptive mode (target_stderr
     * > 0): each point's run is sized so that the standard error of the
     * point's Acc is expected to equal target_stderr (the reported error
     * scatters around it by about 20 %), then that many fresh samples give the
     * estimate and its error.  The size comes from samples that are not in the
     * estimate, which keeps both unbiased: a pilot of min_samples for the
     * first point of a run of neighbours (the job orders points by normal and
     * along a space-filling curve), and for each next one, of the same
     * orientation and open sky and within a few point spacings, the whole run
     * of the point before it.  Results stay bitwise identical for any thread
     * count.  max_samples caps the total, pilot included. */
    uint32_t samples;
    double target_stderr;
    uint32_t min_samples;
    uint32_t max_samples;
    /* Rays towards the solar disc per batch of hemisphere samples (beam only);
     * batches of more than twice as many directions take one per 2 of them.
     * This is the count of fixed-sample runs.  An adaptive run's pilot takes
     * at most 2 per batch (it only sizes the sun's part), and the run after
     * it picks its own count (1 up to 4x this rule's): the split between
     * hemisphere and sun rays that meets target_stderr at the least cost given
     * what the pilot saw of each part. */
    uint32_t sun_samples_per_batch;
    uint64_t seed;     /* results are bitwise identical for one seed, any thread count */
    uint32_t threads;  /* 0 = all cores */
    /* The minimum of many noisy estimates is biased low and the maximum high.
     * With a multiplier k > 0, the few points of each cell that could hold its
     * minimum or maximum are estimated again, independently, with k times
     * their samples; the candidate with the lowest (highest) value, its fresh
     * and its main-pass estimates combined (inverse-variance weights), is
     * then estimated a third time, independently, and that estimate - an
     * unbiased estimate of the chosen point, not the minimum of noisy values -
     * is the cell's acc_min (acc_max), clamped to [0, E_open(n)/E_ref] (no
     * point can beat its orientation's unobstructed value) and to the cell's
     * acc_mean at the far end (the true extremes bracket the true mean; in a
     * nearly uniform cell the chosen point's estimate, noisier than the mean,
     * lands past it about half the time).  Its error bar (acc_min_stderr,
     * acc_max_stderr) adds in quadrature how far the chosen point's truth may
     * fall short of the extreme where the candidates for it are within their
     * noise of each other (a bootstrap of the choice: 0 for a clear winner and
     * for exactly tied points, 0.8 sigma for 32 candidates 0.25 sigma apart;
     * tests/c/test_selection.c).  Per-point results and cell means
     * keep the main pass.  0 = off.  pvacc_job_set_extreme_budget caps k
     * per cell. */
    uint32_t extreme_refinement;
} pvacc_settings;

/* Fills defaults: AUTO sampler, 256 samples, not adaptive, min 128, max 4096,
 * 8 sun rays per batch, seed 1, all cores, extremes refined with 16x samples. */
PVACC_API void pvacc_settings_init(pvacc_settings *settings);

/* Sample points, structure of arrays (all copied by pvacc_job_create).
 * positions, normals: 3 * count doubles, world space; normals are the front
 * faces (need not be unit length, must not be zero).  weights: area each point
 * stands for (NULL = 1).  cells: cell index < cell_count per point (NULL = all
 * in cell 0).  sizes: the size of the face each point lies on, used to offset
 * ray origins safely (NULL or 0 = the scene's half extent: always safe, coarse
 * for tiny details in a large scene). */
typedef struct pvacc_points {
    size_t count;
    const double *positions;
    const double *normals;
    const double *weights;
    const uint32_t *cells;
    const double *sizes;
    uint32_t cell_count;
} pvacc_points;

typedef struct pvacc_job pvacc_job;

/* Validates and copies the points; the scene must be committed.  scene and sky
 * must outlive the job. */
PVACC_API pvacc_status pvacc_job_create(pvacc_context *context, const pvacc_scene *scene,
                                        const pvacc_sky *sky, const pvacc_points *points,
                                        const pvacc_settings *settings, pvacc_job **out_job);
PVACC_API void pvacc_job_destroy(pvacc_job *job);

/* Adaptive mode only: a target standard error per point (count doubles, each
 * > 0; copied), replacing settings.target_stderr for that point.  Lets a caller
 * meet a target on a cell mean as well as on single points. */
PVACC_API pvacc_status pvacc_job_set_point_targets(pvacc_job *job, const double *target_stderr);

/* A target standard error per cell mean (cell_count doubles, each >= 0 and
 * finite; 0: none; copied).  Today only adaptive paired tiles read it
 * (pvacc_job_set_paired_tiles): they keep the covariance they add to a
 * cell's mean within it, and leave unpaired the points of a cell whose
 * points' own targets already use it up. */
PVACC_API pvacc_status pvacc_job_set_cell_targets(pvacc_job *job, const double *cell_target_stderr);

/* Paired tiles: per point (count bytes; copied), whether it may join a tile
 * (non-zero) or is estimated on its own (0).  The covariance of a tile's
 * points is counted only in their cells' error bars: a caller that combines
 * points into one value of its own (the parts of a texel cut by a face edge)
 * keeps them unpaired, or that value's error bar would miss it.  Default:
 * every point may. */
PVACC_API pvacc_status pvacc_job_set_point_pairing(pvacc_job *job, const uint8_t *may_pair);

/* Optional, off by default: each point's standard error pooled with those of
 * its neighbours (the same cell, orientation within 5.7 degrees, within 2.5
 * typical point spacings, batches of the same size), empirical Bayes as in
 * limma's moderated variances (Smyth 2004).  A point's own error bar comes from the spread of its 16 or
 * more batches, so it has only 15 or more degrees of freedom: its misses
 * beyond 4 sigma are Student's, several times the normal rate.  Pooled, the
 * point's variance per sample is (d0 u0 + d u) / (d0 + d): u its own with d
 * degrees of freedom, u0 its neighbours', d0 estimated from how much more
 * their variances differ than chance makes them (at most 3 d: its own
 * batches keep a quarter of the weight).  A point noisier than its
 * neighbours beyond chance (an F test at 0.995 against the neighbours'
 * degrees of freedom: a shadow edge) keeps its own.
 * Each point keeps its own estimate; only acc_stderr and sf_stderr of the
 * main pass change, and with them the cell means' errors and the choice of
 * the extremes' candidates.  Deterministic, bitwise the same on any thread
 * count.  Set before pvacc_job_start. */
PVACC_API pvacc_status pvacc_job_set_stderr_pooling(pvacc_job *job, int enabled);

/* After a successful run: how many points were pooled, how many kept their
 * own error bar (the F test), and the prior's estimated degrees of freedom
 * d0 before its cap (INFINITY: the neighbours' variances differ no more than
 * chance makes them).  Zeros when pooling is off.  Any pointer may be NULL. */
PVACC_API pvacc_status pvacc_job_get_stderr_pooling(const pvacc_job *job, uint64_t *out_pooled,
                                                    uint64_t *out_kept_own, double *out_prior_dof);

/* Optional: how many batches (independent replicates, each one scrambled
 * net of directions and positions) stand behind each point's estimate, at
 * least: PVACC_MIN_BATCHES..16, default 16.  A point's estimate is their mean
 * and its error bar their spread, with batches - 1 degrees of freedom.
 * Fewer, larger batches stratify better: where visibility has edges a net's
 * variance falls as size^-1.5, so 8 batches of 2N/16 samples have about 0.7x
 * the variance of 16 of N/16, at the same rays.  But a point's own error bar
 * then has 7 degrees of freedom, and misses beyond 4 sigma several times as
 * often as with 15.  pvacc_job_set_stderr_pooling lends each point its
 * neighbours' degrees of freedom only where their variances agree: on flat
 * faces 8 pooled batches kept normal tails, on a curved surface they did not
 * (README.md, Quality presets; the add-on keeps 16 unless asked).
 * PVACC_SAMPLER_COSINE (independent samples, whose variance does not
 * depend on how they are batched) keeps 16 whatever is set.
 * Results for a seed are bitwise the same on any thread count, as always;
 * they differ from those of another batch count.  Set before
 * pvacc_job_start. */
#define PVACC_MIN_BATCHES 4
PVACC_API pvacc_status pvacc_job_set_batches(pvacc_job *job, uint32_t batches);

/* Paired tiles: neighbours see nearly the same scene, so most of their
 * variance can be shared.  With
 * reference_factor F > 0 the main pass groups the points of one normal that
 * lie within a few point spacings of each other (in chunks of 64 of the
 * job's order) into tiles.  A tile's reference, the point nearest its
 * centre, takes (1 + F) x the samples; every other point of the tile takes
 * the reference's random numbers (the same directions and footprint
 * offsets) and adds, per batch, the reference's mean over all its samples
 * less its mean over the shared ones: a control variate of mean 0.  Each
 * estimate stays unbiased, with an error bar from its own batches; what it
 * has in common with its neighbours is known to the reference's precision.
 * The points of a tile are then correlated, and each cell's error bar
 * counts their covariance (estimated from the batches): a texel's error
 * falls, a cell mean's rises, at the same rays (docs/performance.md, paired
 * tiles).  Adaptive jobs (settings.target_stderr > 0) group in chunks of 256
 * and size each reference's run, which its members share (they run no pilot
 * of their own), for the members' paired variance: the reference's own
 * times the ratio the chunk's tiles before measured between the two (the
 * chunk's first tile as without pairing; settings.max_samples caps that
 * run, so a reference may take up to (1 + F) x it); each member after the
 * tile's first runs only the first of its batches, as many as the member
 * before it needed for its target (a cell's covariance then pairs members
 * over the batches they share); pvacc_job_set_cell_targets keeps
 * the covariance within each cell's target, pvacc_job_set_point_pairing
 * keeps chosen points on their own.  With cell tallies (a weather sky,
 * pvacc_job_enable_cell_tallies) a member's tally is its own rays' plus its
 * batches' share of its tile's shift, bin by bin, so that each cell's row
 * still sums to its mean.
 * 0, the default: every point on its own.  Set before pvacc_job_start; results for a seed stay bitwise the
 * same on any thread count. */
#define PVACC_MAX_PAIR_FACTOR 64
PVACC_API pvacc_status pvacc_job_set_paired_tiles(pvacc_job *job, uint32_t reference_factor);
PVACC_API pvacc_status pvacc_job_get_batches(const pvacc_job *job, uint32_t *out_batches);

/* Optional: caps what the extremes cost.  With budget b > 0, each cell's
 * candidates and winners are refined with the largest k <= extreme_refinement
 * (at least 1) at which both passes - k x the main-pass samples of the cell's
 * candidates and of its two winners - cost at most b x the samples of the
 * cell's main pass (at k = 1 they may cost more: every extreme is estimated
 * afresh at least once).  A cell of many points keeps extreme_refinement; a small
 * one (its candidates a large share of its points) gets extremes whose error
 * bars are up to sqrt(extreme_refinement) x wider, as reported, in a fraction
 * of the time.  0 (the default) = no cap.  Set before pvacc_job_start. */
PVACC_API pvacc_status pvacc_job_set_extreme_budget(pvacc_job *job, double budget);

/* After a successful run: each cell's multiplier k (cell_count values), 0
 * for a cell without candidates (one point, or refinement off). */
PVACC_API pvacc_status pvacc_job_get_cell_extreme_refinement(const pvacc_job *job, uint32_t *out_multipliers);

/* Optional: the part of the surface each point stands for (its footprint).
 * Every sample of point i (each hemisphere direction and each sun ray) then
 * starts from its own position, uniform over the footprint's area and
 * stratified like the directions, so no extra rays are traced: the point's Acc
 * is the mean over its footprint and its standard error includes the spatial
 * variation.  A cell mean of such points, weighed by their footprint areas, is
 * an unbiased estimate of the cell's true area mean at any point density.
 *   first_triangle: count + 1 indices, first_triangle[0] = 0; footprint i is
 *                   triangles first_triangle[i] .. first_triangle[i+1]-1 (at
 *                   least one).
 *   triangles:      9 doubles per triangle (3 corners, world space), in the
 *                   plane of the point's face; any winding.  Copied.
 * The point's normal still sets the hemisphere, sizes[] the ray offsets;
 * positions[] are not traced from (give the footprint's centroid). */
PVACC_API pvacc_status pvacc_job_set_point_footprints(pvacc_job *job, const uint64_t *first_triangle,
                                                      const double *triangles);

/* Synchronous: runs on settings.threads threads and returns when done. */
PVACC_API pvacc_status pvacc_job_run(pvacc_job *job);
/* Asynchronous: starts the worker threads and returns at once. */
PVACC_API pvacc_status pvacc_job_start(pvacc_job *job);
/* Waits for a started job; returns its final status (PVACC_ERROR_CANCELLED if
 * it was cancelled). */
PVACC_API pvacc_status pvacc_job_wait(pvacc_job *job);
/* Any thread: asks the workers to stop as soon as possible. */
PVACC_API void pvacc_job_cancel(pvacc_job *job);
/* Any thread: points finished so far and in all. */
PVACC_API void pvacc_job_progress(const pvacc_job *job, uint64_t *out_points_done,
                                  uint64_t *out_points_total);

/* Per point results of a finished job, copied into caller arrays of count
 * elements; any pointer may be NULL.  samples: hemisphere directions used. */
PVACC_API pvacc_status pvacc_job_get_point_results(const pvacc_job *job, double *acc,
                                                   double *acc_stderr, double *sf,
                                                   double *sf_stderr, uint32_t *samples);

/* Per point E_open(n)/E_ref of its orientation (the denominator of its SF:
 * the most any point so oriented can receive), count values. */
PVACC_API pvacc_status pvacc_job_get_point_open_accessibility(const pvacc_job *job, double *open);

typedef struct pvacc_cell_result {
    uint64_t point_count;
    double weight;            /* sum of point weights (area) */
    double acc_mean;          /* weighted mean */
    double acc_mean_stderr;
    double acc_min;
    double acc_max;
    double acc_min_over_max;  /* 0 if acc_max == 0 */
    double mad_g;             /* weighted sum_ij w_i w_j |G_i - G_j| / (W^2 mean) * 100 */
    double sf_mean;
    double sf_mean_stderr;
    double acc_min_stderr;    /* standard error of the estimate that gave acc_min */
    double acc_max_stderr;
} pvacc_cell_result;

/* cell_count results (cells without points have point_count 0 and zeros). */
PVACC_API pvacc_status pvacc_job_get_cell_results(const pvacc_job *job,
                                                  pvacc_cell_result *out_cells);

typedef struct pvacc_job_stats {
    uint64_t points;
    uint64_t hemisphere_samples;  /* directions drawn */
    uint64_t sky_rays;            /* rays traced towards the sky (z > 0) */
    uint64_t ground_rays;         /* rays traced towards a bright ground */
    uint64_t sun_rays;            /* rays traced towards the solar disc */
    uint64_t skipped_samples;     /* directions not traced: zero radiance, or open sky by the
                                     occluder bounds (pvacc_scene_set_occluder_bounds) */
    double seconds;               /* wall time of the run */
    pvacc_sampler sampler;        /* the sampler actually used */
} pvacc_job_stats;

PVACC_API pvacc_status pvacc_job_get_stats(const pvacc_job *job, pvacc_job_stats *out_stats);

/* Per-cell statistics of arbitrary per-point values (e.g. from several jobs):
 * the same computation pvacc_job_get_cell_results uses.  sf/sf_stderr/
 * acc_stderr may be NULL. */
PVACC_API pvacc_status pvacc_cell_statistics(pvacc_context *context, size_t count,
                                             const double *acc, const double *acc_stderr,
                                             const double *sf, const double *sf_stderr,
                                             const double *weights, const uint32_t *cells,
                                             uint32_t cell_count, pvacc_cell_result *out_cells);

#ifdef __cplusplus
}
#endif

#endif /* PVACC_H */
