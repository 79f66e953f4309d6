/* test_open_grid.c - the open-sky grid's ring query (csrc/occluder_bounds.c,
 * compiled in for its static functions): the sectors of a ring whose centres
 * lie in a half space of directions, found as one run of azimuths, are those
 * a dot product per cell finds, up to LEVEL_SLACK and on the safe side (wide:
 * never fewer, closing cells; narrow: never more, proving cells blocked). */
#include "test_common.h"

#include "../../csrc/occluder_bounds.c"
#include "../../csrc/sampling.h"

/* The sun's half angle (sky.h's PV_SUN_HALF_ANGLE: sky.h needs Embree's headers, which the
 * tests are not built with). */
#define SUN_HALF_ANGLE (0.2665 * M_PI / 180)

static double unit_random(uint64_t *state)
{
    *state = *state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*state >> 11) * 0x1.0p-53;
}

/* The sectors of ring i whose centres c have w . c >= level, cell by cell. */
static uint64_t sectors_by_cells(const pv_open_grid *g, int i, const double w[3], double level)
{
    uint64_t bits = 0;
    for (int j = 0; j < PV_OPEN_SECTORS; ++j) {
        const double *c = g->centre[i * PV_OPEN_SECTORS + j];
        if (w[0] * c[0] + w[1] * c[1] + w[2] * c[2] >= level) bits |= 1ull << j;
    }
    return bits;
}

static void ring_runs_match_cell_by_cell_tests(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 5;
    long checked = 0, partial = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        double w[3], length = 0;
        for (int k = 0; k < 3; ++k) w[k] = 2 * unit_random(&rng) - 1, length += w[k] * w[k];
        if (trial % 7 == 0) w[0] = w[1] = 1e-9 * unit_random(&rng); /* nearly along the normal */
        if (trial % 11 == 0) w[2] = 0;                               /* in the tangent plane */
        length = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        for (int k = 0; k < 3; ++k) w[k] /= length;
        const ring_plane p = ring_plane_of(&g, w);
        for (int i = 0; i < PV_OPEN_RINGS; ++i) {
            /* levels spread over the ring's range of w . c, and exactly at a centre */
            const double a = w[2] * g.ring_mid_cos[i], bxy = g.ring_mid_sin[i] * p.xy;
            double level = a + bxy * (2.2 * unit_random(&rng) - 1.1);
            if (trial % 5 == 0) {
                const double *c = g.centre[i * PV_OPEN_SECTORS + (trial / 5) % PV_OPEN_SECTORS];
                level = w[0] * c[0] + w[1] * c[1] + w[2] * c[2];
            }
            uint64_t wide = ring_sectors(&g, i, &p, level, 1), narrow = ring_sectors(&g, i, &p, level, 0);
            uint64_t exact = sectors_by_cells(&g, i, w, level);
            uint64_t widest = sectors_by_cells(&g, i, w, level - 2 * LEVEL_SLACK);
            uint64_t narrowest = sectors_by_cells(&g, i, w, level + 2 * LEVEL_SLACK);
            if ((exact & ~wide) || (wide & ~widest))
                fail_msg("trial %d ring %d: wide %016llx, cells %016llx .. %016llx", trial, i,
                         (unsigned long long)wide, (unsigned long long)exact, (unsigned long long)widest);
            if ((narrow & ~exact) || (narrowest & ~narrow))
                fail_msg("trial %d ring %d: narrow %016llx, cells %016llx .. %016llx", trial, i,
                         (unsigned long long)narrow, (unsigned long long)narrowest, (unsigned long long)exact);
            checked++;
            partial += exact != 0 && exact != ~0ull;
        }
    }
    printf("  %ld rings checked, %ld of them partly in the half space\n", checked, partial);
    assert_true(partial > checked / 4);
}

/* A sun ray's sector (estimator.c's sector_of uses the grid's tangents): the
 * tangents are those of the sector edges in the first quadrant. */
static void sector_tangents_are_the_edges_of_a_quadrant(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    for (int k = 1; k < PV_OPEN_SECTORS / 4; ++k)
        assert_true(fabs(atan(g.sector_tangent[k]) - 2 * M_PI * k / PV_OPEN_SECTORS) < 1e-15);
}

/* A rough height field around the point: every cluster near it reaches above
 * its tangent plane, so a classification costs many ring queries. */
