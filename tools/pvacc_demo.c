/* pvacc_demo - computes Acc for a built-in scene with the native engine alone
 * (no Blender): a 1 m x 1 m PV cell at the bottom of a 1 m deep black well, an
 * open panel tilted 60 degrees, and a panel beside a long wall, under the
 * uniform dome and a CIE clear sky; prints each cell next to its closed form.
 *
 * usage: pvacc_demo [samples] [seed] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "pvacc.h"

#define CHECK(call)                                                                          \
    do {                                                                                     \
        pvacc_status s_ = (call);                                                            \
        if (s_ != PVACC_OK) {                                                                \
            fprintf(stderr, "pvacc_demo: %s: %s\n", #call, pvacc_context_last_error(context)); \
            return 1;                                                                        \
        }                                                                                    \
    } while (0)

enum { G = 24, PER_CELL = G * G, CELLS = 3 };

static double hottel(double a, double b, double c)
{
    double x = a / c, y = b / c, x2 = x * x, y2 = y * y;
    return 2 / (M_PI * x * y) *
           (log(sqrt((1 + x2) * (1 + y2) / (1 + x2 + y2))) + x * sqrt(1 + y2) * atan(x / sqrt(1 + y2)) +
            y * sqrt(1 + x2) * atan(y / sqrt(1 + x2)) - x * atan(x) - y * atan(y));
}

int main(int argc, char **argv)
{
    uint32_t samples = argc > 1 ? (uint32_t)strtoul(argv[1], NULL, 10) : 512;
    uint64_t seed = argc > 2 ? strtoull(argv[2], NULL, 10) : 1;
    pvacc_context *context;
    if (pvacc_context_create(&context) != PVACC_OK) {
        fprintf(stderr, "pvacc_demo: cannot create a context (Embree missing?)\n");
        return 1;
    }
    printf("pvacc %s\n", pvacc_version_string());
    pvacc_scene *scene;
    CHECK(pvacc_scene_create(context, &scene));
    /* well: floor [0,1]^2, walls 1 m high */
    const float well_v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
    const uint32_t well_t[] = {0, 1, 2, 0, 2, 3, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    /* a 40 m long, 0.577 m high wall 1 m north of the third panel (30 deg elevation) */
    const float wall_v[] = {-20, 11, 0, 20, 11, 0, 20, 11, 0.57735027f, -20, 11, 0.57735027f};
    const uint32_t wall_t[] = {0, 1, 2, 0, 2, 3};
    uint32_t mesh;
    CHECK(pvacc_scene_add_mesh(scene, "well", well_v, 8, well_t, 10, &mesh));
    CHECK(pvacc_scene_add_instance(scene, mesh, NULL, NULL));
    CHECK(pvacc_scene_add_mesh(scene, "wall", wall_v, 4, wall_t, 2, &mesh));
    CHECK(pvacc_scene_add_instance(scene, mesh, NULL, NULL));
    CHECK(pvacc_scene_commit(scene));

    static double positions[3 * PER_CELL * CELLS], normals[3 * PER_CELL * CELLS], weights[PER_CELL * CELLS];
    static double sizes[PER_CELL * CELLS];
    static uint32_t cells[PER_CELL * CELLS];
    const double tilt = 60 * M_PI / 180;
    for (int c = 0; c < CELLS; ++c)
        for (int i = 0; i < PER_CELL; ++i) {
            int k = c * PER_CELL + i;
            double u = (i % G + 0.5) / G, v = (i / G + 0.5) / G;
            double *p = positions + 3 * k, *n = normals + 3 * k;
            if (c == 0) { /* well floor */
                p[0] = u, p[1] = v, p[2] = 0, n[0] = 0, n[1] = 0, n[2] = 1;
            } else if (c == 1) { /* free panel tilted 60 deg to the south, 5 m east */
                p[0] = 5 + u, p[1] = -v * cos(tilt), p[2] = v * sin(tilt), n[0] = 0, n[1] = -sin(tilt), n[2] = cos(tilt);
            } else { /* 10 cm panel 1 m south of the wall's foot */
                p[0] = 0.1 * u - 0.05, p[1] = 10 - 0.05 + 0.1 * v, p[2] = 0, n[0] = 0, n[1] = 0, n[2] = 1;
            }
            weights[k] = c == 2 ? 0.01 / PER_CELL : 1.0 / PER_CELL;
            sizes[k] = c == 2 ? 0.1 : 1.0;
            cells[k] = (uint32_t)c;
        }
    pvacc_points points = {PER_CELL * CELLS, positions, normals, weights, cells, sizes, CELLS};
    const char *names[CELLS] = {"cell in a 1x1x1 well", "open panel, 60 deg tilt", "panel by a 30 deg wall"};
    const double exact[CELLS] = {hottel(1, 1, 1), (1 + cos(tilt)) / 2, (1 + cos(30 * M_PI / 180)) / 2};

    for (int sky_kind = 0; sky_kind < 2; ++sky_kind) {
        pvacc_sky *sky;
        if (sky_kind == 0)
            CHECK(pvacc_sky_create_uniform(context, &sky));
        else
            CHECK(pvacc_sky_create_cie(context, 12, 35, 180, &sky));
        pvacc_settings settings;
        pvacc_settings_init(&settings);
        settings.samples = samples;
        settings.seed = seed;
        pvacc_job *job;
        CHECK(pvacc_job_create(context, scene, sky, &points, &settings, &job));
        CHECK(pvacc_job_run(job));
        pvacc_cell_result r[CELLS];
        pvacc_job_stats stats;
        CHECK(pvacc_job_get_cell_results(job, r));
        CHECK(pvacc_job_get_stats(job, &stats));
        printf("\n%s, %u samples per point, %llu rays in %.3f s\n",
               sky_kind ? "CIE type 12 clear sky, sun 35 deg altitude, south" : "uniform dome, black ground", samples,
               (unsigned long long)(stats.sky_rays + stats.ground_rays + stats.sun_rays), stats.seconds);
        printf("%-26s %9s %9s %7s %7s %7s %7s %8s%s\n", "cell", "Acc mean", "+- 1 se", "min", "max", "min/max",
               "MAD/G", "SF mean", sky_kind ? "" : "   closed form");
        for (int c = 0; c < CELLS; ++c) {
            printf("%-26s %9.5f %9.5f %7.4f %7.4f %7.4f %7.3f %8.4f", names[c], r[c].acc_mean, r[c].acc_mean_stderr,
                   r[c].acc_min, r[c].acc_max, r[c].acc_min_over_max, r[c].mad_g, r[c].sf_mean);
            if (sky_kind == 0) printf("   %.5f%s", exact[c], c == 0 ? " (Hottel)" : "");
            printf("\n");
        }
        pvacc_job_destroy(job);
        pvacc_sky_destroy(sky);
    }
    pvacc_scene_destroy(scene);
    pvacc_context_destroy(context);
    return 0;
}
