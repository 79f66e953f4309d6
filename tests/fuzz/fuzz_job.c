/* fuzz_job.c - job creation (points, settings), per-point targets,
 * footprints, a short run and every result call, in a fixed well scene under
 * a uniform or a CIE sky with a sun beam.  Runs that would trace more than a
 * few thousand rays are created and destroyed, not run. */
#include <stdlib.h>

#include "fuzz_input.h"
#include "pvacc.h"

enum { MAX_POINTS = 8, MAX_FOOTPRINT = 3 };

static pvacc_context *ctx;
static pvacc_scene *scene;
static pvacc_sky *skies[2];

/* a 1 x 1 well, 0.5 deep, open at the top: floor at z = 0 */
static void build_scene(void)
{
    static const float v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, .5f, 1, 0, .5f, 1, 1, .5f, 0, 1, .5f};
    static const uint32_t t[] = {0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    pvacc_context_create(&ctx);
    pvacc_scene_create(ctx, &scene);
    uint32_t mesh;
    pvacc_scene_add_mesh(scene, "well", v, 8, t, 8, &mesh);
    pvacc_scene_add_instance(scene, mesh, NULL, NULL);
    pvacc_scene_commit(scene);
    pvacc_sky_create_uniform(ctx, &skies[0]);
    pvacc_sky_create_cie(ctx, 12, 30, 180, &skies[1]);
    pvacc_sky_set_sun_beam(skies[1], 30, 180, 3);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!ctx) build_scene();
    fuzz_input in = {data, size};
    const uint8_t mode = fuzz_u8(&in);
    const int raw = mode & 1;
    const pvacc_sky *sky = skies[(mode >> 1) & 1];
    size_t count = fuzz_u8(&in) % (MAX_POINTS + 1);
    uint32_t cell_count = fuzz_u8(&in) % 4;
    double positions[3 * MAX_POINTS], normals[3 * MAX_POINTS], weights[MAX_POINTS], sizes[MAX_POINTS];
    uint32_t cells[MAX_POINTS];
    for (size_t i = 0; i < count; ++i) {
        for (int k = 0; k < 3; ++k) {
            positions[3 * i + k] = fuzz_coordinate(&in, raw) / 8 + 0.5;
            normals[3 * i + k] = fuzz_coordinate(&in, raw);
        }
        weights[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 64.0;
        sizes[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 64.0;
        cells[i] = fuzz_u8(&in) % (cell_count + 1);
    }
    pvacc_points points = {count, positions, normals, (mode & 4) ? weights : NULL, (mode & 8) ? cells : NULL,
                           (mode & 16) ? sizes : NULL, cell_count};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = (pvacc_sampler)(fuzz_u8(&in) % 5);
    settings.threads = 1 + fuzz_u8(&in) % 2;
    settings.extreme_refinement = fuzz_u8(&in) % 4;
    settings.seed = fuzz_u64(&in);
    if (raw) {
        settings.samples = fuzz_u32(&in);
        settings.target_stderr = fuzz_f64(&in);
        settings.min_samples = fuzz_u32(&in);
        settings.max_samples = fuzz_u32(&in);
        settings.sun_samples_per_batch = fuzz_u32(&in);
    } else {
        settings.samples = fuzz_u8(&in) % 65;
        settings.target_stderr = (mode & 32) ? fuzz_u8(&in) / 1000.0 : 0;
        settings.min_samples = fuzz_u8(&in) % 65;
        settings.max_samples = fuzz_u8(&in);
        settings.sun_samples_per_batch = fuzz_u8(&in) % 9;
    }
    pvacc_job *job;
    if (pvacc_job_create(ctx, scene, sky, &points, (mode & 64) ? NULL : &settings, &job) != PVACC_OK) return 0;
    if (fuzz_u8(&in) & 1) {
        double targets[MAX_POINTS];
        for (size_t i = 0; i < count; ++i) targets[i] = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 500.0;
        pvacc_job_set_point_targets(job, targets);
    }
    if (fuzz_u8(&in) & 1) {
        uint64_t first[MAX_POINTS + 1] = {0};
        double triangles[9 * MAX_POINTS * MAX_FOOTPRINT];
        for (size_t i = 0; i < count; ++i) first[i + 1] = first[i] + fuzz_u8(&in) % (MAX_FOOTPRINT + 1);
        for (uint64_t k = 0; k < 9 * first[count]; ++k) triangles[k] = fuzz_coordinate(&in, raw) / 8 + 0.5;
        pvacc_job_set_point_footprints(job, first, triangles);
    }
    if (fuzz_u8(&in) & 1) pvacc_job_set_batches(job, fuzz_u8(&in) % 20); /* 4..16 valid, the rest refused */
    /* small enough to run: at most ~64 directions per point, a few refinements */
    uint64_t per_point = settings.target_stderr != 0 ? settings.max_samples : settings.samples;
    if ((mode & 64) || (per_point <= 64 && settings.sun_samples_per_batch <= 16)) {
        if (pvacc_job_run(job) == PVACC_OK) {
            double acc[MAX_POINTS], se[MAX_POINTS], sf[MAX_POINTS], sf_se[MAX_POINTS];
            uint32_t samples[MAX_POINTS];
            pvacc_cell_result results[4];
            pvacc_job_stats stats;
            pvacc_job_get_point_results(job, acc, se, sf, sf_se, samples);
            pvacc_job_get_cell_results(job, results);
            pvacc_job_get_stats(job, &stats);
        }
    }
    pvacc_job_destroy(job);
    return 0;
}
