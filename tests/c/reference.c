/* reference.c - see reference.h. */
#include "reference.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

double ref_corner_view_factor(double a, double b, double c)
{
    double x = a / c, y = b / c, sx = sqrt(1 + x * x), sy = sqrt(1 + y * y);
    return (x / sx * atan(y / sx) + y / sy * atan(x / sy)) / (2 * M_PI);
}

double ref_point_view_factor(double a, double b, double c, double x, double y)
{
    double sum = 0;
    const double w[2] = {x, a - x}, h[2] = {y, b - y};
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
            if (w[i] > 0 && h[j] > 0) sum += ref_corner_view_factor(w[i], h[j], c);
    return sum;
}

double ref_parallel_rectangles(double a, double b, double c)
{
    double x = a / c, y = b / c, x2 = x * x, y2 = y * y;
    double term = log(sqrt((1 + x2) * (1 + y2) / (1 + x2 + y2))) + x * sqrt(1 + y2) * atan(x / sqrt(1 + y2)) +
                  y * sqrt(1 + x2) * atan(y / sqrt(1 + x2)) - x * atan(x) - y * atan(y);
    return 2 / (M_PI * x * y) * term;
}

double ref_polygon_view_factor(const double p[3], const double n[3], const double *vertices, int count)
{
    double sum = 0;
    for (int i = 0; i < count; ++i) {
        const double *v0 = vertices + 3 * i, *v1 = vertices + 3 * ((i + 1) % count);
        double r0[3] = {v0[0] - p[0], v0[1] - p[1], v0[2] - p[2]}, r1[3] = {v1[0] - p[0], v1[1] - p[1], v1[2] - p[2]};
        double cr[3] = {r0[1] * r1[2] - r0[2] * r1[1], r0[2] * r1[0] - r0[0] * r1[2], r0[0] * r1[1] - r0[1] * r1[0]};
        double len = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
        if (len == 0) continue;
        double dot = r0[0] * r1[0] + r0[1] * r1[1] + r0[2] * r1[2];
        double gamma = atan2(len, dot);
        sum += gamma * (n[0] * cr[0] + n[1] * cr[1] + n[2] * cr[2]) / len;
    }
    return fabs(sum) / (2 * M_PI);
}

/* ISO 15469 parameters, typed in again from the standard's table. */
static const double cie[15][5] = {
    {4.0, -0.70, 0, -1.0, 0},      {4.0, -0.70, 2, -1.5, 0.15},   {1.1, -0.80, 0, -1.0, 0},
    {1.1, -0.80, 2, -1.5, 0.15},   {0.0, -1.00, 0, -1.0, 0},      {0.0, -1.00, 2, -1.5, 0.15},
    {0.0, -1.00, 5, -2.5, 0.30},   {0.0, -1.00, 10, -3.0, 0.45},  {-1.0, -0.55, 2, -1.5, 0.15},
    {-1.0, -0.55, 5, -2.5, 0.30},  {-1.0, -0.55, 10, -3.0, 0.45}, {-1.0, -0.32, 10, -3.0, 0.45},
    {-1.0, -0.32, 16, -3.0, 0.30}, {-1.0, -0.15, 16, -3.0, 0.30}, {-1.0, -0.15, 24, -2.8, 0.15},
};

void ref_sun_direction(double altitude_deg, double azimuth_deg, double out[3])
{
    double h = altitude_deg * M_PI / 180, az = azimuth_deg * M_PI / 180;
    out[0] = cos(h) * sin(az);
    out[1] = cos(h) * cos(az);
    out[2] = sin(h);
}

static double indicatrix(const double *p, double chi)
{
    return 1 + p[2] * (exp(p[3] * chi) - exp(p[3] * M_PI / 2)) + p[4] * cos(chi) * cos(chi);
}

double ref_cie_radiance(const void *sky, const double d[3])
{
    const ref_cie_sky *s = sky;
    const double *p = cie[s->type - 1];
    if (d[2] <= 0) return 0;
    double zenith = acos(fmin(1.0, d[2]));
    double gradation = 1 + p[0] * exp(p[1] / cos(zenith));
    double dot = d[0] * s->sun[0] + d[1] * s->sun[1] + d[2] * s->sun[2];
    double chi = acos(fmax(-1.0, fmin(1.0, dot)));
    double sun_zenith = acos(fmin(1.0, s->sun[2]));
    return indicatrix(p, chi) * gradation / (indicatrix(p, sun_zenith) * (1 + p[0] * exp(p[1])));
}

double ref_moon_spencer_radiance(const void *sky, const double d[3])
{
    (void)sky;
    return d[2] > 0 ? (1 + 2 * d[2]) / 3 : 0;
}

