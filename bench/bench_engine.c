/* bench_engine - raw Embree occlusion queries against the full pvacc engine on
 * the same rays, on a ~1M triangle terrain with 10^5 PV points.
 *
 * The raw side regenerates exactly the rays the engine traces without its
 * occluder bounds (same seeds, same warps, same origins, same 8-ray packets
 * per batch) into memory and times only rtcOccluded8 (and rtcOccluded1) on
 * them; the engine side times a whole pvacc job.  Both use the same thread
 * count.  The count of unoccluded rays must agree exactly, which proves the
 * rays are the same.  The engine with its bounds (the default) is timed too:
 * it traces other rays (none where the bounds prove the sky open, whose light
 * it integrates exactly), so its figure of merit is time and error together.
 *
 * usage: pvacc_bench [--points N] [--samples S] [--threads T] [--repeats R] [--out FILE.md] */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "embree_compat.h"
#include "estimator.h"
#include "pvacc.h"
#include "sampling.h"

typedef struct terrain {
    float *vertices; /* object = world */
    uint32_t *triangles;
    uint32_t vertex_count, triangle_count;
} terrain;

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double height(double x, double y)
{
    /* rolling hills and some sharp ridges on a 200 m x 200 m site */
    return 6 * sin(x / 17.0) * cos(y / 23.0) + 2.5 * sin(x / 3.1 + y / 4.3) + 0.8 * fabs(sin(x * 0.9) * cos(y * 1.1)) +
           4 * exp(-((x - 120) * (x - 120) + (y - 80) * (y - 80)) / 200.0);
}

static terrain make_terrain(uint32_t side)
{
    terrain t;
    t.vertex_count = side * side;
    t.triangle_count = 2 * (side - 1) * (side - 1);
    t.vertices = malloc(sizeof(float) * 3 * t.vertex_count);
    t.triangles = malloc(sizeof(uint32_t) * 3 * t.triangle_count);
    for (uint32_t j = 0; j < side; ++j)
        for (uint32_t i = 0; i < side; ++i) {
            double x = 200.0 * i / (side - 1), y = 200.0 * j / (side - 1);
            float *v = t.vertices + 3 * (size_t)(j * side + i);
            v[0] = (float)x, v[1] = (float)y, v[2] = (float)height(x, y);
        }
    size_t k = 0;
    for (uint32_t j = 0; j + 1 < side; ++j)
        for (uint32_t i = 0; i + 1 < side; ++i) {
            uint32_t a = j * side + i, b = a + 1, c = a + side, d = c + 1;
            uint32_t *tri = t.triangles + 3 * k;
            tri[0] = a, tri[1] = b, tri[2] = d, tri[3] = a, tri[4] = d, tri[5] = c;
            k += 2;
        }
    return t;
}

typedef struct ray_set {
    struct RTCRay8 *packets;
    int (*valid)[8];
    size_t packet_count, ray_count;
    struct RTCRay *singles;
} ray_set;

typedef struct trace_task {
    RTCScene scene;
    const ray_set *rays;
    size_t first, last; /* packet range */
    int single;
    uint64_t unoccluded;
} trace_task;

static void *trace(void *argument)
{
    trace_task *task = argument;
    pv_occluded_args args;
    pv_occluded_args_init(&args);
    uint64_t open = 0;
    if (task->single) {
        for (size_t i = task->first; i < task->last; ++i) {
            struct RTCRay ray = task->rays->singles[i];
            PV_OCCLUDED1(task->scene, &args, &ray);
            open += ray.tfar >= 0;
        }
    } else {
        for (size_t p = task->first; p < task->last; ++p) {
            struct RTCRay8 packet = task->rays->packets[p];
            PV_OCCLUDED8(task->rays->valid[p], task->scene, &args, &packet);
            for (int k = 0; k < 8; ++k) open += task->rays->valid[p][k] && packet.tfar[k] >= 0;
        }
    }
    task->unoccluded = open;
    return NULL;
}

static double run_raw(RTCScene scene, const ray_set *rays, int threads, int single, uint64_t *unoccluded)
{
    pthread_t ids[64];
    trace_task tasks[64];
    size_t total = single ? rays->ray_count : rays->packet_count;
    double start = now();
    for (int t = 0; t < threads; ++t) {
        tasks[t] = (trace_task){scene, rays, total * t / threads, total * (t + 1) / threads, single, 0};
        pthread_create(&ids[t], NULL, trace, &tasks[t]);
    }
    *unoccluded = 0;
    for (int t = 0; t < threads; ++t) {
        pthread_join(ids[t], NULL);
        *unoccluded += tasks[t].unoccluded;
    }
    return now() - start;
}