static pv_occluder_bounds *rough_patch(float *vertices, uint32_t *triangles, int side)
{
    for (int j = 0; j < side; ++j)
        for (int i = 0; i < side; ++i) {
            float *v = vertices + 3 * (j * side + i);
            v[0] = (float)(i - side / 2) * 0.2f, v[1] = (float)(j - side / 2) * 0.2f;
            v[2] = (float)(0.3 * sin(3.1 * v[0]) * cos(2.3 * v[1]) + 0.1 * sin(7.0 * v[0] + 5.0 * v[1]));
        }
    uint32_t k = 0;
    for (int j = 0; j + 1 < side; ++j)
        for (int i = 0; i + 1 < side; ++i) {
            uint32_t a = (uint32_t)(j * side + i), b = a + 1, c = a + (uint32_t)side, d = c + 1;
            uint32_t *t = triangles + 3 * k;
            t[0] = a, t[1] = b, t[2] = d, t[3] = a, t[4] = d, t[5] = c;
            k += 2;
        }
    static const double identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    const pv_bounds_mesh mesh = {vertices, triangles, k};
    const pv_bounds_placement placement = {0, identity, 1};
    const double centre[3] = {0, 0, 0};
    return pv_occluder_bounds_build(&mesh, &placement, 1, centre);
}

/* A classification within its work budget is the unlimited one; one that
 * runs out closes every cell and proves none blocked (nothing known), and
 * reports what it spent, no more than a cluster's work over the budget. */
static void a_classification_over_its_budget_proves_nothing(void **state)
{
    (void)state;
    enum { SIDE = 40 };
    static float vertices[3 * SIDE * SIDE];
    static uint32_t triangles[6 * (SIDE - 1) * (SIDE - 1)];
    pv_occluder_bounds *bounds = rough_patch(vertices, triangles, SIDE);
    assert_non_null(bounds);
    pv_open_grid g;
    pv_open_grid_init(&g);
    int aborted = 0;
    for (int p = 0; p < 40; ++p) {
        /* points a little above the patch, tilted every way */
        const double tilt = 0.1 + 0.02 * p, turn = 0.7 * p;
        const double n[3] = {sin(tilt) * cos(turn), sin(tilt) * sin(turn), cos(tilt)};
        const double point[3] = {0.37 * sin(1.3 * p), 0.41 * cos(0.9 * p), 0.45};
        double t[3] = {1, 0, 0}, b[3], dn = n[0];
        for (int k = 0; k < 3; ++k) t[k] -= dn * n[k];
        const double lt = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        for (int k = 0; k < 3; ++k) t[k] /= lt;
        b[0] = n[1] * t[2] - n[2] * t[1], b[1] = n[2] * t[0] - n[0] * t[2], b[2] = n[0] * t[1] - n[1] * t[0];
        uint64_t closed[PV_OPEN_RINGS], blocked[PV_OPEN_RINGS], c2[PV_OPEN_RINGS], b2[PV_OPEN_RINGS];
        uint64_t unlimited = UINT64_MAX;
        uint32_t count =
            pv_occluder_bounds_closed(bounds, &g, point, t, b, n, 1e-3, 1e-5, closed, blocked, 1, &unlimited);
        assert_true(unlimited > 100); /* the patch is in view: real work */
        assert_true(count < PV_OPEN_RINGS * PV_OPEN_SECTORS);
        uint64_t enough = unlimited;
        assert_int_equal(pv_occluder_bounds_closed(bounds, &g, point, t, b, n, 1e-3, 1e-5, c2, b2, 1, &enough), count);
        assert_memory_equal(closed, c2, sizeof closed);
        assert_memory_equal(blocked, b2, sizeof blocked);
        assert_true(enough == unlimited);
        uint64_t short_of = unlimited / 2;
        uint32_t all = pv_occluder_bounds_closed(bounds, &g, point, t, b, n, 1e-3, 1e-5, c2, b2, 1, &short_of);
        assert_int_equal(all, PV_OPEN_RINGS * PV_OPEN_SECTORS);
        for (int i = 0; i < PV_OPEN_RINGS; ++i) assert_true(c2[i] == ~0ull && b2[i] == 0);
        assert_true(short_of > unlimited / 2 && short_of <= unlimited);
        aborted++;
    }
    assert_int_equal(aborted, 40);
    pv_occluder_bounds_destroy(bounds);
}

