/* scene.c - occluder meshes and their placements, re-centred in double
 * precision and handed to Embree. */
#include "scene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct pv_mesh {
    char name[96];
    float *vertices;     /* object space; freed after commit unless the bounds use them */
    uint32_t vertex_count;
    uint32_t *triangles; /* the same */
    uint32_t triangle_count;
    double lo[3], hi[3]; /* object-space bounds */
    uint32_t placements;
    RTCScene embree;     /* only for meshes placed more than once */
} pv_mesh;

typedef struct pv_instance {
    uint32_t mesh;
    double m[12];
} pv_instance;

struct pvacc_scene {
    pvacc_context *context;
    pv_mesh *meshes;
    uint32_t mesh_count, mesh_capacity;
    pv_instance *instances;
    uint32_t instance_count, instance_capacity;
    int committed;
    int bounds_off;                /* pvacc_scene_set_occluder_bounds(scene, 0) */
    pv_occluder_bounds *bounds;    /* built at commit */
    RTCScene root;
    double center[3];
    double half_extent;
    pvacc_scene_info info;
};

static const double identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};

RTCScene pv_scene_embree(const pvacc_scene *scene) { return scene->root; }
const pv_occluder_bounds *pv_scene_bounds(const pvacc_scene *scene) { return scene->bounds; }
int pv_scene_is_committed(const pvacc_scene *scene) { return scene->committed; }
void pv_scene_frame(const pvacc_scene *scene, double center[3], double *half_extent)
{
    memcpy(center, scene->center, sizeof scene->center);
    *half_extent = scene->half_extent;
}

pvacc_status pvacc_scene_create(pvacc_context *context, pvacc_scene **out_scene)
{
    if (!context || !out_scene) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_scene = NULL;
    pvacc_scene *scene = calloc(1, sizeof *scene);
    if (!scene) return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "out of memory creating a scene");
    scene->context = context;
    *out_scene = scene;
    return PVACC_OK;
}

void pvacc_scene_destroy(pvacc_scene *scene)
{
    if (!scene) return;
    for (uint32_t i = 0; i < scene->mesh_count; ++i) {
        free(scene->meshes[i].vertices);
        free(scene->meshes[i].triangles);
        if (scene->meshes[i].embree) rtcReleaseScene(scene->meshes[i].embree);
    }
    if (scene->root) rtcReleaseScene(scene->root);
    pv_occluder_bounds_destroy(scene->bounds);
    free(scene->meshes);
    free(scene->instances);
    free(scene);
}

static int grow(void **array, uint32_t *capacity, uint32_t needed, size_t element)
{
    if (needed <= *capacity) return 1;
    uint32_t next = *capacity ? *capacity * 2 : 16;
    while (next < needed) next *= 2;
    void *grown = realloc(*array, (size_t)next * element);
    if (!grown) return 0;
    *array = grown;
    *capacity = next;
    return 1;
}

pvacc_status pvacc_scene_add_mesh(pvacc_scene *scene, const char *name, const float *vertices,
                                  uint32_t vertex_count, const uint32_t *triangles,
                                  uint32_t triangle_count, uint32_t *out_mesh_id)
{
    if (!scene) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = scene->context;
    const char *label = name ? name : "(unnamed)";
    if (scene->committed)
        return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "mesh '%s': the scene is already committed", label);
    if ((vertex_count && !vertices) || (triangle_count && !triangles))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "mesh '%s': NULL vertex or triangle array", label);
    for (uint32_t v = 0; v < vertex_count; ++v)
        for (int k = 0; k < 3; ++k)
            if (!isfinite(vertices[3 * (size_t)v + k]))
                return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                               "mesh '%s': vertex %u has a non-finite coordinate (%c = %g)", label, v,
                               "xyz"[k], (double)vertices[3 * (size_t)v + k]);
    for (uint32_t t = 0; t < triangle_count; ++t)
        for (int k = 0; k < 3; ++k)
            if (triangles[3 * (size_t)t + k] >= vertex_count)
                return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                               "mesh '%s': triangle %u uses vertex index %u but the mesh has %u vertices",
                               label, t, triangles[3 * (size_t)t + k], vertex_count);
    if (!grow((void **)&scene->meshes, &scene->mesh_capacity, scene->mesh_count + 1, sizeof(pv_mesh)))
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "mesh '%s': out of memory", label);
    pv_mesh mesh;
    memset(&mesh, 0, sizeof mesh);
    snprintf(mesh.name, sizeof mesh.name, "%s", label);
    mesh.vertex_count = vertex_count;
    mesh.triangle_count = triangle_count;
    mesh.vertices = malloc(sizeof(float) * 3 * (size_t)(vertex_count ? vertex_count : 1));
    mesh.triangles = malloc(sizeof(uint32_t) * 3 * (size_t)(triangle_count ? triangle_count : 1));
    if (!mesh.vertices || !mesh.triangles) {
        free(mesh.vertices);
        free(mesh.triangles);
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "mesh '%s': out of memory", label);
    }
    if (vertex_count) memcpy(mesh.vertices, vertices, sizeof(float) * 3 * (size_t)vertex_count);
    if (triangle_count) memcpy(mesh.triangles, triangles, sizeof(uint32_t) * 3 * (size_t)triangle_count);
    /* Bounds over the vertices that triangles use: stray vertices cannot shade. */
    for (int k = 0; k < 3; ++k) {
        mesh.lo[k] = INFINITY;
        mesh.hi[k] = -INFINITY;
    }
    for (size_t i = 0; i < 3 * (size_t)triangle_count; ++i) {
        const float *p = vertices + 3 * (size_t)triangles[i];
        for (int k = 0; k < 3; ++k) {
            if (p[k] < mesh.lo[k]) mesh.lo[k] = p[k];
            if (p[k] > mesh.hi[k]) mesh.hi[k] = p[k];
        }
    }
    scene->meshes[scene->mesh_count] = mesh;
    if (out_mesh_id) *out_mesh_id = scene->mesh_count;
    scene->mesh_count++;
    return PVACC_OK;
}

