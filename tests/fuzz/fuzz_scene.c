/* fuzz_scene.c - the scene API (add_mesh, add_instance, commit, get_info) on
 * arbitrary meshes and transforms, then one short job on whatever committed. */
#include <stdlib.h>

#include "fuzz_input.h"
#include "pvacc.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input in = {data, size};
    static pvacc_context *ctx; /* one Embree device for the whole run */
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    pvacc_scene *scene;
    if (pvacc_scene_create(ctx, &scene) != PVACC_OK) {
        return 0;
    }
    const int raw = fuzz_u8(&in) & 1;
    int committed = 0;
    uint32_t meshes = 0;
    for (int op = 0; op < 24 && in.size; ++op) {
        switch (fuzz_u8(&in) % 4) {
        case 0: {
            uint32_t nv = fuzz_u8(&in) % 33, nt = fuzz_u8(&in) % 33;
            float vertices[3 * 32];
            uint32_t triangles[3 * 32];
            for (uint32_t k = 0; k < 3 * nv; ++k) vertices[k] = (float)fuzz_coordinate(&in, raw);
            for (uint32_t k = 0; k < 3 * nt; ++k) triangles[k] = fuzz_u8(&in) % (nv + 1); /* nv: out of range */
            uint32_t id;
            if (pvacc_scene_add_mesh(scene, (op & 1) ? "m" : NULL, nv ? vertices : NULL, nv, nt ? triangles : NULL,
                                     nt, &id) == PVACC_OK)
                meshes++;
            break;
        }
        case 1: {
            uint32_t id = fuzz_u8(&in) % (meshes + 2);
            double m[12];
            int identity = fuzz_u8(&in) & 1;
            for (int k = 0; k < 12; ++k) m[k] = fuzz_coordinate(&in, raw);
            pvacc_scene_add_instance(scene, id, identity ? NULL : m, NULL);
            break;
        }
        case 2:
            if (pvacc_scene_commit(scene) == PVACC_OK) committed = 1;
            break;
        default: {
            pvacc_scene_info info;
            pvacc_scene_get_info(scene, &info);
        }
        }
    }
    if (!committed && pvacc_scene_commit(scene) == PVACC_OK) committed = 1;
    pvacc_sky *sky;
    if (committed && pvacc_sky_create_uniform(ctx, &sky) == PVACC_OK) {
        double positions[3 * 4], normals[3 * 4];
        for (int k = 0; k < 12; ++k) positions[k] = fuzz_coordinate(&in, raw), normals[k] = fuzz_coordinate(&in, 0);
        pvacc_points points = {4, positions, normals, NULL, NULL, NULL, 1};
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = 16;
        settings.threads = 1;
        settings.extreme_refinement = 2;
        pvacc_job *job;
        if (pvacc_job_create(ctx, scene, sky, &points, &settings, &job) == PVACC_OK) {
            double acc[4];
            if (pvacc_job_run(job) == PVACC_OK) pvacc_job_get_point_results(job, acc, NULL, NULL, NULL, NULL);
            pvacc_job_destroy(job);
        }
        pvacc_sky_destroy(sky);
    }
    pvacc_scene_destroy(scene);
    return 0;
}