/* Whether the ray o + s d, s > 0, meets triangle abc (Moller-Trumbore, double). */
static int ray_hits(const double o[3], const double d[3], const float *a, const float *b, const float *c)
{
    double e1[3], e2[3], p[3], q[3], tv[3];
    for (int k = 0; k < 3; ++k) e1[k] = b[k] - a[k], e2[k] = c[k] - a[k], tv[k] = o[k] - a[k];
    p[0] = d[1] * e2[2] - d[2] * e2[1], p[1] = d[2] * e2[0] - d[0] * e2[2], p[2] = d[0] * e2[1] - d[1] * e2[0];
    double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (fabs(det) < 1e-300) return 0;
    double u = (tv[0] * p[0] + tv[1] * p[1] + tv[2] * p[2]) / det;
    q[0] = tv[1] * e1[2] - tv[2] * e1[1], q[1] = tv[2] * e1[0] - tv[0] * e1[2], q[2] = tv[0] * e1[1] - tv[1] * e1[0];
    double v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / det;
    double s = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    return u >= 0 && v >= 0 && u + v <= 1 && s > 0;
}

/* Brute force for the proofs of blocked cells, made in the frame x y z at the
 * origin: every one of PROOF_RAYS rays from random origins throughout the
 * ball of `radius`, at least `clearance` above the plane, through each cell
 * proven blocked (its corners among the directions) meets one of `count`
 * triangles (9 floats each).  Adds to *tested the cells checked and to
 * *gained those not proven in `before`. */
enum { PROOF_RAYS = 64 };
static void every_ray_hits(const uint64_t blocked[PV_OPEN_RINGS], const uint64_t closed[PV_OPEN_RINGS],
                           const uint64_t before[PV_OPEN_RINGS], const float *triangles, int count, double radius,
                           double clearance, uint64_t *rng, int scene, long *tested, long *gained)
{
    const double t[3] = {1, 0, 0}, b[3] = {0, 1, 0}, n[3] = {0, 0, 1};
    for (int i = 0; i < PV_OPEN_RINGS; ++i) {
        assert_true((blocked[i] & ~closed[i]) == 0);
        for (int j = 0; j < PV_OPEN_SECTORS; ++j) {
            if (!((blocked[i] >> j) & 1)) continue;
            *gained += !((before[i] >> j) & 1);
            (*tested)++;
            for (int r = 0; r < PROOF_RAYS; ++r) {
                double o[3];
                do {
                    for (int m = 0; m < 3; ++m) o[m] = radius * (2 * unit_random(rng) - 1);
                } while (o[0] * o[0] + o[1] * o[1] + o[2] * o[2] > radius * radius || o[2] < clearance);
                double u = (i + (r < 4 ? r % 2 : unit_random(rng))) / PV_OPEN_RINGS;
                double w = (j + (r < 4 ? r / 2 : unit_random(rng))) / PV_OPEN_SECTORS, local[3], d[3];
                pv_cosine_local(u < 1 ? u : 1 - 1e-12, w, local);
                pv_to_world(local, t, b, n, d);
                int hit = 0;
                for (int k = 0; k < count && !hit; ++k)
                    hit = ray_hits(o, d, triangles + 9 * k, triangles + 9 * k + 3, triangles + 9 * k + 6);
                if (!hit)
                    fail_msg("scene %d: cell (%d, %d) proven blocked, yet ray %d misses every triangle", scene, i, j, r);
            }
        }
    }
}

/* pv_occluder_bounds_cone_clear: a cone proven clear is never hit by rays
 * from the ball (brute force over random scenes, placed by an instance's
 * rotation and scale, points, ball sizes and cones of one and five suns), it
 * is proven clear where the fine cell around it is closed (a bar just above
 * the sun), and it is not proven through a bar across it. */