pvacc_status pvacc_scene_add_instance(pvacc_scene *scene, uint32_t mesh_id, const double *transform,
                                      uint32_t *out_instance_id)
{
    if (!scene) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = scene->context;
    if (scene->committed)
        return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "instance of mesh %u: the scene is already committed", mesh_id);
    if (mesh_id >= scene->mesh_count)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "instance: unknown mesh id %u (the scene has %u meshes)",
                       mesh_id, scene->mesh_count);
    const double *m = transform ? transform : identity;
    for (int k = 0; k < 12; ++k)
        if (!isfinite(m[k]))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                           "instance of mesh '%s': transform element %d is not finite (%g)",
                           scene->meshes[mesh_id].name, k, m[k]);
    if (!grow((void **)&scene->instances, &scene->instance_capacity, scene->instance_count + 1,
              sizeof(pv_instance)))
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "instance: out of memory");
    pv_instance *instance = &scene->instances[scene->instance_count];
    instance->mesh = mesh_id;
    memcpy(instance->m, m, sizeof instance->m);
    if (out_instance_id) *out_instance_id = scene->instance_count;
    scene->instance_count++;
    return PVACC_OK;
}

static void transform_point(const double m[12], const double p[3], double out[3])
{
    for (int r = 0; r < 3; ++r) out[r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
}

static pvacc_status embree_failure(pvacc_scene *scene, const char *what)
{
    pvacc_context *ctx = scene->context;
    return pv_fail(ctx, PVACC_ERROR_EMBREE, "%s: %s", what,
                   ctx->embree_error[0] ? ctx->embree_error : "Embree failed (out of memory?)");
}

/* A triangle geometry holding vertices already placed (relative to the centre). */
static RTCGeometry new_triangle_geometry(pvacc_scene *scene, const pv_mesh *mesh, const double *m)
{
    RTCGeometry geometry = rtcNewGeometry(scene->context->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!geometry) return NULL;
    float *vertices = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                              3 * sizeof(float), mesh->vertex_count);
    uint32_t *triangles = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                  3 * sizeof(uint32_t), mesh->triangle_count);
    if (!vertices || !triangles) {
        rtcReleaseGeometry(geometry);
        return NULL;
    }
    for (uint32_t v = 0; v < mesh->vertex_count; ++v) {
        const float *src = mesh->vertices + 3 * (size_t)v;
        if (m) {
            double local[3] = {src[0], src[1], src[2]}, world[3];
            transform_point(m, local, world);
            for (int k = 0; k < 3; ++k) vertices[3 * (size_t)v + k] = (float)(world[k] - scene->center[k]);
        } else {
            memcpy(vertices + 3 * (size_t)v, src, 3 * sizeof(float));
        }
    }
    memcpy(triangles, mesh->triangles, 3 * sizeof(uint32_t) * (size_t)mesh->triangle_count);
    rtcCommitGeometry(geometry);
    return geometry;
}

/* Embree traces an instance in its local space through the inverse
 * transform: a singular or nearly singular one (a zero scale, an object
 * squashed flat) gives invalid rays.  Such placements are flattened instead:
 * their world-space copy is exact whatever the transform. */