typedef struct engine_run {
    double seconds, create_seconds, mean_stderr, unoccluded;
    uint64_t rays;
} engine_run;

/* One whole job: created (checking, copying, ordering the points) and run. */
static engine_run run_engine(pvacc_context *context, const pvacc_scene *scene, const pvacc_sky *sky,
                             const pvacc_points *points, const pvacc_settings *settings, uint32_t directions)
{
    engine_run out = {0, 0, 0, 0, 0};
    pvacc_job *job;
    double t0 = now();
    pvacc_job_create(context, scene, sky, points, settings, &job);
    out.create_seconds = now() - t0;
    pvacc_job_run(job);
    out.seconds = now() - t0;
    pvacc_job_stats stats;
    pvacc_job_get_stats(job, &stats);
    out.rays = stats.sky_rays;
    size_t n = points->count;
    double *acc = malloc(sizeof(double) * n), *stderr_ = malloc(sizeof(double) * n);
    pvacc_job_get_point_results(job, acc, stderr_, NULL, NULL, NULL);
    for (size_t i = 0; i < n; ++i) {
        out.unoccluded += acc[i] * directions; /* without bounds: the count of unoccluded rays */
        out.mean_stderr += stderr_[i] / n;
    }
    free(acc);
    free(stderr_);
    pvacc_job_destroy(job);
    return out;
}