static void a_cone_proven_clear_is_never_hit(void **state)
{
    (void)state;
    enum { TRIS = 60, RAYS = 400 };
    static float vertices[9 * TRIS];
    static uint32_t triangles[3 * TRIS];
    for (uint32_t k = 0; k < 3 * TRIS; ++k) triangles[k] = k;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 17;
    long proven = 0, cones = 0;
    for (int scene = 0; scene < 20; ++scene) {
        for (int k = 0; k < TRIS; ++k) { /* small triangles scattered over a dome 2-6 m away, above z = 0.1 */
            double r = 2 + 4 * unit_random(&rng), az = 2 * M_PI * unit_random(&rng), el = 0.1 + 1.3 * unit_random(&rng);
            double c[3] = {r * cos(el) * cos(az), r * cos(el) * sin(az), 0.1 + r * sin(el)};
            for (int v = 0; v < 3; ++v)
                for (int m = 0; m < 3; ++m)
                    vertices[9 * k + 3 * v + m] = (float)(c[m] + 0.6 * (unit_random(&rng) - 0.5));
        }
        pv_bounds_mesh mesh = {vertices, triangles, TRIS};
        /* an instance: turned about z and scaled (Embree's float transform: the bounds' padding) */
        const double turn = 0.3 * scene, scale = 0.8 + 0.02 * scene, centre[3] = {0, 0, 0};
        const double transform[12] = {scale * cos(turn), -scale * sin(turn), 0, 0.01 * scene,
                                      scale * sin(turn), scale * cos(turn), 0, 0, 0, 0, scale, 0};
        pv_bounds_placement placement = {0, transform, scene % 2};
        pv_occluder_bounds *bounds = pv_occluder_bounds_build(&mesh, &placement, 1, centre);
        assert_non_null(bounds);
        static float placed[9 * TRIS];
        for (int k = 0; k < 3 * TRIS; ++k)
            for (int m = 0; m < 3; ++m)
                placed[3 * k + m] = (float)(transform[4 * m] * vertices[3 * k] +
                                            transform[4 * m + 1] * vertices[3 * k + 1] +
                                            transform[4 * m + 2] * vertices[3 * k + 2] + transform[4 * m + 3]);
        const double point[3] = {0, 0, 0}, n[3] = {0, 0, 1}, clearance = 1e-3;
        const double radius = scene % 3 == 0 ? 0.5 : 0.05, half = (scene % 4 == 1 ? 5 : 1) * SUN_HALF_ANGLE;
        for (int c = 0; c < 200; ++c, ++cones) {
            double az = 2 * M_PI * unit_random(&rng), el = 0.05 + 1.4 * unit_random(&rng);
            const double axis[3] = {cos(el) * cos(az), cos(el) * sin(az), sin(el)};
            uint64_t work = UINT64_MAX;
            if (!pv_occluder_bounds_cone_clear(bounds, point, n, radius, clearance, axis, half, &work)) continue;
            proven++;
            double t[3], b[3];
            pv_basis(axis, t, b);
            for (int r = 0; r < RAYS; ++r) {
                /* origins throughout the ball above the clearance; directions over the cone, half on its rim */
                double o[3];
                do {
                    for (int m = 0; m < 3; ++m) o[m] = radius * (2 * unit_random(&rng) - 1);
                } while (o[0] * o[0] + o[1] * o[1] + o[2] * o[2] > radius * radius || o[2] < clearance);
                double ct = r % 2 ? cos(half) : 1 - unit_random(&rng) * (1 - cos(half));
                double st = sqrt(1 - ct * ct), da = 2 * M_PI * unit_random(&rng), d[3];
                for (int m = 0; m < 3; ++m) d[m] = ct * axis[m] + st * (cos(da) * t[m] + sin(da) * b[m]);
                for (int k = 0; k < TRIS; ++k)
                    if (ray_hits(o, d, placed + 9 * k, placed + 9 * k + 3, placed + 9 * k + 6))
                        fail_msg("scene %d cone %d: proven clear, yet ray %d hits triangle %d", scene, c, r, k);
            }
        }
        pv_occluder_bounds_destroy(bounds);
    }
    printf("  %ld of %ld cones proven clear, none of them hit\n", proven, cones);
    assert_true(proven > cones / 4 && proven < cones);

    /* a 2 m bar 1.5-4 degrees above a sun 3 m away, and one across it */
    const double alt = 40 * M_PI / 180, az = 150 * M_PI / 180;
    const double sun[3] = {cos(alt) * sin(az), cos(alt) * cos(az), sin(alt)};
    const double across[3] = {cos(az), -sin(az), 0}, up[3] = {-sin(alt) * sin(az), -sin(alt) * cos(az), cos(alt)};
    for (int crossing = 0; crossing < 2; ++crossing) {
        float quad[12];
        const double low = 3 * tan((crossing ? -1.0 : 1.5) * M_PI / 180), high = 3 * tan(4 * M_PI / 180);
        for (int m = 0; m < 3; ++m) {
            quad[m] = (float)(3 * sun[m] + low * up[m] - across[m]);
            quad[3 + m] = (float)(3 * sun[m] + low * up[m] + across[m]);
            quad[6 + m] = (float)(3 * sun[m] + high * up[m] + across[m]);
            quad[9 + m] = (float)(3 * sun[m] + high * up[m] - across[m]);
        }
        const uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
        pv_bounds_mesh mesh = {quad, tri, 2};
        const double identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, centre[3] = {0, 0, 0};
        pv_bounds_placement placement = {0, identity, 1};
        pv_occluder_bounds *bounds = pv_occluder_bounds_build(&mesh, &placement, 1, centre);
        const double point[3] = {0, 0, 0}, n[3] = {0, 0, 1}, t[3] = {1, 0, 0}, b[3] = {0, 1, 0};
        uint64_t work = UINT64_MAX, closed[PV_OPEN_RINGS];
        pv_occluder_bounds_closed(bounds, &g, point, t, b, n, 0.02, 1e-3, closed, NULL, 1, &work);
        const double u = sun[0] * sun[0] + sun[1] * sun[1];
        const int ring = (int)(u * PV_OPEN_RINGS), sector = pv_open_grid_sector(&g, sun[0], sun[1]);
        assert_true((closed[ring] >> sector) & 1); /* the sun's cell is closed either way */
        work = UINT64_MAX;
        assert_int_equal(pv_occluder_bounds_cone_clear(bounds, point, n, 0.02, 1e-3, sun, SUN_HALF_ANGLE, &work),
                         !crossing);
        pv_occluder_bounds_destroy(bounds);
    }
}