static int needs_flattening(const double m[12])
{
    const double *r0 = m, *r1 = m + 4, *r2 = m + 8;
    double det = r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0]) +
                 r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]);
    double scale = 1;
    for (int c = 0; c < 3; ++c) scale *= sqrt(m[c] * m[c] + m[4 + c] * m[4 + c] + m[8 + c] * m[8 + c]);
    return !(fabs(det) > 1e-6 * scale);
}

/* Returns the first instance whose placed bounds reach beyond
 * PVACC_MAX_COORDINATE (Embree traces in float), or UINT32_MAX if none. */
static uint32_t compute_frame(pvacc_scene *scene)
{
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (uint32_t i = 0; i < scene->instance_count; ++i) {
        const pv_instance *instance = &scene->instances[i];
        const pv_mesh *mesh = &scene->meshes[instance->mesh];
        if (!mesh->triangle_count) continue;
        for (int corner = 0; corner < 8; ++corner) {
            double p[3] = {corner & 1 ? mesh->hi[0] : mesh->lo[0], corner & 2 ? mesh->hi[1] : mesh->lo[1],
                           corner & 4 ? mesh->hi[2] : mesh->lo[2]};
            double w[3];
            transform_point(instance->m, p, w);
            for (int k = 0; k < 3; ++k) {
                if (!(fabs(w[k]) <= PVACC_MAX_COORDINATE)) return i;
                if (w[k] < lo[k]) lo[k] = w[k];
                if (w[k] > hi[k]) hi[k] = w[k];
            }
        }
    }
    scene->half_extent = 0;
    for (int k = 0; k < 3; ++k) {
        if (lo[k] > hi[k]) { /* no geometry */
            scene->center[k] = 0;
            continue;
        }
        scene->center[k] = 0.5 * (lo[k] + hi[k]);
        if (0.5 * (hi[k] - lo[k]) > scene->half_extent) scene->half_extent = 0.5 * (hi[k] - lo[k]);
    }
    return UINT32_MAX;
}

/* The occluder bounds, from the meshes while their arrays are still here. */
static pvacc_status build_bounds(pvacc_scene *scene)
{
    pv_bounds_mesh *meshes = calloc(scene->mesh_count ? scene->mesh_count : 1, sizeof *meshes);
    pv_bounds_placement *placements =
        calloc(scene->instance_count ? scene->instance_count : 1, sizeof *placements);
    if (meshes && placements) {
        for (uint32_t i = 0; i < scene->mesh_count; ++i) {
            meshes[i].vertices = scene->meshes[i].vertices;
            meshes[i].triangles = scene->meshes[i].triangles;
            meshes[i].triangle_count = scene->meshes[i].triangle_count;
        }
        for (uint32_t i = 0; i < scene->instance_count; ++i) {
            const pv_instance *instance = &scene->instances[i];
            placements[i].mesh = instance->mesh;
            placements[i].transform = instance->m;
            placements[i].exact =
                scene->meshes[instance->mesh].placements <= 1 || needs_flattening(instance->m);
        }
        scene->bounds = pv_occluder_bounds_build(meshes, placements, scene->instance_count, scene->center);
    }
    free(meshes);
    free(placements);
    if (!scene->bounds) return pv_fail(scene->context, PVACC_ERROR_OUT_OF_MEMORY, "out of memory bounding the occluders");
    return PVACC_OK;
}

pvacc_status pvacc_scene_set_occluder_bounds(pvacc_scene *scene, int enabled)
{
    if (!scene) return PVACC_ERROR_INVALID_ARGUMENT;
    if (scene->committed)
        return pv_fail(scene->context, PVACC_ERROR_INVALID_STATE, "occluder bounds: the scene is already committed");
    scene->bounds_off = !enabled;
    return PVACC_OK;
}

pvacc_status pvacc_scene_get_occluder_bounds_bytes(const pvacc_scene *scene, uint64_t *out_bytes)
{
    if (!scene || !out_bytes) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!scene->committed)
        return pv_fail(scene->context, PVACC_ERROR_INVALID_STATE, "occluder bounds: the scene is not committed");
    *out_bytes = pv_occluder_bounds_bytes(scene->bounds);
    return PVACC_OK;
}