static int compare(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, n, sizeof *v, compare);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char **argv)
{
    size_t point_count = 100000;
    uint32_t samples = 64, side = 708;
    int threads = (int)sysconf(_SC_NPROCESSORS_ONLN), repeats = 5;
    const char *out = NULL;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--points")) point_count = strtoull(argv[i + 1], NULL, 10);
        else if (!strcmp(argv[i], "--samples")) samples = (uint32_t)strtoul(argv[i + 1], NULL, 10);
        else if (!strcmp(argv[i], "--threads")) threads = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--repeats")) repeats = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--grid")) side = (uint32_t)strtoul(argv[i + 1], NULL, 10);
        else if (!strcmp(argv[i], "--out")) out = argv[i + 1];
    }
    if (threads < 1 || threads > 64) threads = 2;
    if (repeats < 1 || repeats > 50) repeats = 5;
    terrain t = make_terrain(side);
    fprintf(stderr, "terrain: %u triangles; %zu points x %u samples; %d threads\n", t.triangle_count, point_count,
            samples, threads);

    /* points: centroids of pseudo-random triangles, with their face normals */
    double *positions = malloc(sizeof(double) * 3 * point_count), *normals = malloc(sizeof(double) * 3 * point_count);
    double *sizes = malloc(sizeof(double) * point_count);
    for (size_t i = 0; i < point_count; ++i) {
        uint32_t tri = (uint32_t)(pv_mix64(i) % t.triangle_count);
        const float *a = t.vertices + 3 * t.triangles[3 * tri], *b = t.vertices + 3 * t.triangles[3 * tri + 1],
                    *c = t.vertices + 3 * t.triangles[3 * tri + 2];
        double e1[3], e2[3];
        for (int k = 0; k < 3; ++k) {
            positions[3 * i + k] = ((double)a[k] + b[k] + c[k]) / 3;
            e1[k] = (double)b[k] - a[k], e2[k] = (double)c[k] - a[k];
        }
        double *n = normals + 3 * i;
        n[0] = e1[1] * e2[2] - e1[2] * e2[1], n[1] = e1[2] * e2[0] - e1[0] * e2[2], n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        sizes[i] = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    }

    /* the engine: the same scene without and with its occluder bounds */
    pvacc_context *context;
    pvacc_scene *plain, *scene;
    pvacc_sky *sky;
    uint32_t mesh;
    if (pvacc_context_create(&context) != PVACC_OK) return 1;
    double build_seconds = 0;
    for (int bounded = 0; bounded < 2; ++bounded) {
        pvacc_scene *built;
        double build_start = now();
        pvacc_scene_create(context, &built);
        pvacc_scene_add_mesh(built, "terrain", t.vertices, t.vertex_count, t.triangles, t.triangle_count, &mesh);
        pvacc_scene_add_instance(built, mesh, NULL, NULL);
        pvacc_scene_set_occluder_bounds(built, bounded);
        if (pvacc_scene_commit(built) != PVACC_OK) {
            fprintf(stderr, "%s\n", pvacc_context_last_error(context));
            return 1;
        }
        if (bounded) build_seconds = now() - build_start, scene = built;
        else plain = built;
    }
    uint64_t bounds_bytes = 0;
    pvacc_scene_get_occluder_bounds_bytes(scene, &bounds_bytes);
    pvacc_scene_info info;
    pvacc_scene_get_info(scene, &info);
    pvacc_sky_create_uniform(context, &sky);
    pvacc_points points = {point_count, positions, normals, NULL, NULL, sizes, 1};
    pvacc_settings settings;
    pvacc_settings_init(&settings);
    settings.sampler = PVACC_SAMPLER_COSINE_STRATIFIED;
    settings.samples = samples;
    settings.seed = 2026;
    settings.threads = (uint32_t)threads;

    /* the same rays, for raw Embree: mirror of estimator.c for this sampler
     * (uniform sky, black ground: directions below the horizon are not traced;
     * packets fill across the batches of a group of PV_GROUP batches) */
    settings.extreme_refinement = 0; /* the main pass only, on both sides */
    uint32_t batch = pv_batch_size(samples, PV_MIN_BATCHES, PV_STRATIFIED_CAP);
    uint32_t batches = (samples + batch - 1) / batch;
    size_t max_packets = point_count * (((size_t)batches * batch + 7) / 8 + (batches + PV_GROUP - 1) / PV_GROUP);
    ray_set rays = {aligned_alloc(32, sizeof(struct RTCRay8) * max_packets),
                    aligned_alloc(32, sizeof(int[8]) * max_packets) /* Embree needs 32-byte aligned masks */, 0, 0,
                    NULL};
    rays.singles = malloc(sizeof(struct RTCRay) * point_count * batches * batch);
    for (size_t i = 0; i < point_count; ++i) {
        double *nn = normals + 3 * i, l = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
        double n[3] = {nn[0] / l, nn[1] / l, nn[2] / l}, tt[3], bb[3], rel[3];
        pv_basis(n, tt, bb);
        for (int k = 0; k < 3; ++k) rel[k] = positions[3 * i + k] - info.center[k];
        float origin[3];
        pv_ray_origin(rel, n, sizes[i], origin);
        uint64_t point_seed = pv_hash3(settings.seed ^ pv_mix64(0), i, 0x9e3779b9ull);
        int lane = 8;
        for (uint32_t r = 0; r < batches; ++r) {
            uint64_t batch_seed = pv_hash3(point_seed, r, 0x5ca1ab1eull);
            for (uint32_t k = 0; k < batch; ++k) {
                double u, v, local[3], d[3];
                pv_owen_sobol2(k, batch_seed, &u, &v);
                pv_cosine_local(u, v, local);
                pv_to_world(local, tt, bb, n, d);
                if (d[2] <= 0) continue;
                if (lane == 8) {
                    struct RTCRay8 *p = &rays.packets[rays.packet_count];
                    memset(p, 0, sizeof *p);
                    memset(rays.valid[rays.packet_count], 0, sizeof(int[8]));
                    rays.packet_count++;
                    lane = 0;
                }
                struct RTCRay8 *p = &rays.packets[rays.packet_count - 1];
                p->org_x[lane] = origin[0], p->org_y[lane] = origin[1], p->org_z[lane] = origin[2];
                p->dir_x[lane] = (float)d[0], p->dir_y[lane] = (float)d[1], p->dir_z[lane] = (float)d[2];
                p->tnear[lane] = 0, p->tfar[lane] = INFINITY, p->mask[lane] = 0xFFFFFFFFu;
                rays.valid[rays.packet_count - 1][lane] = -1;
                struct RTCRay *s = &rays.singles[rays.ray_count++];
                memset(s, 0, sizeof *s);
                s->org_x = origin[0], s->org_y = origin[1], s->org_z = origin[2];
                s->dir_x = (float)d[0], s->dir_y = (float)d[1], s->dir_z = (float)d[2];
                s->tfar = INFINITY, s->mask = 0xFFFFFFFFu;
                lane++;
            }
            if ((r + 1) % PV_GROUP == 0) lane = 8; /* the engine flushes at the end of each group */
        }
    }
    /* raw Embree on the engine's own Embree scene is not reachable through the
     * public API, so build an identical one: same re-centred float vertices,
     * same flags and build quality. */
    RTCDevice device = rtcNewDevice("verbose=0");
    RTCScene raw = rtcNewScene(device);
    rtcSetSceneFlags(raw, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(raw, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *v = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, t.vertex_count);
    uint32_t *ix = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, t.triangle_count);
    for (size_t k = 0; k < 3 * (size_t)t.vertex_count; ++k) v[k] = (float)((double)t.vertices[k] - info.center[k % 3]);
    memcpy(ix, t.triangles, sizeof(uint32_t) * 3 * t.triangle_count);
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(raw, geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(raw);

    double *raw8 = malloc(sizeof(double) * repeats), *raw1 = malloc(sizeof(double) * repeats);
    double *engine = malloc(sizeof(double) * repeats), *ratio = malloc(sizeof(double) * repeats);
    double *bounded = malloc(sizeof(double) * repeats), *bounded_ratio = malloc(sizeof(double) * repeats);
    double *create = malloc(sizeof(double) * repeats);
    uint64_t open8 = 0, open1 = 0;
    engine_run plain_run = {0, 0, 0, 0, 0}, bounded_run = plain_run;
    for (int r = 0; r < repeats; ++r) { /* interleaved, so drifts hit every side alike */
        raw8[r] = run_raw(raw, &rays, threads, 0, &open8);
        raw1[r] = run_raw(raw, &rays, threads, 1, &open1);
        plain_run = run_engine(context, plain, sky, &points, &settings, batches * batch);
        bounded_run = run_engine(context, scene, sky, &points, &settings, batches * batch);
        engine[r] = plain_run.seconds, create[r] = plain_run.create_seconds, bounded[r] = bounded_run.seconds;
        ratio[r] = raw8[r] / engine[r]; /* same ray count: rate ratio = time ratio */
        bounded_ratio[r] = raw8[r] / bounded[r];
    }
    const uint64_t engine_rays = plain_run.rays;
    const double engine_open = plain_run.unoccluded;
    int same = engine_rays == rays.ray_count && (uint64_t)llround(engine_open) == open8 && open1 == open8;
    double m8 = median(raw8, repeats), m1 = median(raw1, repeats), me = median(engine, repeats);
    double mr = median(ratio, repeats), mc = median(create, repeats);
    double mb = median(bounded, repeats), mbr = median(bounded_ratio, repeats);
    char table[4096];
    snprintf(table, sizeof table,
             "| path | rays | median time (s) | rays/s | mean texel sigma | time relative to raw rtcOccluded8 |\n"
             "|---|---:|---:|---:|---:|---:|\n"
             "| raw Embree `rtcOccluded1`, rays from memory | %zu | %.3f | %.3g | | %.3f |\n"
             "| raw Embree `rtcOccluded8`, rays from memory | %zu | %.3f | %.3g | | 1.000 |\n"
             "| pvacc engine, occluder bounds off (job create + run: checks, sampling, packets, statistics) | %llu | %.3f "
             "| %.3g | %.4f | **%.3f** |\n"
             "| pvacc engine, occluder bounds on (the default) | %llu | %.3f | %.3g | %.4f | **%.3f** |\n",
             rays.ray_count, m1, rays.ray_count / m1, m8 / m1, rays.ray_count, m8, rays.ray_count / m8,
             (unsigned long long)engine_rays, me, engine_rays / me, plain_run.mean_stderr, mr,
             (unsigned long long)bounded_run.rays, mb, bounded_run.rays / mb, bounded_run.mean_stderr, mbr);
    printf("%s", table);

    /* Bounds off and on across sample counts, on a tenth of the points: the
     * bounds' classification costs the same at any count, their exact part
     * cuts the variance by a factor g; at equal error the engine without
     * them needs g times the samples (time scales with samples). */
    char sweep[4096];
    int used = snprintf(sweep, sizeof sweep,
                        "| samples | bounds off: s | sigma | bounds on: s | sigma | variance ratio g | speed-up at "
                        "equal error |\n|---:|---:|---:|---:|---:|---:|---:|\n");
    pvacc_points few = points;
    few.count = point_count / 10 ? point_count / 10 : point_count;
    const uint32_t sweep_samples[] = {64, 256, 1024, 4096};
    for (int k = 0; k < 4; ++k) {
        pvacc_settings swept = settings;
        swept.samples = sweep_samples[k];
        uint32_t sb = pv_batch_size(swept.samples, PV_MIN_BATCHES, PV_STRATIFIED_CAP);
        uint32_t directions = (swept.samples + sb - 1) / sb * sb;
        double off[3], on[3];
        engine_run a = {0, 0, 0, 0, 0}, c = a;
        for (int r = 0; r < 3; ++r) {
            a = run_engine(context, plain, sky, &few, &swept, directions);
            c = run_engine(context, scene, sky, &few, &swept, directions);
            off[r] = a.seconds, on[r] = c.seconds;
        }
        double t_off = median(off, 3), t_on = median(on, 3);
        double g = (a.mean_stderr * a.mean_stderr) / (c.mean_stderr * c.mean_stderr);
        used += snprintf(sweep + used, sizeof sweep - (size_t)used, "| %u | %.3f | %.4f | %.3f | %.4f | %.2f | %.2fx |\n",
                         swept.samples, t_off, a.mean_stderr, t_on, c.mean_stderr, g, t_off * g / t_on);
    }
    printf("%zu points:\n%s", few.count, sweep);
    printf("same rays: %s (rays %zu vs %llu, unoccluded %llu vs %.0f)\n", same ? "yes" : "NO", rays.ray_count,
           (unsigned long long)engine_rays, (unsigned long long)open8, engine_open);
    if (out) {
        FILE *f = fopen(out, "w");
        if (!f) {
            perror(out);
            return 1;
        }
        fprintf(f, "# Engine throughput against raw Embree\n\n");
        fprintf(f, "Generated by `bench/run_bench.sh` (`pvacc_bench`); every figure below was measured in the run "
                   "that wrote this file.\n\n");
        fprintf(f, "- Scene: height-field terrain, %u triangles (%llu stored), 200 m x 200 m; build %.2f s with the "
                   "occluder bounds (%.1f MB).\n",
                t.triangle_count, (unsigned long long)info.stored_triangle_count, build_seconds, bounds_bytes / 1e6);
        fprintf(f, "- Work: %zu PV points (centroids of terrain triangles) x %u cosine-weighted stratified samples, "
                   "uniform sky, black ground (directions below the horizon cost no ray).\n",
                point_count, samples);
        fprintf(f, "- %d threads on both sides; %d interleaved repetitions, medians shown; ratio = median of the "
                   "per-repetition ratios.\n",
                threads, repeats);
        fprintf(f, "- Same rays: %s (the raw side regenerates the rays of the engine without bounds; %zu rays, %llu "
                   "unoccluded on both sides).  With its bounds the engine traces other rays: none where they "
                   "prove the sky open (that light is integrated exactly), all %u samples above the horizon.\n",
                same ? "verified" : "NOT verified", rays.ray_count, (unsigned long long)open8, samples);
        fprintf(f, "- Embree %s, %s.\n\n", RTC_VERSION_STRING, pvacc_version_string());
        fprintf(f, "%s\nOf the engine's median time, %.3f s is `pvacc_job_create` (checking, copying and ordering "
                   "the %zu points).\n\nPer-repetition ratio raw8/engine: ", table, mc, point_count);
        for (int r = 0; r < repeats; ++r) fprintf(f, "%.3f%s", ratio[r], r + 1 < repeats ? ", " : "\n");
        fprintf(f, "\nPer-repetition ratio raw8/engine with bounds: ");
        for (int r = 0; r < repeats; ++r) fprintf(f, "%.3f%s", bounded_ratio[r], r + 1 < repeats ? ", " : "\n");
        fprintf(f, "\n## The bounds across sample counts\n\n%zu of the points, the same sampler; medians of 3 interleaved "
                   "runs.  sigma: the mean reported texel error bar; g: the variance ratio off / on; speed-up at equal "
                   "error: the time the engine without bounds needs for the same error (g times its samples) over the "
                   "time with them.  A point's classification that would cost more work than 32 units per ray its "
                   "estimate may trace stops and proves nothing (csrc/estimator.c): at few samples the bounds then "
                   "only keep the samples above the horizon.\n\n%s",
                few.count, sweep);
        fclose(f);
    }
    rtcReleaseScene(raw);
    rtcReleaseDevice(device);
    pvacc_sky_destroy(sky);
    pvacc_scene_destroy(scene);
    pvacc_scene_destroy(plain);
    pvacc_context_destroy(context);
    return same ? 0 : 2;
}