/* A quad's two triangles (sharing an edge's two vertices) prove cells along
 * their shared edge blocked, which neither proves alone: every ray from the
 * ball through such a cell meets one of them (brute force over random planar
 * convex quads, near and far, placed by an instance's rotation and scale, and
 * balls of 1 mm and 10 cm); the same two triangles with their own vertex
 * copies a float step apart (no shared edge) prove none of those cells. */
static void a_quad_proves_its_diagonal_blocked(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 29;
    long gained = 0, tested = 0;
    for (int scene = 0; scene < 60; ++scene) {
        /* a parallelogram or trapezoid in a random plane 0.3-3 m above the point, seen from below */
        double c[3], e1[3], e2[3];
        const double dist = 0.3 + 2.7 * unit_random(&rng), az = 2 * M_PI * unit_random(&rng);
        const double el = 0.3 + 1.2 * unit_random(&rng);
        c[0] = dist * cos(el) * cos(az), c[1] = dist * cos(el) * sin(az), c[2] = dist * sin(el);
        for (int m = 0; m < 3; ++m) e1[m] = unit_random(&rng) - 0.5, e2[m] = unit_random(&rng) - 0.5;
        const double size = 0.5 + 2 * unit_random(&rng), taper = scene % 3 ? 1 : 0.5;
        float v[12];
        for (int m = 0; m < 3; ++m) {
            v[m] = (float)(c[m] - size * e1[m] - size * e2[m]);
            v[3 + m] = (float)(c[m] + size * e1[m] - size * e2[m]);
            v[6 + m] = (float)(c[m] + taper * size * e1[m] + size * e2[m]);
            v[9 + m] = (float)(c[m] - taper * size * e1[m] + size * e2[m]);
        }
        float copies[18];
        const uint32_t shared[6] = {0, 1, 2, 0, 2, 3}, own[6] = {0, 1, 2, 3, 4, 5};
        for (int k = 0; k < 6; ++k)
            for (int m = 0; m < 3; ++m) copies[3 * k + m] = v[3 * shared[k] + m];
        /* apart: the second triangle's copies of the diagonal's ends a float step off, no edge in common,
         * not even by position (which would make a fold) */
        float apart_copies[18];
        memcpy(apart_copies, copies, sizeof copies);
        for (int k = 3; k < 5; ++k) apart_copies[3 * k] = nextafterf(apart_copies[3 * k], INFINITY);
        const double turn = 0.1 * scene, scale = 0.9 + 0.005 * scene, centre[3] = {0, 0, 0};
        const double transform[12] = {scale * cos(turn), -scale * sin(turn), 0, 0.002 * scene,
                                      scale * sin(turn), scale * cos(turn), 0, 0, 0, 0, scale, 0};
        const pv_bounds_placement placement = {0, transform, scene % 2};
        const pv_bounds_mesh quad = {v, shared, 2}, apart = {apart_copies, own, 2};
        pv_occluder_bounds *with = pv_occluder_bounds_build(&quad, &placement, 1, centre);
        pv_occluder_bounds *without = pv_occluder_bounds_build(&apart, &placement, 1, centre);
        assert_non_null(with);
        assert_non_null(without);
        float placed[18];
        for (int k = 0; k < 6; ++k)
            for (int m = 0; m < 3; ++m)
                placed[3 * k + m] = (float)(transform[4 * m] * copies[3 * k] +
                                            transform[4 * m + 1] * copies[3 * k + 1] +
                                            transform[4 * m + 2] * copies[3 * k + 2] + transform[4 * m + 3]);
        const double point[3] = {0, 0, 0}, n[3] = {0, 0, 1}, t[3] = {1, 0, 0}, b[3] = {0, 1, 0};
        const double radius = scene % 2 ? 0.1 : 1e-3, clearance = radius / 4;
        uint64_t closed[PV_OPEN_RINGS], blocked[PV_OPEN_RINGS], closed0[PV_OPEN_RINGS], blocked0[PV_OPEN_RINGS];
        uint64_t work = UINT64_MAX;
        pv_occluder_bounds_closed(with, &g, point, t, b, n, radius, clearance, closed, blocked, 1, &work);
        work = UINT64_MAX;
        pv_occluder_bounds_closed(without, &g, point, t, b, n, radius, clearance, closed0, blocked0, 1, &work);
        uint64_t closed_off[PV_OPEN_RINGS], blocked_off[PV_OPEN_RINGS]; /* the quad's proof off: as without it */
        work = UINT64_MAX;
        pv_occluder_bounds_closed(with, &g, point, t, b, n, radius, clearance, closed_off, blocked_off, 0, &work);
        assert_memory_equal(blocked_off, blocked0, sizeof blocked0);
        for (int i = 0; i < PV_OPEN_RINGS; ++i)
            assert_true((blocked[i] & blocked0[i]) == blocked0[i]); /* the quad only adds */
        every_ray_hits(blocked, closed, blocked0, placed, 2, radius, clearance, &rng, scene, &tested, &gained);
        pv_occluder_bounds_destroy(with);
        pv_occluder_bounds_destroy(without);
    }
    printf("  %ld cells proven blocked (%ld of them by a quad alone), every ray hits\n", tested, gained);
    assert_true(gained > 0 && gained < tested);
}

