/* occluder_bounds.h - internal: where occluders can be, seen from a point.
 *
 * A conservative bound of the directions in which a ray from a point can hit
 * anything: the scene's triangles in clusters of a few, each bounded by a
 * (possibly sheared) box, under a tree of axis-aligned boxes.  Seen from a
 * point, a box that lies wholly below the point's tangent plane cannot block
 * any ray of its hemisphere; any other box blocks at most a cone of
 * directions (around its bounding sphere, or around its corners when that is
 * tighter).  The union of those cones, rasterised onto a fixed grid of cells
 * of the cosine-warped square, is the set of directions that need a ray:
 * every other cell is open sky, known without tracing (DESIGN.md section 1). */
#ifndef PVACC_OCCLUDER_BOUNDS_H
#define PVACC_OCCLUDER_BOUNDS_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* The grid of the cosine-warped unit square: ring i holds u in [i/R, (i+1)/R)
 * (u = sin^2 of the angle from the normal), sector j holds v in [j/S, (j+1)/S). */
#define PV_OPEN_RINGS 32
#define PV_OPEN_SECTORS 64 /* one bit per sector: a ring's mask is a uint64_t */

typedef struct pv_occluder_bounds pv_occluder_bounds;

/* One cluster's triangles are taken from the mesh's float vertices
 * (object space) and placed with a 3x4 row-major transform, minus `center`. */
typedef struct pv_bounds_mesh {
    const float *vertices;
    const uint32_t *triangles;
    uint32_t triangle_count;
} pv_bounds_mesh;

typedef struct pv_bounds_placement {
    uint32_t mesh;
    const double *transform; /* 12 doubles */
    int exact;               /* 1: the placed vertices are what Embree traces (flattened in float);
                                0: Embree instances them (rounding of its float transform) */
} pv_bounds_placement;

/* Builds the bounds; NULL when out of memory. */
pv_occluder_bounds *pv_occluder_bounds_build(const pv_bounds_mesh *meshes, const pv_bounds_placement *placements,
                                             uint32_t placement_count, const double center[3]);
void pv_occluder_bounds_destroy(pv_occluder_bounds *bounds);
size_t pv_occluder_bounds_bytes(const pv_occluder_bounds *bounds);
uint32_t pv_occluder_bounds_leaf_count(const pv_occluder_bounds *bounds);

/* The directions of the grid, per point frame: each cell's centre (local
 * coordinates, z along the normal) and, per ring, an angular radius that
 * bounds the angle from the centre to any direction of the cell. */
typedef struct pv_open_grid {
    double centre[PV_OPEN_RINGS * PV_OPEN_SECTORS][3];
    double ring_radius[PV_OPEN_RINGS];
    double ring_cos[PV_OPEN_RINGS], ring_sin[PV_OPEN_RINGS]; /* of ring_radius */
    double ring_theta[PV_OPEN_RINGS + 1]; /* angle from the normal at each ring edge */
    double ring_mid_cos[PV_OPEN_RINGS], ring_mid_sin[PV_OPEN_RINGS]; /* of the polar angle of the ring's centres */
    double sector_tangent[PV_OPEN_SECTORS / 4]; /* [k]: tan of the k-th sector edge in a quadrant, k = 1 .. S/4 - 1 */
    double centre_cos[PV_OPEN_SECTORS], centre_sin[PV_OPEN_SECTORS]; /* of each sector centre's azimuth */
    double step_cos[PV_OPEN_SECTORS / 2], step_sin[PV_OPEN_SECTORS / 2]; /* of k sectors' angle */
    double widest_cos2; /* cos of twice the widest ring radius */
} pv_open_grid;

void pv_open_grid_init(pv_open_grid *grid);