pvacc_status pvacc_scene_commit(pvacc_scene *scene)
{
    if (!scene) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = scene->context;
    if (scene->committed) return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "the scene is already committed");
    ctx->embree_error[0] = 0;
    long long bytes_before = atomic_load(&ctx->embree_bytes);
    uint32_t far = compute_frame(scene);
    if (far != UINT32_MAX)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                       "instance %u of mesh '%s' places vertices beyond %g (PVACC_MAX_COORDINATE)", far,
                       scene->meshes[scene->instances[far].mesh].name, PVACC_MAX_COORDINATE);
    memset(&scene->info, 0, sizeof scene->info);
    for (uint32_t i = 0; i < scene->instance_count; ++i)
        if (!needs_flattening(scene->instances[i].m)) scene->meshes[scene->instances[i].mesh].placements++;

    scene->root = rtcNewScene(ctx->device);
    if (!scene->root) return embree_failure(scene, "creating the scene");
    /* Robust traversal: no light leaks through shared edges. */
    rtcSetSceneFlags(scene->root, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene->root, RTC_BUILD_QUALITY_HIGH);

    for (uint32_t i = 0; i < scene->instance_count; ++i) {
        const pv_instance *instance = &scene->instances[i];
        pv_mesh *mesh = &scene->meshes[instance->mesh];
        scene->info.world_triangle_count += mesh->triangle_count;
        if (!mesh->triangle_count) continue;
        RTCGeometry geometry;
        if (mesh->placements <= 1 || needs_flattening(instance->m)) {
            geometry = new_triangle_geometry(scene, mesh, instance->m);
            if (!geometry) return embree_failure(scene, mesh->name);
            scene->info.flattened_instance_count++;
            scene->info.stored_triangle_count += mesh->triangle_count;
        } else {
            if (!mesh->embree) {
                mesh->embree = rtcNewScene(ctx->device);
                if (!mesh->embree) return embree_failure(scene, mesh->name);
                rtcSetSceneFlags(mesh->embree, RTC_SCENE_FLAG_ROBUST);
                rtcSetSceneBuildQuality(mesh->embree, RTC_BUILD_QUALITY_HIGH);
                RTCGeometry local = new_triangle_geometry(scene, mesh, NULL);
                if (!local) return embree_failure(scene, mesh->name);
                rtcAttachGeometry(mesh->embree, local);
                rtcReleaseGeometry(local);
                rtcCommitScene(mesh->embree);
                scene->info.stored_triangle_count += mesh->triangle_count;
            }
            geometry = rtcNewGeometry(ctx->device, RTC_GEOMETRY_TYPE_INSTANCE);
            if (!geometry) return embree_failure(scene, mesh->name);
            rtcSetGeometryInstancedScene(geometry, mesh->embree);
            float xfm[12];
            for (int r = 0; r < 3; ++r) {
                for (int c = 0; c < 3; ++c) xfm[4 * r + c] = (float)instance->m[4 * r + c];
                /* Translation relative to the centre, subtracted in double. */
                xfm[4 * r + 3] = (float)(instance->m[4 * r + 3] - scene->center[r]);
            }
            rtcSetGeometryTransform(geometry, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR, xfm);
            rtcCommitGeometry(geometry);
            scene->info.embree_instance_count++;
        }
        rtcAttachGeometry(scene->root, geometry);
        rtcReleaseGeometry(geometry);
    }
    rtcCommitScene(scene->root);
    if (ctx->embree_error[0]) return embree_failure(scene, "building the scene");
    if (!scene->bounds_off) {
        pvacc_status status = build_bounds(scene);
        if (status != PVACC_OK) return status;
    }
    /* Embree holds its own copies now; the bounds read the meshes' arrays. */
    for (uint32_t i = 0; !scene->bounds && i < scene->mesh_count; ++i) {
        free(scene->meshes[i].vertices);
        free(scene->meshes[i].triangles);
        scene->meshes[i].vertices = NULL;
        scene->meshes[i].triangles = NULL;
    }
    scene->info.mesh_count = scene->mesh_count;
    scene->info.instance_count = scene->instance_count;
    memcpy(scene->info.center, scene->center, sizeof scene->center);
    scene->info.half_extent = scene->half_extent;
    long long bytes = atomic_load(&ctx->embree_bytes) - bytes_before;
    scene->info.embree_bytes = bytes > 0 ? (uint64_t)bytes : 0;
    scene->committed = 1;
    return PVACC_OK;
}

pvacc_status pvacc_scene_get_info(const pvacc_scene *scene, pvacc_scene_info *out_info)
{
    if (!scene || !out_info) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!scene->committed)
        return pv_fail(scene->context, PVACC_ERROR_INVALID_STATE, "scene info: the scene is not committed");
    *out_info = scene->info;
    return PVACC_OK;
}