/* Two triangles that share an edge at an angle (a fold: a wall's corner, a
 * ridge), by the positions of its ends or by its two vertices, prove blocked
 * cells across that edge, which neither proves alone: every ray from the ball
 * through such a cell meets one of them.  Brute force over random folds of
 * every dihedral, near and far, placed by an instance's rotation and scale,
 * seen from both sides and from within the wedge where one hides behind the
 * other, with balls of 1 mm and 10 cm; the same triangles a float step apart
 * prove none of those cells. */
static void a_fold_proves_the_cells_across_its_edge_blocked(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 37;
    long gained = 0, tested = 0, folds = 0;
    for (int scene = 0; scene < 200; ++scene) {
        /* the edge through c along e; the lone corners at distance w from it, turned by a dihedral about it */
        double c[3], e[3], u[3], w3[3];
        const double dist = 0.3 + 2.7 * unit_random(&rng), az = 2 * M_PI * unit_random(&rng);
        const double el = 0.2 + 1.3 * unit_random(&rng), size = 0.3 + 2 * unit_random(&rng);
        c[0] = dist * cos(el) * cos(az), c[1] = dist * cos(el) * sin(az), c[2] = dist * sin(el);
        for (int m = 0; m < 3; ++m) e[m] = unit_random(&rng) - 0.5, u[m] = unit_random(&rng) - 0.5;
        double le = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), ue = 0;
        for (int m = 0; m < 3; ++m) e[m] /= le;
        for (int m = 0; m < 3; ++m) ue += u[m] * e[m];
        for (int m = 0; m < 3; ++m) u[m] -= ue * e[m];
        double lu = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        for (int m = 0; m < 3; ++m) u[m] /= lu;
        w3[0] = e[1] * u[2] - e[2] * u[1], w3[1] = e[2] * u[0] - e[0] * u[2], w3[2] = e[0] * u[1] - e[1] * u[0];
        const double dihedral = (0.1 + 1.8 * unit_random(&rng)) * M_PI, along = unit_random(&rng) - 0.5;
        float v[12];
        for (int m = 0; m < 3; ++m) {
            v[m] = (float)(c[m] - size * e[m]), v[3 + m] = (float)(c[m] + size * e[m]);
            v[6 + m] = (float)(c[m] + along * size * e[m] + size * u[m]);
            v[9 + m] = (float)(c[m] - along * size * e[m] + size * (cos(dihedral) * u[m] + sin(dihedral) * w3[m]));
        }
        float copies[18], apart_copies[18];
        const uint32_t shared[6] = {0, 1, 2, 1, 0, 3}, own[6] = {0, 1, 2, 3, 4, 5};
        for (int k = 0; k < 6; ++k)
            for (int m = 0; m < 3; ++m) copies[3 * k + m] = v[3 * shared[k] + m];
        memcpy(apart_copies, copies, sizeof copies);
        for (int k = 3; k < 5; ++k) apart_copies[3 * k] = nextafterf(apart_copies[3 * k], INFINITY);
        const double turn = 0.1 * scene, scale = 0.9 + 0.002 * scene, centre[3] = {0, 0, 0};
        const double transform[12] = {scale * cos(turn), -scale * sin(turn), 0, 0.002 * scene,
                                      scale * sin(turn), scale * cos(turn), 0, 0, 0, 0, scale, 0};
        const pv_bounds_placement placement = {0, transform, scene % 2};
        /* by index (four vertices) or by position (six copies) */
        const pv_bounds_mesh fold = scene % 3 ? (pv_bounds_mesh){copies, own, 2} : (pv_bounds_mesh){v, shared, 2};
        const pv_bounds_mesh apart = {apart_copies, own, 2};
        pv_occluder_bounds *with = pv_occluder_bounds_build(&fold, &placement, 1, centre);
        pv_occluder_bounds *without = pv_occluder_bounds_build(&apart, &placement, 1, centre);
        assert_non_null(with);
        assert_non_null(without);
        assert_int_equal(without->meshes[0].folds[0][0], 0);
        folds += with->meshes[0].folds[0][0] != 0;
        float placed[18];
        for (int k = 0; k < 6; ++k)
            for (int m = 0; m < 3; ++m)
                placed[3 * k + m] = (float)(transform[4 * m] * copies[3 * k] +
                                            transform[4 * m + 1] * copies[3 * k + 1] +
                                            transform[4 * m + 2] * copies[3 * k + 2] + transform[4 * m + 3]);
        const double point[3] = {0, 0, 0}, n[3] = {0, 0, 1}, t[3] = {1, 0, 0}, b[3] = {0, 1, 0};
        const double radius = scene % 2 ? 0.1 : 1e-3, clearance = radius / 4;
        uint64_t closed[PV_OPEN_RINGS], blocked[PV_OPEN_RINGS], closed0[PV_OPEN_RINGS], blocked0[PV_OPEN_RINGS];
        uint64_t work = UINT64_MAX;
        pv_occluder_bounds_closed(with, &g, point, t, b, n, radius, clearance, closed, blocked, 1, &work);
        work = UINT64_MAX;
        pv_occluder_bounds_closed(without, &g, point, t, b, n, radius, clearance, closed0, blocked0, 1, &work);
        every_ray_hits(blocked, closed, blocked0, placed, 2, radius, clearance, &rng, scene, &tested, &gained);
        pv_occluder_bounds_destroy(with);
        pv_occluder_bounds_destroy(without);
    }
    printf("  %ld folds, %ld cells proven blocked (%ld of them by a fold alone), every ray hits\n", folds, tested,
           gained);
    assert_int_equal(folds, 200);
    assert_true(gained > 0 && gained < tested);
}