/* The sector of the grid that holds the azimuth of (x, y) (counted
 * counter-clockwise from +x, as atan2 would give it): the sector within the
 * quadrant of (|x|, |y|) by comparing |y| with |x| times its edges' tangents,
 * then mirrored into its quadrant; no atan2 (the per-ray path uses it).  Directions
 * within rounding (1e-16 rad) of an edge may land on either side of it: the
 * classification's margins (1e-6 rad) do not depend on which. */
static inline int pv_open_grid_sector(const pv_open_grid *g, double x, double y)
{
    enum { S = PV_OPEN_SECTORS, Q = PV_OPEN_SECTORS / 4 };
    const double a = fabs(x), b = fabs(y);
    int m = 0; /* edges k = 1 .. Q - 1 that the azimuth has passed in its quadrant */
    for (int half = Q / 2; half >= 1; half /= 2) m += b >= a * g->sector_tangent[m + half] ? half : 0;
    if (y >= 0) return x >= 0 ? m : S / 2 - 1 - m;
    return x < 0 ? S / 2 + m : S - 1 - m;
}

/* Per ring i, the sectors whose centres c satisfy w . c >= level[i] (w a unit
 * vector in local coordinates): widened (wide = 1: every such sector, and
 * perhaps a few within 1e-12 of the level) or narrowed (wide = 0: only such
 * sectors).  A few multiplications per ring, not a dot product per cell. */
void pv_open_grid_half_space(const pv_open_grid *grid, const double w[3], const double level[PV_OPEN_RINGS], int wide,
                             uint64_t out[PV_OPEN_RINGS]);

/* Marks, in closed[ring] (bit = sector), every cell in which a ray that starts
 * within `radius` of `point` (relative to the scene centre; the ball holds
 * every ray origin of the point, lift included) and leaves above the plane
 * through `point` with normal n can hit a triangle lying anywhere above
 * `clearance` over that plane.  (t, b, n) is the point's orthonormal frame.
 * If blocked is not NULL, also marks there cells in which every such ray, from
 * every origin of the ball, hits one near triangle (a subset of closed: rays
 * there are certain to be blocked; only near, wide clusters are looked at),
 * and if quads is not 0, those in which every such ray hits one of a planar
 * convex quad's two triangles or one of two triangles that share an edge's
 * end points at an angle (a fold: a wall's corner, by position or by
 * vertex), a few ring queries more per quad and fold in view.  Proofs of
 * blocked cells take the ray origins to lie at least `clearance` above the
 * plane (a wall's foot on the face then blocks the cells along the horizon).
 * work: on entry, the most work to spend (in ring queries, occluder_bounds.c;
 * UINT64_MAX: no limit); on return, the work spent.  A classification that
 * would cost more stops and closes every cell (nothing proven; the point is
 * then sampled as without bounds): it must not cost more than the rays it
 * could save.
 * Returns the number of closed cells. */
uint32_t pv_occluder_bounds_closed(const pv_occluder_bounds *bounds, const pv_open_grid *grid, const double point[3],
                                   const double t[3], const double b[3], const double n[3], double radius,
                                   double clearance, uint64_t closed[PV_OPEN_RINGS], uint64_t blocked[PV_OPEN_RINGS],
                                   int quads, uint64_t *work);

/* Whether no ray that starts within `radius` of `point` and at least
 * `clearance` above the plane through it with normal n, and goes within
 * `half_angle` of the unit direction `axis` and away from that plane, can hit
 * a triangle (the part of one above the clearance is all such a ray can
 * reach): 1 if that is proven, 0 if not (and with no bounds).  A cone as
 * narrow as the sun's disc is proven clear far more often than the fine
 * cell that holds it (a cell is closed when anything reaches any part of it,
 * a few degrees wide).  work: on entry the most to spend, checked before each
 * node (the last leaf may overrun it); on return, the work spent.  Out of
 * work: 0. */
int pv_occluder_bounds_cone_clear(const pv_occluder_bounds *bounds, const double point[3], const double n[3],
                                  double radius, double clearance, const double axis[3], double half_angle,
                                  uint64_t *work);

#endif