/* Gauss-Legendre on [-1, 1] by Golub-Welsch-free Newton iteration. */
static void gauss(int n, double *x, double *w)
{
    for (int i = 0; i < n; ++i) {
        double z = cos(M_PI * (i + 0.75) / (n + 0.5)), pp = 1;
        for (int it = 0; it < 100; ++it) {
            double p1 = 1, p2 = 0;
            for (int j = 1; j <= n; ++j) {
                double p3 = p2;
                p2 = p1;
                p1 = ((2.0 * j - 1) * z * p2 - (j - 1.0) * p3) / j;
            }
            pp = n * (z * p1 - p2) / (z * z - 1);
            double z1 = z;
            z = z1 - p1 / pp;
            if (fabs(z - z1) < 1e-15) break;
        }
        x[i] = z;
        w[i] = 2 / ((1 - z * z) * pp * pp);
    }
}

double ref_open_irradiance(ref_radiance_fn radiance, const void *sky, const double n[3], int order)
{
    /* Frame of n: polar angle t from n (cos t in [0,1]), azimuth around n,
     * 16 x 32 panels; the horizon z = 0 cuts the panels, so use many. */
    double *x = malloc(sizeof(double) * order), *w = malloc(sizeof(double) * order);
    gauss(order, x, w);
    double t[3], b[3];
    if (fabs(n[2]) < 0.9) {
        double up[3] = {0, 0, 1};
        t[0] = up[1] * n[2] - up[2] * n[1], t[1] = up[2] * n[0] - up[0] * n[2], t[2] = up[0] * n[1] - up[1] * n[0];
    } else {
        double east[3] = {1, 0, 0};
        t[0] = east[1] * n[2] - east[2] * n[1], t[1] = east[2] * n[0] - east[0] * n[2],
        t[2] = east[0] * n[1] - east[1] * n[0];
    }
    double tl = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    for (int k = 0; k < 3; ++k) t[k] /= tl;
    b[0] = n[1] * t[2] - n[2] * t[1], b[1] = n[2] * t[0] - n[0] * t[2], b[2] = n[0] * t[1] - n[1] * t[0];
    const int pm = 16, pa = 32;
    double sum = 0;
    for (int i = 0; i < pm; ++i)
        for (int a = 0; a < order; ++a) {
            double mu = (i + 0.5 * (x[a] + 1)) / pm, wm = w[a] * 0.5 / pm;
            double s = sqrt(fmax(0, 1 - mu * mu));
            for (int j = 0; j < pa; ++j)
                for (int c = 0; c < order; ++c) {
                    double phi = 2 * M_PI * (j + 0.5 * (x[c] + 1)) / pa, wp = w[c] * 0.5 * 2 * M_PI / pa;
                    double d[3];
                    for (int k = 0; k < 3; ++k) d[k] = mu * n[k] + s * (cos(phi) * t[k] + sin(phi) * b[k]);
                    if (d[2] > 0) sum += wm * wp * mu * radiance(sky, d);
                }
        }
    free(x);
    free(w);
    return sum;
}

static void check(pvacc_status status, pvacc_scene *scene, const char *what)
{
    if (status == PVACC_OK) return;
    fprintf(stderr, "reference: %s failed (%d)\n", what, (int)status);
    (void)scene;
    abort();
}

void ref_add_quad(pvacc_scene *scene, const char *name, const double c[4][3])
{
    float v[12];
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 3; ++k) v[3 * i + k] = (float)c[i][k];
    const uint32_t tris[6] = {0, 1, 2, 0, 2, 3};
    uint32_t mesh;
    check(pvacc_scene_add_mesh(scene, name, v, 4, tris, 2, &mesh), scene, "add quad");
    check(pvacc_scene_add_instance(scene, mesh, NULL, NULL), scene, "add instance");
}

void ref_floor_grid(int side, double *positions, double *normals)
{
    for (int i = 0; i < side * side; ++i) {
        positions[3 * i] = (i % side + 0.5) / side, positions[3 * i + 1] = (i / side + 0.5) / side;
        positions[3 * i + 2] = 0;
        normals[3 * i] = 0, normals[3 * i + 1] = 0, normals[3 * i + 2] = 1;
    }
}