/* A wall standing on the face (its foot in or below the point's plane) proves
 * blocked the cells along the horizon under it, which the plane through the
 * point and its foot, a hair below the horizon, kept out (ground_edges).
 * Brute force over random walls of one triangle or a quad, leaning in or
 * out, their feet on the plane or a little below it, near and far, with
 * balls of 1 mm, 1 cm and 10 cm and origins at least the clearance above the
 * plane: every ray from the ball through every cell proven blocked meets the
 * wall, and cells of the lowest ring are proven. */
static void a_wall_on_the_face_proves_its_foot_blocked(void **state)
{
    (void)state;
    pv_open_grid g;
    pv_open_grid_init(&g);
    uint64_t rng = 41;
    long tested = 0, lowest = 0;
    for (int scene = 0; scene < 150; ++scene) {
        const double dist = 0.05 + 3 * unit_random(&rng), az = 2 * M_PI * unit_random(&rng);
        const double half = 0.1 + 2 * unit_random(&rng), height = 0.1 + 2 * unit_random(&rng);
        const double lean = (unit_random(&rng) - 0.5) * 1.2, foot = scene % 3 ? 0 : -0.05 * unit_random(&rng);
        /* the foot along the tangent of the circle at dist, the top leaning towards or away from the point */
        const double cx = dist * cos(az), cy = dist * sin(az), tx = -sin(az), ty = cos(az);
        const double top_x = cx + height * sin(lean) * cos(az), top_y = cy + height * sin(lean) * sin(az);
        float v[12] = {(float)(cx - half * tx), (float)(cy - half * ty), (float)foot,
                       (float)(cx + half * tx), (float)(cy + half * ty), (float)foot,
                       (float)(top_x + half * tx), (float)(top_y + half * ty), (float)(height * cos(lean)),
                       (float)(top_x - half * tx), (float)(top_y - half * ty), (float)(height * cos(lean))};
        const int quad = scene % 2;
        const uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
        const double identity[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, centre[3] = {0, 0, 0};
        const pv_bounds_placement placement = {0, identity, 1};
        const pv_bounds_mesh mesh = {v, tri, quad ? 2u : 1u};
        pv_occluder_bounds *bounds = pv_occluder_bounds_build(&mesh, &placement, 1, centre);
        assert_non_null(bounds);
        const double point[3] = {0, 0, 0}, n[3] = {0, 0, 1}, t[3] = {1, 0, 0}, b[3] = {0, 1, 0};
        const double radius = scene % 3 == 0 ? 1e-3 : scene % 3 == 1 ? 1e-2 : 0.1, clearance = radius / 4;
        uint64_t closed[PV_OPEN_RINGS], blocked[PV_OPEN_RINGS], work = UINT64_MAX;
        pv_occluder_bounds_closed(bounds, &g, point, t, b, n, radius, clearance, closed, blocked, 1, &work);
        float placed[18];
        for (int k = 0; k < 6; ++k) memcpy(placed + 3 * k, v + 3 * tri[k], 3 * sizeof(float));
        const uint64_t none[PV_OPEN_RINGS] = {0};
        long ignored = 0;
        lowest += __builtin_popcountll(blocked[PV_OPEN_RINGS - 1]);
        every_ray_hits(blocked, closed, none, placed, quad ? 2 : 1, radius, clearance, &rng, scene, &tested, &ignored);
        pv_occluder_bounds_destroy(bounds);
    }
    printf("  %ld cells proven blocked (%ld of them in the lowest ring), every ray hits\n", tested, lowest);
    assert_true(20 * lowest > tested); /* 6.8 %; without the feet's proof 0.8 % (135 of 16248) */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ring_runs_match_cell_by_cell_tests),
        cmocka_unit_test(sector_tangents_are_the_edges_of_a_quadrant),
        cmocka_unit_test(a_classification_over_its_budget_proves_nothing),
        cmocka_unit_test(a_cone_proven_clear_is_never_hit),
        cmocka_unit_test(a_quad_proves_its_diagonal_blocked),
        cmocka_unit_test(a_fold_proves_the_cells_across_its_edge_blocked),
        cmocka_unit_test(a_wall_on_the_face_proves_its_foot_blocked),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