pvacc_scene *ref_well_scene(pvacc_context *context, double a, double b, double c, double scale,
                            const double offset[3])
{
    pvacc_scene *scene;
    check(pvacc_scene_create(context, &scene), NULL, "scene create");
    /* Object-space geometry at unit scale; the instance transform scales and
     * moves it, in double precision. */
    const float v[] = {0, 0, 0, (float)a, 0, 0, (float)a, (float)b, 0, 0, (float)b, 0,
                       0, 0, (float)c, (float)a, 0, (float)c, (float)a, (float)b, (float)c, 0, (float)b, (float)c};
    const uint32_t tris[] = {0, 1, 2, 0, 2, 3,                /* floor */
                             0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, /* walls */
                             2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    uint32_t mesh;
    check(pvacc_scene_add_mesh(scene, "well", v, 8, tris, 10, &mesh), scene, "well mesh");
    double m[12] = {scale, 0, 0, offset ? offset[0] : 0, 0, scale, 0, offset ? offset[1] : 0,
                    0, 0, scale, offset ? offset[2] : 0};
    check(pvacc_scene_add_instance(scene, mesh, m, NULL), scene, "well instance");
    check(pvacc_scene_commit(scene), scene, "commit");
    return scene;
}

pvacc_status ref_run(pvacc_context *context, const pvacc_scene *scene, const pvacc_sky *sky,
                     const pvacc_points *points, const pvacc_settings *settings, double *acc, double *acc_stderr,
                     pvacc_cell_result *cells)
{
    pvacc_job *job;
    pvacc_status status = pvacc_job_create(context, scene, sky, points, settings, &job);
    if (status != PVACC_OK) return status;
    status = pvacc_job_run(job);
    if (status == PVACC_OK) status = pvacc_job_get_point_results(job, acc, acc_stderr, NULL, NULL, NULL);
    if (status == PVACC_OK && cells) status = pvacc_job_get_cell_results(job, cells);
    pvacc_job_destroy(job);
    return status;
}

/* ------------------------------------------------------ adaptive quadrature */

static const double kronrod_x[8] = {0.991455371120812639, 0.949107912342758525, 0.864864423359769073,
                                    0.741531185599394440, 0.586087235467691130, 0.405845151377397167,
                                    0.207784955007898468, 0.000000000000000000};
static const double kronrod_w[8] = {0.022935322010529225, 0.063092092629978553, 0.104790010322250184,
                                    0.140653259715525919, 0.169004726639267903, 0.190350578064785410,
                                    0.204432940075298892, 0.209482141084727828};
static const double gauss_w[4] = {0.129484966168869693, 0.279705391489276668, 0.381830050505118945,
                                  0.417959183673469388};

static double adaptive(ref_integrand_fn f, void *data, double a, double b, double tolerance, int depth)
{
    double centre = 0.5 * (a + b), half = 0.5 * (b - a), fc = f(centre, data);
    double kronrod = kronrod_w[7] * fc, gauss = gauss_w[3] * fc;
    for (int k = 0; k < 7; ++k) {
        double dx = half * kronrod_x[k], sum = f(centre - dx, data) + f(centre + dx, data);
        kronrod += kronrod_w[k] * sum;
        if (k % 2 == 1) gauss += gauss_w[k / 2] * sum;
    }
    kronrod *= half, gauss *= half;
    if (fabs(kronrod - gauss) <= tolerance || depth >= 40) return kronrod;
    return adaptive(f, data, a, centre, tolerance / 2, depth + 1) + adaptive(f, data, centre, b, tolerance / 2, depth + 1);
}

double ref_adaptive(ref_integrand_fn f, void *data, double a, double b, double tolerance)
{
    return adaptive(f, data, a, b, tolerance, 0);
}

typedef struct sky_row {
    ref_radiance_fn radiance;
    const void *sky;
    ref_weight_fn weight;
    const void *weight_data;
    double mu, sun_azimuth, tolerance;
} sky_row;

static double along_azimuth(double phi, void *data)
{
    const sky_row *r = data;
    double s = sqrt(fmax(0.0, 1 - r->mu * r->mu)), d[3] = {s * sin(phi), s * cos(phi), r->mu};
    double w = r->weight ? r->weight(d, r->weight_data) : 1;
    return w != 0 ? w * r->radiance(r->sky, d) : 0;
}

static double along_cos_zenith(double mu, void *data)
{
    sky_row *r = data;
    if (!(mu > 0)) return 0;
    r->mu = mu;
    return adaptive(along_azimuth, r, r->sun_azimuth, r->sun_azimuth + 2 * M_PI, r->tolerance, 0);
}

double ref_sky_integral(ref_radiance_fn radiance, const void *sky, ref_weight_fn weight, const void *weight_data,
                        double sun_cos_z, double sun_azimuth, double tolerance)
{
    sky_row r = {radiance, sky, weight, weight_data, 0, sun_azimuth, tolerance * 0.1};
    return adaptive(along_cos_zenith, &r, 0, sun_cos_z, tolerance / 2, 0) +
           adaptive(along_cos_zenith, &r, sun_cos_z, 1, tolerance / 2, 0);
}
